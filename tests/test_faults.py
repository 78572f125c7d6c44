"""Crash safety shown, not promised: killed runs, interrupted runs, two writers of one folder.

The kill trials run a real ``servo run`` in a subprocess and SIGKILL it at random moments
(start-up, simulation, writing); after each, the folder must be the complete old result
(every file of its manifest present and unchanged) or absent, never a mix (marked slow).
"""

import random
import signal
import subprocess
import sys
import time

import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.errors import ServoError
from servo_cli.record.files import folder_lock, is_complete, publish

SERVO = [sys.executable, "-m", "servo_cli"]


def _csvs(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.csv"))}


@pytest.mark.slow
def test_a_killed_run_leaves_the_complete_old_result(tmp_path):
    out = tmp_path / "exp1"
    subprocess.run([*SERVO, "run", "exp1", "--out", str(out)], check=True, capture_output=True)
    reference = _csvs(out)
    rng = random.Random(12)
    for trial in range(20):
        proc = subprocess.Popen(
            [*SERVO, "run", "exp1", "--out", str(out), "--force"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(rng.uniform(0.2, 2.5))
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        assert is_complete(out), f"trial {trial}: incomplete folder"
        assert _csvs(out) == reference, f"trial {trial}: files of two runs mixed"
        assert not list(out.glob("*.tmp")) and not list(out.glob(".*"))
    # the next finished run removes what killed runs left beside the folder
    subprocess.run(
        [*SERVO, "run", "exp1", "--out", str(out), "--force"], check=True, capture_output=True
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp1"]


@pytest.mark.slow
def test_ctrl_c_is_one_line_exit_130_and_leaves_the_old_result(tmp_path):
    out = tmp_path / "exp3"
    subprocess.run([*SERVO, "run", "exp1", "--out", str(out)], check=True, capture_output=True)
    before = _csvs(out)
    proc = subprocess.Popen(
        [*SERVO, "run", "exp3", "--out", str(out), "--force"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(4.0)  # inside the simulation of exp3
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.strip() == "interrupted"
    assert is_complete(out) and _csvs(out) == before


def test_a_second_writer_of_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "exp1"
    with folder_lock(out):
        result = CliRunner().invoke(app, ["run", "exp1", "--out", str(out)])
    assert result.exit_code == 2
    assert "another servo process is writing this folder" in result.output
    assert not out.exists()


def test_a_failed_write_leaves_the_old_folder_and_no_staging(tmp_path):
    out = tmp_path / "r"

    def write_ok(folder):
        (folder / "manifest.json").write_text('{"spec_hash": "x", "files": {}}')
        return [folder / "manifest.json"]

    def write_fails(folder):
        (folder / "half.csv").write_text("t [s],x1 [rad]\n0.0,")
        raise KeyboardInterrupt

    publish(out, write_ok)
    with pytest.raises(KeyboardInterrupt):
        publish(out, write_fails)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json"]


def test_a_folder_of_other_files_is_never_replaced(tmp_path):
    (tmp_path / "thesis.tex").write_text("years of work")
    result = CliRunner().invoke(app, ["run", "exp1", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "not a servo result" in result.output
    assert (tmp_path / "thesis.tex").read_text() == "years of work"


def test_written_files_follow_the_umask(tmp_path):
    import os

    old = os.umask(0o022)
    try:
        assert CliRunner().invoke(app, ["run", "exp1", "--out", str(tmp_path / "e")]).exit_code == 0
    finally:
        os.umask(old)
    modes = {p.name: p.stat().st_mode & 0o777 for p in (tmp_path / "e").iterdir()}
    assert set(modes.values()) == {0o644}, modes
    assert (tmp_path / "e").stat().st_mode & 0o777 == 0o755


def test_a_diverged_simulation_is_one_line_and_writes_nothing(tmp_path, monkeypatch):
    import numpy as np

    from servo_cli.record import runner

    real = runner.simulate_batch

    def diverging(runs, progress=None):
        out = real(runs, progress)
        out[0].x[0, 50:] = np.inf  # the first run
        return out

    monkeypatch.setattr(runner, "simulate_batch", diverging)
    args = ["run", "exp1", "--out", str(tmp_path / "o"), "--seed", "77"]  # not in the cache
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "exp1: run 'reg_x0': the simulation diverged" in lines[0]
    assert "t = 0.5 s" in lines[0] and not (tmp_path / "o").exists()


@pytest.mark.slow
def test_a_worker_killed_mid_sweep_loses_nothing():
    # a LocalCluster of two worker processes; after the first finished batch one worker is
    # SIGKILLed: Dask reruns its tasks on the restarted worker, and the rows equal the
    # in-process sweep's
    import os

    import pandas as pd

    distributed = pytest.importorskip("dask.distributed")
    from servo_cli.record.sweeps import iter_batches, make_plan
    from servo_cli.spec.loading import read, spec_path

    path = spec_path("exp4")
    plan = make_plan(read(path), str(path), ["t_final=3.0"], ["rig.dead_zone=0:0.04:8"], 2, 2)
    alone = dict(iter_batches(plan, list(range(plan.n_batches))))
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0"
    )
    try:
        got, killed = {}, False
        for b, rows in iter_batches(
            plan, list(range(plan.n_batches)), scheduler=cluster.scheduler_address
        ):
            got[b] = rows
            if not killed:
                nanny = next(iter(cluster.workers.values()))
                os.kill(nanny.process.process.pid, signal.SIGKILL)
                killed = True
    finally:
        cluster.close()
    assert killed and sorted(got) == sorted(alone)
    for b in alone:
        pd.testing.assert_frame_equal(got[b], alone[b], rtol=0, atol=0)


def test_a_second_sweep_into_the_same_folder_is_refused(tmp_path):
    args = ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--out", str(tmp_path / "s")]
    with folder_lock(tmp_path / "s"):
        result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert "another servo process is writing this folder" in result.output.splitlines()[-1]


def test_a_released_lock_leaves_no_file_behind(tmp_path):
    out = tmp_path / "r"
    lock = tmp_path / ".r.lock"  # beside the folder: every writer meets it, whatever its TMPDIR
    with folder_lock(out):
        assert lock.is_file()
        with pytest.raises(ServoError, match="another servo process"):
            with folder_lock(out):
                pass
    assert not lock.exists()  # one file per folder ever written was left in /tmp before
    with folder_lock(out):  # and the folder can be locked again
        pass
