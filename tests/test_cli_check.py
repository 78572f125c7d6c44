"""servo check through typer's CliRunner: against the paper and the committed results, its
verdict file, its summary."""

import json

import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.defaults import shipped_experiments
from servo_cli.report.html import CHECK_FILE

EXPERIMENTS_DIR = shipped_experiments()

runner = CliRunner()
RESULTS = EXPERIMENTS_DIR.parent / "results"


def test_check_fails_on_an_unexplained_deviation(tmp_path):
    # exp1's t1 is reproduced within 0.01 s; shrinking the tolerance without a reason must fail
    result = runner.invoke(
        app, ["check", "exp1", "--out", str(tmp_path / "e"), "--set", "reported.t1.tolerance=0.001"]
    )
    assert result.exit_code == 1
    assert "exp1.t1" in result.output
    assert (tmp_path / "e" / "comparison.csv").is_file()  # --out: the experiment's folder


@pytest.mark.reproduction
def test_check_passes_on_the_shipped_specs_and_writes_only_its_verdict():
    # the session's one run of each spec (conftest) against the committed results/; the one file
    # it writes is its own git-ignored verdict for REPORT.html, never a committed result
    verdict = RESULTS / CHECK_FILE
    before = {p: m for p, m in _tree(RESULTS).items() if p != verdict}
    result = runner.invoke(app, ["check"])
    assert result.exit_code == 0, result.output
    assert "check passed" in result.output and "moved against" not in result.output
    assert {p: m for p, m in _tree(RESULTS).items() if p != verdict} == before
    record = json.loads(verdict.read_text())
    assert record["passed"] is True
    assert len(record["experiments"]) == len(list(RESULTS.glob("exp*")))


def _tree(folder):
    return {p: p.stat().st_mtime_ns for p in sorted(folder.rglob("*")) if p.is_file()}


def test_check_of_a_variant_fails_naming_the_numbers_that_left_their_bands():
    # c = 2.0 moves T by 21 % and t1 by 16 %: out of the bands their reasons explain
    result = runner.invoke(app, ["check", "exp2", "--set", "params.c=2.0"])
    assert result.exit_code == 1
    assert "check failed: 2 reported number(s) failed (exp2.T, exp2.t1)" in result.output
    assert "exp2.T: value 2.754" in result.output and "exp2.t1: value 1.84" in result.output
    result = runner.invoke(app, ["check", "exp4", "--set", "rig.dead_zone=0.3"])
    assert result.exit_code == 1 and "exp4.steady_err_optimal" in result.output


def test_check_names_what_moved_against_the_committed_results(tmp_path, monkeypatch):
    # committed results of exp1 with one metric corrupted: check fails on the drift alone
    import shutil

    shutil.copytree(RESULTS / "exp1", tmp_path / "exp1")
    path = tmp_path / "exp1" / "metrics.csv"
    text = path.read_text()
    line = next(x for x in text.splitlines() if x.startswith("linear.T,"))
    value = float(line.split(",")[1])
    path.write_text(text.replace(line, f"linear.T,{value * (1 + 1e-8):.17g}"))
    monkeypatch.setenv("SERVO_RESULTS", str(tmp_path))
    result = runner.invoke(app, ["check", "exp1"])
    assert result.exit_code == 1
    assert "moved against results/" in result.output and "exp1:linear.T" in result.output


def test_check_without_committed_results_checks_against_the_paper_only(tmp_path, monkeypatch):
    # an installed copy has specs but no results/: that is not 'moved', and it is said
    monkeypatch.setenv("SERVO_RESULTS", str(tmp_path))
    result = runner.invoke(app, ["check", "exp1"])
    assert result.exit_code == 0, result.output
    assert "no committed results" in result.output and "moved" not in result.output
    assert not any(tmp_path.iterdir())


def test_check_warns_when_the_running_versions_differ_from_the_lock(tmp_path, monkeypatch):
    from importlib import metadata

    from servo_cli.verify import environment

    lock = tmp_path / "requirements.lock"
    lock.write_text(f"numpy=={metadata.version('numpy')}.post999\n")
    monkeypatch.setattr(environment, "find_lock", lambda: lock)
    result = runner.invoke(app, ["check", "exp1", "--set", "reported.t1.tolerance=0.02"])
    assert "warning: numpy" in result.output and "locked" in result.output


def test_check_prints_a_short_summary_and_the_tables_only_with_verbose(tmp_path):
    args = ["check", "exp1", "--set", "reported.t1.tolerance=0.02"]
    short = runner.invoke(app, args)
    assert short.exit_code == 0, short.output
    lines = short.output.strip().splitlines()
    assert lines[0].startswith("exp1: checked in ") and "1 reproduced, 0 calibrated" in lines[0]
    assert lines[-1].startswith("check passed") and len(lines) <= 3, short.output
    verbose = runner.invoke(app, [*args, "--verbose"])
    assert verbose.exit_code == 0 and "T_regulator" in verbose.output  # the comparison table
    assert verbose.output.strip().splitlines()[-1].startswith("check passed")
