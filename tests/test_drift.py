"""The committed results/ against this session's run: nothing may move, and the check can fail.

The same comparison as ``servo check`` (``servo_cli.verify.drift``), on the results the test session
computes once (``conftest.written``).
"""

import math
import os
import shutil

import pandas as pd
import pytest

from servo_cli.defaults import shipped_experiments, spec_files
from servo_cli.report.markdown import README_END, README_START, experiments_table
from servo_cli.spec.loading import load
from servo_cli.verify.drift import drift
from servo_cli.verify.tolerance import RTOL, Tolerances

EXPERIMENTS_DIR = shipped_experiments()

RESULTS = EXPERIMENTS_DIR.parent / "results"
IDS = [p.stem for p in spec_files(EXPERIMENTS_DIR)]  # the README's order: exp2 before exp10


@pytest.mark.reproduction
@pytest.mark.parametrize("exp_id", IDS)
def test_committed_results_have_not_moved(exp_id, written):
    # at the level servo check would use here: 1e-9 on the machine that wrote results/,
    # the measured tolerances elsewhere (servo_cli.verify.drift.level)
    from servo_cli.verify.drift import level

    _, tolerances, _ = level(exp_id, RESULTS / exp_id, RESULTS)
    moved = drift(exp_id, RESULTS / exp_id, written(exp_id), tolerances)
    assert moved.empty, "moved against results/:\n" + moved.to_string(index=False)


def test_drift_names_a_moved_metric_a_changed_status_and_a_missing_file(tmp_path):
    # a copy of the committed exp1 results, then three corruptions of it
    committed = RESULTS / "exp1"
    fresh = tmp_path / "exp1"
    shutil.copytree(committed, fresh)
    assert drift("exp1", committed, fresh).empty
    metrics = pd.read_csv(fresh / "metrics.csv")
    metrics.loc[metrics.metric == "linear.T", "value"] *= 1 + 10 * RTOL
    metrics.to_csv(fresh / "metrics.csv", index=False, float_format="%.17g")
    comparison = pd.read_csv(fresh / "comparison.csv", keep_default_na=False)
    comparison.loc[comparison.quantity == "t1", "status"] = "fail"
    comparison.to_csv(fresh / "comparison.csv", index=False)
    moved = drift("exp1", committed, fresh)
    assert set(moved.what) == {"linear.T", "reported.t1.status"}
    # below the allowed drift nothing is named
    metrics.loc[metrics.metric == "linear.T", "value"] /= 1 + 9.5 * RTOL
    metrics.to_csv(fresh / "metrics.csv", index=False, float_format="%.17g")
    assert set(drift("exp1", committed, fresh).what) == {"reported.t1.status"}
    (fresh / "metrics.csv").unlink()
    assert "metrics.csv" in set(drift("exp1", committed, fresh).what)


def test_readme_table_agrees_with_the_report():
    from servo_cli.report.markdown import TALLY_END, TALLY_START, tally_table

    specs = [load(EXPERIMENTS_DIR / f"{i}.toml") for i in IDS]
    table = experiments_table(RESULTS, specs)
    readme = (EXPERIMENTS_DIR.parent / "README.md").read_text()
    assert readme.split(README_START, 1)[1].split(README_END, 1)[0].strip() == table
    assert table in (RESULTS / "REPORT.md").read_text()
    tally = readme.split(TALLY_START, 1)[1].split(TALLY_END, 1)[0].strip()
    assert tally == tally_table(RESULTS, specs) and "| paper A |" in tally


@pytest.mark.parametrize("exp_id", IDS)
def test_no_placeholder_is_left_in_a_committed_comparison(exp_id):
    notes = pd.read_csv(RESULTS / exp_id / "comparison.csv", keep_default_na=False).note
    assert not notes.str.contains("[{}]", regex=True).any()
    assert not notes.str.contains("\n", regex=False).any()


def _copy_with(tmp_path, exp_id, metric=None, factor=1.0, note=None):
    """A copy of committed results/EXP with one metric scaled or one note replaced."""
    fresh = tmp_path / exp_id
    shutil.copytree(RESULTS / exp_id, fresh)
    if metric is not None:
        metrics = pd.read_csv(fresh / "metrics.csv")
        metrics.loc[metrics.metric == metric, "value"] *= factor
        metrics.to_csv(fresh / "metrics.csv", index=False, float_format="%.17g")
    if note is not None:
        quantity, text = note
        comparison = pd.read_csv(fresh / "comparison.csv", keep_default_na=False)
        comparison.loc[comparison.quantity == quantity, "note"] = text
        comparison.to_csv(fresh / "comparison.csv", index=False)
    return fresh


def test_a_metric_that_turns_nan_on_one_side_has_moved(tmp_path):
    fresh = _copy_with(tmp_path, "exp1", "linear.T", math.nan)
    assert set(drift("exp1", RESULTS / "exp1", fresh).what) == {"linear.T"}
    # and the other way round: NaN committed, a number now (the edited copy's manifest no
    # longer matches its metrics.csv, which is named too)
    assert set(drift("exp1", fresh, RESULTS / "exp1").what) == {"linear.T", "manifest.json"}
    both = _copy_with(tmp_path / "b", "exp1", "linear.T", math.nan)
    assert set(drift("exp1", fresh, both).what) == {"manifest.json"}  # NaN on both: no drift


def test_a_changed_note_is_named_and_across_machines_only_its_words_count(tmp_path):
    note = pd.read_csv(RESULTS / "exp1" / "comparison.csv", keep_default_na=False)
    old = note.loc[note.quantity == "T", "note"].item()
    digits = old.replace("2", "3")  # the same words, other numbers
    assert digits != old
    fresh = _copy_with(tmp_path, "exp1", note=("T", digits))
    assert set(drift("exp1", RESULTS / "exp1", fresh).what) == {"reported.T.note"}
    measured = Tolerances("exp1", "", "", 4.0)  # another machine: no number allowed to move
    assert drift("exp1", RESULTS / "exp1", fresh, measured).empty
    reworded = _copy_with(tmp_path / "w", "exp1", note=("T", old.replace("the", "a")))
    assert set(drift("exp1", RESULTS / "exp1", reworded, measured).what) == {"reported.T.note"}


def test_across_machines_each_number_is_held_to_its_measured_tolerance(tmp_path):
    value = pd.read_csv(RESULTS / "exp1" / "metrics.csv").set_index("metric")["value"]["linear.T"]
    measured = Tolerances("exp1", "", "", 4.0, allowed={"linear.T": 1e-6 * value})
    inside = _copy_with(tmp_path, "exp1", "linear.T", 1 + 0.9e-6)
    outside = _copy_with(tmp_path / "o", "exp1", "linear.T", 1 + 1.1e-6)
    assert set(drift("exp1", RESULTS / "exp1", inside).what) == {"linear.T"}  # same machine
    assert drift("exp1", RESULTS / "exp1", inside, measured).empty
    assert set(drift("exp1", RESULTS / "exp1", outside, measured).what) == {"linear.T"}


def test_the_level_follows_the_fingerprint_and_the_tolerance_table(tmp_path, monkeypatch):
    from servo_cli.record import machine
    from servo_cli.record.files import sha256
    from servo_cli.verify.drift import OTHER, SAME, UNMEASURED, level
    from servo_cli.verify.tolerance import path_of, write

    committed = tmp_path / "results" / "exp1"
    shutil.copytree(RESULTS / "exp1", committed)
    wrote = __import__("json").loads((committed / "manifest.json").read_text())["machine"]["id"]
    monkeypatch.setattr(machine, "fingerprint", lambda: {"id": wrote})
    assert level("exp1", committed, tmp_path / "results")[0] == SAME
    monkeypatch.setattr(machine, "fingerprint", lambda: {"id": "another"})
    assert level("exp1", committed, tmp_path / "results")[0] == UNMEASURED
    table = Tolerances("exp1", sha256(committed / "metrics.csv"), "x", 4.0)
    write(table, path_of(tmp_path / "results", "exp1"))
    kind, tol, who = level("exp1", committed, tmp_path / "results")
    assert (kind, tol, who) == (OTHER, table, wrote)
    write(Tolerances("exp1", "stale", "x", 4.0), path_of(tmp_path / "results", "exp1"))
    assert level("exp1", committed, tmp_path / "results")[0] == UNMEASURED


@pytest.mark.parametrize("exp_id", IDS)
def test_every_committed_result_has_its_machine_and_a_current_tolerance_table(exp_id):
    from servo_cli.verify.tolerance import current_for, path_of, read

    record = __import__("json").loads((RESULTS / exp_id / "manifest.json").read_text())
    assert {"id", "cpu", "numpy_simd", "blas", "libc", "arch", "os"} <= set(record["machine"])
    assert not {"started", "ended", "git", "wall_time_s"} & set(record)  # those are in run.json
    # written by this code: else servo run reruns it and make reproduce rewrites the manifest
    # (not in make test-mutation, whose copy of the package is rewritten by mutmut)
    from servo_cli.record.outputs import code_hash

    if "MUTANT_UNDER_TEST" not in os.environ:
        assert record["code_hash"] == code_hash(), "results/ predate the code: make reproduce"
    table = read(path_of(RESULTS, exp_id))
    assert current_for(table, RESULTS / exp_id / "metrics.csv")
    assert set(table.allowed) >= set(pd.read_csv(RESULTS / exp_id / "metrics.csv").metric)


def test_the_level_line_names_each_level_its_experiments_and_who_wrote_them(monkeypatch):
    from servo_cli.record import machine
    from servo_cli.verify.drift import OTHER, SAME, UNMEASURED, level_line
    from servo_cli.verify.tolerance import FACTOR

    monkeypatch.setattr(machine, "fingerprint", lambda: {"id": "here"})
    monkeypatch.setattr(machine, "describe", lambda record: f"<{record['id']}>")
    head = "drift: this machine is <here>; "
    same = f"numbers held to relative {RTOL:g}"
    assert level_line({"exp1": (SAME, "here"), "exp2": (SAME, "here")}) == (
        f"{head}all: written on this machine, {same}"
    )
    line = level_line(
        {
            "exp1": (SAME, "here"),
            "exp2": (OTHER, "m2"),
            "exp3": (OTHER, "m1"),
            "exp4": (UNMEASURED, "m2"),
        }
    )
    assert line == (
        f"{head}exp1: written on this machine, {same}; exp2, exp3: written on another machine "
        f"(m1, m2), numbers held to the tolerances measured in results/tolerance/ ({FACTOR:g} x "
        "the largest deviation under one-ulp perturbations and other arithmetic), statuses and "
        "note words exactly; exp4: written on another machine with no current tolerance table "
        f"(servo tolerance), {same.replace('numbers ', '')}"
    )


def test_a_result_without_a_machine_was_written_by_an_unknown_one(tmp_path):
    import json

    from servo_cli.verify.drift import UNMEASURED, level

    committed = tmp_path / "results" / "exp1"
    shutil.copytree(RESULTS / "exp1", committed)
    record = json.loads((committed / "manifest.json").read_text())
    del record["machine"]
    (committed / "manifest.json").write_text(json.dumps(record))
    assert level("exp1", committed, tmp_path / "results") == (UNMEASURED, None, "?")
    record["machine"] = {"cpu": "a fingerprint without its id"}
    (committed / "manifest.json").write_text(json.dumps(record))
    assert level("exp1", committed, tmp_path / "results") == (UNMEASURED, None, "?")


def test_on_the_machine_that_wrote_the_results_no_cross_machine_table_applies(
    tmp_path, monkeypatch
):
    # From first principles: the machine that wrote results/ reruns them byte for byte (same
    # spec, seed, code and arithmetic), so there a number that moved by 2e-6 relative has
    # moved, however wide the current table of results/tolerance/ is: that table measures how
    # far other machines' arithmetic moves the numbers and applies only on another machine.
    import json

    from servo_cli.record import machine
    from servo_cli.verify.drift import OTHER, SAME, level
    from servo_cli.verify.tolerance import floor, path_of, read

    root = tmp_path / "results"
    shutil.copytree(RESULTS / "exp1", root / "exp1")
    table = json.loads(path_of(RESULTS, "exp1").read_text())
    value = pd.read_csv(RESULTS / "exp1" / "metrics.csv").set_index("metric")["value"]["linear.T"]
    table["spread"]["linear.T"] = 1e-6 * value  # as if measured: allowed = max(4 x spread, floor)
    table["allowed"]["linear.T"] = max(4.0 * 1e-6 * value, floor(value))
    path_of(root, "exp1").parent.mkdir()
    path_of(root, "exp1").write_text(json.dumps(table))
    fresh = _copy_with(tmp_path / "fresh", "exp1", "linear.T", 1 + 2e-6)
    wrote = json.loads((root / "exp1" / "manifest.json").read_text())["machine"]["id"]

    monkeypatch.setattr(machine, "fingerprint", lambda: {"id": wrote})
    kind, tolerances, who = level("exp1", root / "exp1", root)
    assert (kind, tolerances, who) == (SAME, None, wrote)
    assert set(drift("exp1", root / "exp1", fresh, tolerances).what) == {"linear.T"}

    monkeypatch.setattr(machine, "fingerprint", lambda: {"id": "another machine"})
    kind, tolerances, who = level("exp1", root / "exp1", root)
    assert (kind, tolerances, who) == (OTHER, read(path_of(root, "exp1")), wrote)
    assert drift("exp1", root / "exp1", fresh, tolerances).empty
