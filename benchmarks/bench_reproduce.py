"""Benchmark: wall time of `make reproduce` (every experiment, forced) against one experiment.

Runs `servo run --all --force` into a temporary folder and, as the baseline measured in the same
run, `servo run exp1 --force`; prints both, their ratio, and the 60 s target.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

SERVO = [sys.executable, "-m", "servo_cli"]


def timed(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([*SERVO, *args], check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = timed(["run", "exp1", "--force", "--out", str(Path(tmp) / "exp1")])
        experiments = sorted(p.stem for p in Path("experiments").glob("*.toml"))
        start = time.perf_counter()
        for exp in experiments:
            subprocess.run([*SERVO, "run", exp, "--force", "--out", str(Path(tmp) / exp)],
                           check=True, capture_output=True)  # fmt: skip
        total = time.perf_counter() - start
    print(f"all {len(experiments)} experiments: {total:6.1f} s (target < 60 s)")
    print(f"baseline, exp1 alone:  {base:6.1f} s")
    print(f"ratio all / exp1: {total / base:.1f}x")


if __name__ == "__main__":
    main()
