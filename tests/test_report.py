"""The report layer: atomic writes, skipping current results, REPORT.md."""

import json

import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.defaults import shipped_experiments
from servo_cli.record.files import atomic_write
from servo_cli.record.outputs import is_current
from servo_cli.report.markdown import summary_markdown
from servo_cli.spec.loading import load

EXPERIMENTS_DIR = shipped_experiments()


def test_an_interrupted_write_leaves_no_file(tmp_path):
    target = tmp_path / "table.csv"

    def half_then_fail(path):
        path.write_text("t [s],x1 [rad]\n0.0,")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, half_then_fail)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []
    target.write_text("old complete file\n")
    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, half_then_fail)
    assert target.read_text() == "old complete file\n"


def test_run_skips_current_results_unless_forced(tmp_path):
    cli = CliRunner()
    out = tmp_path / "exp1"
    assert cli.invoke(app, ["run", "exp1", "--out", str(out)]).exit_code == 0
    spec = load(EXPERIMENTS_DIR / "exp1.toml")
    assert is_current(out, spec)
    assert not is_current(out, load(EXPERIMENTS_DIR / "exp1.toml", ["params.Ts=1.4"]))
    again = cli.invoke(app, ["run", "exp1", "--out", str(out)])
    assert again.exit_code == 0 and "up to date (skipped)" in again.output
    forced = cli.invoke(app, ["run", "exp1", "--out", str(out), "--force"])
    assert "ran in" in forced.output
    # without its manifest the folder is no servo result any more: it is not replaced
    (out / "manifest.json").unlink()
    refused = cli.invoke(app, ["run", "exp1", "--out", str(out)])
    assert refused.exit_code == 2 and "not a servo result" in refused.output


def test_summary_counts_every_status(tmp_path):
    cli = CliRunner()
    assert cli.invoke(app, ["run", "exp1", "--out", str(tmp_path / "exp1")]).exit_code == 0
    # exp1 reports t1 (reproduced) and the horizon 2.34 s, here read twice: as the closed form
    # (T) and as the regulator's arrival (T_regulator), both deviations; exp3 is not run here
    exp1 = load(EXPERIMENTS_DIR / "exp1.toml")
    text = summary_markdown(tmp_path, [exp1, load(EXPERIMENTS_DIR / "exp3.toml")])
    assert (
        "Of the 2 values paper A reports in 2 experiments (1 of them also read another way, in 1 "
        "further row): 1 reproduced within their tolerance, 0 fitted (calibrated), 0 by "
        "construction; 1 deviates, each with a measured reason and the band it explains; 0 fail."
    ) in text
    rows = [line for line in text.splitlines() if line.startswith("| exp1 | ")]
    assert [r.split(" | ")[1] for r in rows[1:4]] == [
        "t1",
        "T",
        "↳ T_regulator (another reading of T)",
    ]
    assert "-0.0372 (-1.6 %)" in rows[2]  # reproduced - paper, and in percent of |paper|
    assert "| exp3 | A |" in text and "not run" in text
    assert "![Fig. 3" in text and "exp1/phase_plane.png" in text


def test_the_runner_names_each_step_as_it_starts():
    # the progress line of servo run / check: the simulation, then each analysis in spec order
    from conftest import fresh_run  # runner.run itself, not the session's cache

    from servo_cli.spec.loading import spec_path

    spec = load(spec_path("exp1"))
    steps: list[str] = []
    fresh_run(spec, on_step=steps.append)
    named = [s for s in steps if not s.endswith("%")]  # the simulation's shares done between
    assert named == [f"simulating {len(spec.runs)} runs"] + [
        f"analysis {a.kind}" for a in spec.analyses
    ]
    assert steps[1] == f"simulating {len(spec.runs)} runs: 0 %" and steps.index(named[1]) > 100
    assert len(spec.runs) > 1 and spec.analyses


def test_a_rerun_that_reproduces_the_result_changes_no_file(tmp_path):
    cli = CliRunner()
    out = tmp_path / "exp1"
    assert cli.invoke(app, ["run", "exp1", "--out", str(out)]).exit_code == 0
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    log = json.loads((out / "run.json").read_text())
    assert {"started", "ended", "wall_time_s", "git", "machine"} <= set(log)
    assert cli.invoke(app, ["run", "exp1", "--out", str(out), "--force"]).exit_code == 0
    after = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    assert {k: v for k, v in after.items() if k != "run.json"} == {
        k: v for k, v in before.items() if k != "run.json"
    }  # the same bytes, not even rewritten
    assert json.loads((out / "run.json").read_text())["started"] != log["started"]
    record = json.loads((out / "manifest.json").read_text())
    assert not {"started", "ended", "git", "wall_time_s"} & set(record)
    assert record["machine"]["id"] == log["machine"]
    # the compiled kernels' numba is named with the other packages (the page lists them)
    from importlib import metadata

    assert record["packages"]["numba"] == metadata.version("numba")
