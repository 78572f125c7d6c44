"""Another machine, played on this one: ``servo check`` under other arithmetic, and a planted bug.

A subprocess with numpy's AVX2 loops switched off, OpenBLAS on its oldest x86-64 kernels and
glibc without its FMA variants has another fingerprint (``servo_cli.record.machine``), so ``servo
check`` holds the committed results to their measured cross-machine tolerances there. The
self-tuning experiments must still pass; a change of one part in a million in a plant constant
must still fail.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OTHER = {
    "NPY_DISABLE_CPU_FEATURES": "X86_V3",
    "OPENBLAS_CORETYPE": "Prescott",
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX",
}

PLANTED = """
import sys
from servo_cli.papers.mirsalim import plants
kernel = plants.MotorArm3.kernel
def planted(self):
    rhs, p = kernel(self)
    p = p.copy()
    p[:, 4] *= 1 + 1e-6  # J, the inertia of motor and arm, one part in a million
    return rhs, p
plants.MotorArm3.kernel = planted
from servo_cli.cli.main import main
sys.argv = ["servo", "check", *sys.argv[1:]]
main()
"""


def _servo(args, code=None):
    command = (
        [sys.executable, "-c", code, *args] if code else [sys.executable, "-m", "servo_cli", *args]
    )
    env = {**os.environ, **OTHER, "COLUMNS": "200"}
    return subprocess.run(
        command, cwd=ROOT, env=env, capture_output=True, text=True, timeout=900, check=False
    )


@pytest.mark.skipif(sys.platform != "linux" or os.uname().machine != "x86_64", reason="x86 Linux")
@pytest.mark.reproduction
def test_check_passes_on_another_machine_and_says_which_level_it_used():
    proc = _servo(["check", "exp8", "exp9"])
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out
    assert "written on another machine" in out and "tolerances measured in" in out
    assert "check passed" in out


@pytest.mark.skipif(sys.platform != "linux" or os.uname().machine != "x86_64", reason="x86 Linux")
@pytest.mark.reproduction
def test_a_planted_change_of_one_in_a_million_still_fails_there():
    proc = _servo(["exp7", "exp8"], PLANTED)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    verdict = out.strip().splitlines()[-1]
    assert verdict.startswith("check failed:") and "exp7" in verdict, verdict
