"""The command line through typer's CliRunner; every file goes under tmp_path."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.defaults import shipped_experiments
from servo_cli.record.comparison import COMPARISON_COLUMNS
from servo_cli.report.html import CHECK_FILE

EXPERIMENTS_DIR = shipped_experiments()

runner = CliRunner()
RESULTS = EXPERIMENTS_DIR.parent / "results"


def test_list_shows_every_experiment():
    result = runner.invoke(app, ["list"])
    assert result.exit_code == 0
    for path in EXPERIMENTS_DIR.glob("*.toml"):
        assert path.stem in result.output


def test_show_prints_the_resolved_spec_with_overrides():
    result = runner.invoke(app, ["show", "exp3", "--set", "params.c=3.05", "--seed", "9", "--json"])
    assert result.exit_code == 0
    spec = json.loads(result.output)
    assert spec["params"]["c"] == 3.05 and spec["seed"] == 9
    assert spec["metrics"]["u_off"] == 0.01  # defaults are filled in
    assert spec["params"]["alpha"] == 1000.0  # and every parameter of the table


@pytest.mark.parametrize("exp_id", sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml")))
def test_show_writes_a_spec_that_loads_back_to_the_same_spec(tmp_path, exp_id):
    from servo_cli.spec.forms import spec_hash
    from servo_cli.spec.loading import load

    result = runner.invoke(app, ["show", exp_id])
    assert result.exit_code == 0
    path = tmp_path / "shown.toml"
    path.write_text(result.output)
    assert spec_hash(load(path)) == spec_hash(load(EXPERIMENTS_DIR / f"{exp_id}.toml"))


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


def test_a_variant_gets_its_own_folder_and_the_reference_is_untouched(tmp_path, monkeypatch):
    monkeypatch.setenv("SERVO_RESULTS", str(tmp_path / "results"))
    assert runner.invoke(app, ["run", "exp1"]).exit_code == 0
    reference = tmp_path / "results" / "exp1" / "comparison.csv"
    committed = reference.read_bytes()
    result = runner.invoke(app, ["run", "exp1", "--set", "params.Ts=1.4"])
    assert result.exit_code == 0, result.output
    (variant,) = (tmp_path / "results" / "variants" / "exp1").iterdir()
    assert len(variant.name) == 12 and (variant / "manifest.json").is_file()
    manifest = json.loads((variant / "manifest.json").read_text())
    assert manifest["overrides"] == ["params.Ts=1.4"]
    assert reference.read_bytes() == committed
    # an override that leaves the spec as committed is no variant
    assert runner.invoke(app, ["run", "exp1", "--set", "params.Ts=1.3", "--force"]).exit_code == 0
    assert len(list((tmp_path / "results" / "variants" / "exp1").iterdir())) == 1


@pytest.mark.parametrize("command", [[], ["list"], ["show"], ["run"], ["check"], ["tolerance"],
                                     ["report"], ["sweep"]])  # fmt: skip
def test_every_command_has_help(command):
    result = runner.invoke(app, [*command, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage" in result.output
    if command:
        assert "Examples:" in result.output
    else:  # each command's one-line summary whole, not cut with "..."
        commands = result.output.split("Commands:")[1]
        assert "..." not in commands and len(commands.strip().splitlines()) == 7
    assert runner.invoke(app, [*command, "-h"]).output == result.output  # -h as --help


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


def test_check_warns_when_the_running_versions_differ_from_the_lock(tmp_path, monkeypatch):
    from importlib import metadata

    from servo_cli.verify import environment

    lock = tmp_path / "requirements.lock"
    lock.write_text(f"numpy=={metadata.version('numpy')}.post999\n")
    monkeypatch.setattr(environment, "find_lock", lambda: lock)
    result = runner.invoke(app, ["check", "exp1", "--set", "reported.t1.tolerance=0.02"])
    assert "warning: numpy" in result.output and "locked" in result.output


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

    done = subprocess.run([sys.executable, "-m", "servo_cli", *args], capture_output=True,
                          text=True, timeout=60, check=False)  # fmt: skip
    assert done.returncode == 2
    assert done.stdout == "" and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert done.stderr.startswith("error: ")


def test_an_unreachable_scheduler_is_one_line_within_the_connect_timeout(tmp_path):
    import time

    args = ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--scheduler",
            "tcp://127.0.0.1:1", "--connect-timeout", "2", "--out", str(tmp_path)]  # fmt: skip
    t0 = time.perf_counter()
    result = runner.invoke(app, args)
    assert time.perf_counter() - t0 < 15
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert "cannot reach the Dask scheduler 'tcp://127.0.0.1:1'" in lines[-1]


def test_version():
    from servo_cli import __version__

    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"servo {__version__}"


def test_a_misspelled_run_metric_is_refused_at_load(tmp_path):
    text = (EXPERIMENTS_DIR / "exp4.toml").read_text()
    bad = tmp_path / "typo.toml"
    assert 'metric = "optimal.steady_err"' in text
    bad.write_text(text.replace('metric = "optimal.steady_err"', 'metric = "optimal.steady_error"'))
    result = runner.invoke(app, ["show", str(bad)])  # show loads, runs nothing
    assert result.exit_code == 2
    expected = "run 'optimal' has no metric 'steady_error' (nearest: optimal.steady_err"
    assert expected in result.output


@pytest.mark.reproduction
def test_workers_give_the_files_of_one_process_byte_for_byte(tmp_path, written):
    # exp1 and exp6 in two spawned processes against the session's in-process runs
    args = ["run", "exp1", "exp6", "--workers", "2", "--results", str(tmp_path)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    for exp_id in ("exp1", "exp6"):
        names = sorted(p.name for p in written(exp_id).glob("*.csv"))
        assert names and names == sorted(p.name for p in (tmp_path / exp_id).glob("*.csv"))
        for name in names:
            a, b = (written(exp_id) / name).read_bytes(), (tmp_path / exp_id / name).read_bytes()
            assert a == b, f"{exp_id}/{name}"


def test_a_table_piped_into_a_file_keeps_every_status_word_and_the_notes():
    # stdout that is no terminal gets a 160-column layout: nothing essential is cut
    import io

    from conftest import experiment
    from rich.console import Console

    from servo_cli.cli.tables import comparison_table

    res = experiment("exp4")
    console = Console(width=160, record=True, file=io.StringIO())
    console.print(comparison_table(res.spec, res.comparison, None, 160))
    text = console.export_text()
    for status in ("by_construction", "deviation"):
        assert status in text
    assert "A prediction, not a calibration: the dead zone" in text


def test_format_csv_and_json_put_only_the_rows_on_stdout(tmp_path):
    import io

    import pandas as pd

    listed = runner.invoke(app, ["list", "--format", "json"])
    assert listed.exit_code == 0
    ids = [r["id"] for r in json.loads(listed.stdout)]
    assert ids[:2] == ["exp1", "exp2"] and ids[-1] == "exp10"  # natural order
    ran = runner.invoke(app, ["run", "exp1", "--out", str(tmp_path / "e1"), "--format", "csv"])
    assert ran.exit_code == 0, ran.output
    rows = pd.read_csv(io.StringIO(ran.stdout))
    committed = pd.read_csv(RESULTS / "exp1" / "comparison.csv")
    assert list(rows.columns) == ["experiment", *committed.columns]
    assert rows["expected_lo"].dtype == float and rows["reproduced"].tolist() == pytest.approx(
        committed["reproduced"].tolist(), rel=1e-9
    )
    assert "exp1: ran in" in ran.stderr  # the status line goes to stderr
    checked = runner.invoke(app, ["check", "exp1", "--format", "json"])
    assert checked.exit_code == 0
    records = json.loads(checked.stdout)  # valid JSON: NaN written as null
    assert {r["status"] for r in records} <= {"reproduced", "deviation"}
    assert any(r["expected_lo"] is None for r in records)
    assert "check passed" in checked.stderr
    bad = runner.invoke(app, ["list", "--format", "xml"])
    assert bad.exit_code == 2


def test_a_finished_sweep_reaches_no_scheduler(tmp_path):
    # every batch already on disk: nothing to submit, so no cluster is started or reached
    args = ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--out", str(tmp_path)]
    assert runner.invoke(app, args).exit_code == 0
    again = runner.invoke(
        app, [*args, "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1"]
    )
    assert again.exit_code == 0, again.output
    assert "0 of 1 batches to run" in again.output


def test_the_user_guides_spec_example_runs(tmp_path):
    # the first TOML block under "## Writing a spec" (docs/specs.md), pasted into a file as a
    # reader would
    text = (EXPERIMENTS_DIR.parent / "docs" / "specs.md").read_text()
    block = text.split("## Writing a spec", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "mine.toml"
    path.write_text(block)
    result = runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out"), "--format",
                                 "json"])  # fmt: skip
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)  # the rows; the progress line is on stderr
    assert [(r["quantity"], r["status"]) for r in rows] == [("err", "deviation")]


def test_a_sweep_with_no_reported_run_metric_plots_the_first_and_names_the_others(tmp_path):
    # exp8's reported numbers are its analysis' claims, exp3's its readings: no run metric is
    # reported, so the first of the runs' metrics is drawn (the README's exp3 example drew none)
    args = ["sweep", "exp8", "--vary", "rig.dead_zone=0:0.05:2", "--run", "mv",
            "--set", "t_final=1", "--out", str(tmp_path / "exp8")]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "plotting settling_mean, the first" in result.output
    assert "--metric: B_at_1_final, first." in result.output
    assert [p.name for p in (tmp_path / "exp8").glob("*.png")] == ["settling_mean.png"]
    args = ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--run", "nl_t162",
            "--out", str(tmp_path / "exp3")]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert [p.name for p in (tmp_path / "exp3").glob("*.png")] == ["x1_final.png"]


def test_a_built_in_sweep_plots_under_its_own_title_with_its_fields(tmp_path, monkeypatch):
    # the plots said "exp4_M sweep", not the sweep's title; the plot learns the swept fields
    from servo_cli.record import sweep_files

    seen = {}
    write = sweep_files.write_sweep

    def spy(*args, **kwargs):
        seen["title"], seen["varies"] = args[5], args[7]
        return write(*args, **kwargs)

    monkeypatch.setattr(sweep_files, "write_sweep", spy)
    args = ["sweep", "exp4_M", "--vary", "runs.suboptimal.controller.M=0.01:0.1:2:log",
            "--seeds", "1", "--metric", "settled", "--out", str(tmp_path)]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert seen["title"] == "exp4: time-suboptimal regulator against M"
    assert [(v.path, v.log) for v in seen["varies"]] == [("runs.suboptimal.controller.M", True)]


def test_inside_a_checkout_the_commands_use_its_specs_and_results(monkeypatch):
    # cd tests && servo run exp1 wrote a stray tests/results/ before
    from servo_cli.defaults import experiments_dir, results_dir, shipped_experiments

    root = shipped_experiments().parent
    monkeypatch.delenv("SERVO_RESULTS", raising=False)
    monkeypatch.delenv("SERVO_EXPERIMENTS", raising=False)
    monkeypatch.chdir(root / "tests")
    assert results_dir().resolve() == root / "results"
    assert experiments_dir().resolve() == root / "experiments"


def test_experiment_ids_complete_in_the_shell():
    from servo_cli.cli.common import complete_experiment

    assert complete_experiment("exp1") == ["exp1", "exp10"]
    assert complete_experiment("nothing") == []


def test_piped_tables_show_the_notes_whole(tmp_path):
    result = runner.invoke(app, ["run", "exp1", "--out", str(tmp_path / "exp1")])
    assert result.exit_code == 0
    assert "…" not in result.output and "identification of the linear model" in result.output


def test_a_sweep_after_a_failed_connect_does_not_hang(tmp_path):
    # a failed connect leaves a half-built dask Client; a garbage collection inside the next
    # Client's start (forced here at every thread start) used to deadlock on its finaliser
    import subprocess
    import sys

    script = """
import gc, threading
from typer.testing import CliRunner
from servo_cli.cli.main import app
start = threading.Thread.start
def collecting_start(self):
    gc.collect()
    return start(self)
threading.Thread.start = collecting_start
for address in ("not a url", "tcp://127.0.0.1:1"):
    result = CliRunner().invoke(app, ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2",
        "--scheduler", address, "--connect-timeout", "1", "--out", OUT + address[:3]])
    print(result.exit_code)
"""
    done = subprocess.run([sys.executable, "-c", f"OUT = {str(tmp_path / 'o')!r}\n" + script],
                          capture_output=True, text=True, timeout=90, check=False)  # fmt: skip
    assert done.stdout.split() == ["2", "2"], done.stderr[-2000:]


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


def test_sweep_takes_results_as_run_does(tmp_path):
    args = ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--results", str(tmp_path)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    (folder,) = (tmp_path / "sweeps").iterdir()
    assert folder.name.startswith("exp3-") and (folder / "runs.csv").is_file()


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


def test_list_names_both_papers_for_a_cross_paper_experiment():
    records = json.loads(runner.invoke(app, ["list", "--format", "json"]).output)
    papers = {r["id"]: r["paper"] for r in records}
    assert papers["exp10"] == "A and B (neither has it)" and papers["exp4"] == "A"
    readme = (EXPERIMENTS_DIR.parent / "README.md").read_text()
    assert "| exp10 | A and B (neither has it) |" in readme  # the same words as the README's
