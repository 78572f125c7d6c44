"""The command line through typer's CliRunner; every file goes under tmp_path."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from servo_cli.cli import app
from servo_cli.metrics import COMPARISON_COLUMNS
from servo_cli.spec import EXPERIMENTS_DIR

runner = CliRunner()


def test_list_shows_every_experiment():
    result = runner.invoke(app, ["list"])
    assert result.exit_code == 0
    for path in EXPERIMENTS_DIR.glob("*.toml"):
        assert path.stem in result.output


def test_show_prints_the_resolved_spec_with_overrides():
    result = runner.invoke(app, ["show", "exp3", "--set", "params.c=3.05", "--seed", "9"])
    assert result.exit_code == 0
    spec = json.loads(result.output)
    assert spec["params"]["c"] == 3.05 and spec["seed"] == 9
    assert spec["metrics"]["u_off"] == 0.01  # defaults are filled in


def test_unknown_experiment_is_one_line_and_exit_2():
    result = runner.invoke(app, ["run", "nosuch"])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "unknown experiment 'nosuch'" in lines[0]
    assert "Traceback" not in result.output


def test_misspelled_key_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "typo.toml"
    bad.write_text((EXPERIMENTS_DIR / "exp1.toml").read_text().replace("t_final =", "t_finl ="))
    result = runner.invoke(app, ["run", str(bad), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "t_finl: unknown key" in lines[0]
    assert not (tmp_path / "out").exists()


def test_bad_override_is_one_line_and_exit_2():
    result = runner.invoke(app, ["run", "exp1", "--set", "ts=-1"])
    assert result.exit_code == 2
    assert "ts: Input should be greater than 0" in result.output


def test_run_writes_every_file(tmp_path):
    out = tmp_path / "exp1"
    result = runner.invoke(app, ["run", "exp1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "reproduced" in result.output
    for name in ("trajectories.csv", "metrics.csv", "comparison.csv", "manifest.json",
                 "phase_plane.png", "regulator.png", "g_characteristic.png"):  # fmt: skip
        assert (out / name).is_file(), name
    comparison = pd.read_csv(out / "comparison.csv")
    assert list(comparison.columns) == COMPARISON_COLUMNS
    traj = pd.read_csv(out / "trajectories.csv")
    assert {"run", "t [s]", "x1 [rad]", "x2 [rad/s]", "u [-]"} <= set(traj.columns)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 1 and len(manifest["spec_hash"]) == 64
    assert not list(out.glob("*.tmp"))


def test_check_fails_on_an_unexplained_deviation(tmp_path):
    # exp1's t1 is reproduced within 0.01 s; shrinking the tolerance without a reason must fail
    result = runner.invoke(
        app, ["check", "exp1", "--out", str(tmp_path), "--set", "reported.t1.tolerance=0.001"]
    )
    assert result.exit_code == 1
    assert "exp1.t1" in result.output


@pytest.mark.reproduction
def test_check_passes_on_the_shipped_specs(tmp_path):
    result = runner.invoke(app, ["check", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output


def test_solver_failure_is_one_line_and_exit_2(tmp_path):
    # the calibration's bracket holds no root: a SolverError, not a traceback
    text = (
        (EXPERIMENTS_DIR / "exp3.toml")
        .read_text()
        .replace("bracket = [0.0, 0.1]", "bracket = [0.0, 0.001]")
    )
    bad = tmp_path / "exp3_bad.toml"
    bad.write_text(text)
    result = runner.invoke(app, ["run", str(bad), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "calibration of rig.dead_zone" in lines[0]
    assert "no sign change" in lines[0]
