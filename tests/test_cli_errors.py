"""Bad input on the command line: a one-line error naming what is wrong and exit 2, never a
traceback."""

import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.defaults import shipped_experiments

EXPERIMENTS_DIR = shipped_experiments()

runner = CliRunner()


def test_unknown_experiment_is_one_line_and_exit_2():
    result = runner.invoke(app, ["run", "nosuch"])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "unknown experiment 'nosuch'" in lines[0]
    assert "Traceback" not in result.output


@pytest.mark.parametrize("args", [["run"], ["run", "exp1", "--all"]])
def test_run_needs_experiments_or_all_and_not_both(args, tmp_path):
    # a bare `servo run` ran all ten experiments into ./results of wherever it was typed
    result = runner.invoke(app, [*args, "--results", str(tmp_path)])
    assert result.exit_code == 2
    assert len(result.output.strip().splitlines()) == 1 and "--all" in result.output
    assert not any(tmp_path.iterdir())


def test_misspelled_key_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "typo.toml"
    bad.write_text((EXPERIMENTS_DIR / "exp1.toml").read_text().replace("t_final =", "t_finl ="))
    result = runner.invoke(app, ["run", str(bad), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "t_finl: unknown key (a typo? nearest: t_final)" in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("item", "said"),
    [
        ("rig.dead_zon=0.1", "--set rig.dead_zon=0.1: unknown key (a typo? nearest: dead_zone)"),
        ("runs.reg_x0.plnt=rig", "unknown key (a typo? nearest: plant)"),
        ("runs.reg_x0.controller.MM=1", "(a typo? nearest: M) (kind 'switching_curve')"),
        ("zzz=1", "unknown key (keys here: id, title, paper,"),
    ],
)
def test_an_unknown_key_names_the_nearest_keys_of_its_table(item, said):
    # the spec's own table at that path, the run's, the controller kind's options
    result = runner.invoke(app, ["run", "exp1", "--set", item])
    assert result.exit_code == 2 and said in result.output, result.output


def test_bad_override_is_one_line_and_exit_2():
    result = runner.invoke(app, ["run", "exp1", "--set", "ts=-1"])
    assert result.exit_code == 2
    assert result.output.strip() == "error: --set ts=-1: Input should be greater than 0"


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
    # before it starts a run may say how long it will take (its last run here: results/exp3)
    lines = [x for x in result.output.strip().splitlines() if not x.startswith("exp3: estimated")]
    assert len(lines) == 1 and "calibration of rig.dead_zone" in lines[0]
    assert "no sign change" in lines[0]


def test_an_unknown_placeholder_is_one_line_and_exit_2(tmp_path):
    text = (EXPERIMENTS_DIR / "exp1.toml").read_text()
    bad = tmp_path / "exp1.toml"
    broken = text.replace('note = "closed form,', 'note = "{nosuch} closed form,')
    assert broken != text  # the spec still has the note this test breaks
    bad.write_text(broken)
    result = runner.invoke(app, ["run", str(bad), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert (
        len(lines) == 1
        and "reported.t1: no run, analysis or parameter gives metric 'nosuch'" in lines[0]
    )
    assert not (tmp_path / "out" / "comparison.csv").exists()


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["run", "exp1", "--out", "{file}"], "exists and is not a folder"),
        (["report", "--results", "{file}", "--no-readme"], "File exists"),
        (["run", "exp1", "--out", "{tmp}/o", "--set", 'title="[/x] oops"'], None),
        # 5 runs of 1e9 / 0.01 + 1 samples each
        (["run", "exp4", "--set", "t_final=1e9", "--out", "{tmp}/o"], "500,000,000,005 samples"),
        (["run", "exp4", "--set", "ts=1e-300", "--out", "{tmp}/o"], "--max-samples"),
        (
            ["sweep", "exp4", "--vary", "t_final=10:1e8:2", "--out", "{tmp}/s"],
            "10,000,000,001 samples",
        ),
        (
            [
                "sweep",
                "exp3",
                "--vary",
                "params.c=2.9:3.1:2",
                "--metric",
                "rel_error_T",
                "--out",
                "{tmp}/s",
            ],
            "nearest: rel_err_T",
        ),
        (
            [
                "sweep",
                "exp3",
                "--vary",
                "params.c=2.9:3.1:2",
                "--metric",
                "rel_err_T",  # exp3 reports analyses' metrics only: no plot by default
                "--scheduler",
                "not a url",
                "--out",
                "{tmp}/s",
            ],
            "cannot reach the Dask scheduler",
        ),
    ],
)
def test_bad_command_lines_are_one_line_errors(tmp_path, args, expected):
    afile = tmp_path / "afile"
    afile.write_text("")
    args = [a.format(file=afile, tmp=tmp_path) for a in args]
    result = runner.invoke(app, args)
    assert "Traceback" not in result.output
    if expected is None:  # user text that looks like markup is shown as it is
        assert result.exit_code == 0, result.output
        assert "[/x] oops" in result.output
        return
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    if args[0] == "sweep" and "--scheduler" in args:  # after the sweep's size, one line
        lines = lines[1:]
    assert len(lines) == 1 and expected in lines[0], result.output


@pytest.mark.parametrize(
    "args",
    [
        ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--seeds", "0"],
        ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--workers", "-1"],
        ["run", "exp1", "--nosuch"],
    ],
)
def test_usage_errors_of_the_installed_command_are_one_line(args):
    import subprocess
    import sys

    done = subprocess.run(
        [sys.executable, "-m", "servo_cli", *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2
    assert done.stdout == "" and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert done.stderr.startswith("error: ")


def test_a_misspelled_run_metric_is_refused_at_load(tmp_path):
    text = (EXPERIMENTS_DIR / "exp4.toml").read_text()
    bad = tmp_path / "typo.toml"
    assert 'metric = "optimal.steady_err"' in text
    bad.write_text(text.replace('metric = "optimal.steady_err"', 'metric = "optimal.steady_error"'))
    result = runner.invoke(app, ["show", str(bad)])  # show loads, runs nothing
    assert result.exit_code == 2
    expected = "run 'optimal' has no metric 'steady_error' (nearest: optimal.steady_err"
    assert expected in result.output


@pytest.mark.parametrize(
    ("args", "blamed"),
    [
        (["--seed", "-1"], "--seed -1: Input should be greater than or equal to 0"),
        (["--set", "=3"], "--set '=3': no key before '=' (expected key.path=value)"),
        (
            ["--set", "rig..dead_zone=3"],
            "--set 'rig..dead_zone=3': an empty key in 'rig..dead_zone'",
        ),
    ],
)
def test_a_bad_option_value_blames_the_option_not_the_spec_file(tmp_path, args, blamed):
    result = runner.invoke(app, ["run", "exp4", *args, "--results", str(tmp_path)])
    assert result.exit_code == 2
    assert result.output.strip() == f"error: {blamed}"
    assert "exp4.toml" not in result.output and not any(tmp_path.iterdir())


def test_an_unknown_experiment_suggests_the_nearest_names(tmp_path):
    result = runner.invoke(app, ["run", "exp44", "--results", str(tmp_path)])
    assert result.exit_code == 2
    assert "unknown experiment 'exp44' (nearest: exp4; known: exp1, exp2," in result.output
