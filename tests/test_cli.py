"""The command line through typer's CliRunner; every file goes under tmp_path."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.defaults import shipped_experiments
from servo_cli.record.comparison import COMPARISON_COLUMNS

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


def test_run_writes_every_file(tmp_path):
    out = tmp_path / "exp1"
    result = runner.invoke(app, ["run", "exp1", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert "reproduced" in result.output
    for name in (
        "trajectories.csv",
        "metrics.csv",
        "comparison.csv",
        "manifest.json",
        "phase_plane.png",
        "regulator.png",
        "g_characteristic.png",
    ):
        assert (out / name).is_file(), name
    comparison = pd.read_csv(out / "comparison.csv")
    assert list(comparison.columns) == COMPARISON_COLUMNS
    traj = pd.read_csv(out / "trajectories.csv")
    assert {"run", "t [s]", "x1 [rad]", "x2 [rad/s]", "u [-]"} <= set(traj.columns)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["seed"] == 1 and len(manifest["spec_hash"]) == 64
    assert not list(out.glob("*.tmp"))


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


@pytest.mark.parametrize(
    "command", [[], ["list"], ["show"], ["run"], ["check"], ["tolerance"], ["report"], ["sweep"]]
)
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


def test_version():
    from servo_cli import __version__

    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"servo {__version__}"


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


def test_the_user_guides_spec_example_runs(tmp_path):
    # the first TOML block under "## Writing a spec" (docs/specs.md), pasted into a file as a
    # reader would
    text = (EXPERIMENTS_DIR.parent / "docs" / "specs.md").read_text()
    block = text.split("## Writing a spec", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    path = tmp_path / "mine.toml"
    path.write_text(block)
    result = runner.invoke(
        app, ["run", str(path), "--out", str(tmp_path / "out"), "--format", "json"]
    )
    assert result.exit_code == 0, result.output
    rows = json.loads(result.stdout)  # the rows; the progress line is on stderr
    assert [(r["quantity"], r["status"]) for r in rows] == [("err", "deviation")]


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
    done = subprocess.run(
        [sys.executable, "-c", f"OUT = {str(tmp_path / 'o')!r}\n" + script],
        capture_output=True,
        text=True,
        timeout=90,
        check=False,
    )
    assert done.stdout.split() == ["2", "2"], done.stderr[-2000:]


def test_list_names_both_papers_for_a_cross_paper_experiment():
    records = json.loads(runner.invoke(app, ["list", "--format", "json"]).output)
    papers = {r["id"]: r["paper"] for r in records}
    assert papers["exp10"] == "A and B (neither has it)" and papers["exp4"] == "A"
    readme = (EXPERIMENTS_DIR.parent / "README.md").read_text()
    assert "| exp10 | A and B (neither has it) |" in readme  # the same words as the README's
