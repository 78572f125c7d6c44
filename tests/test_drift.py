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


def test_the_drift_table_says_what_moved_from_what_to_what_and_what_was_allowed(tmp_path):
    # every kind of row servo check prints, whole: the user reads committed, now and allowed
    from servo_cli.verify.drift import DRIFT_COLUMNS
    from servo_cli.verify.tolerance import allowed

    committed, fresh = RESULTS / "exp1", tmp_path / "exp1"
    shutil.copytree(committed, fresh)
    assert list(drift("exp1", committed, fresh).columns) == DRIFT_COLUMNS  # empty, with columns
    metrics = pd.read_csv(fresh / "metrics.csv")
    values = metrics.set_index("metric")["value"]
    T, gone = values["linear.T"], values["reg_a.arrival_time"]
    metrics.loc[metrics.metric == "linear.T", "value"] = T * (1 + 1e-6)
    metrics = metrics[metrics.metric != "reg_a.arrival_time"]
    metrics = pd.concat([metrics, pd.DataFrame({"metric": ["zz.new"], "value": [1.5]})])
    metrics.to_csv(fresh / "metrics.csv", index=False, float_format="%.17g")
    comparison = pd.read_csv(fresh / "comparison.csv", keep_default_na=False)
    old = comparison.set_index("quantity")
    comparison.loc[comparison.quantity == "t1", "status"] = "fail"
    comparison.loc[comparison.quantity == "T", "note"] = "another text"
    comparison.loc[comparison.quantity == "T_regulator", "reproduced"] = 2.5
    comparison = comparison[comparison.quantity != "t1"].pipe(
        lambda c: pd.concat([c, comparison[comparison.quantity == "t1"].assign(quantity="t1b")])
    )
    comparison.to_csv(fresh / "comparison.csv", index=False)
    limit_T = allowed(T, T * (1 + 1e-6))
    limit_reg = allowed(old.loc["T_regulator", "reproduced"], 2.5)
    rows = drift("exp1", committed, fresh).to_dict("records")
    assert rows == [
        {
            "experiment": "exp1",
            "what": "linear.T",
            "committed": T,
            "now": T * (1 + 1e-6),
            "allowed": f"{limit_T:.2g}",
        },
        {
            "experiment": "exp1",
            "what": "reg_a.arrival_time",
            "committed": gone,
            "now": "absent",
            "allowed": "",
        },
        {"experiment": "exp1", "what": "zz.new", "committed": "absent", "now": 1.5, "allowed": ""},
        {
            "experiment": "exp1",
            "what": "reported.T.note",
            "committed": "(committed text)",
            "now": "(changed text)",
            "allowed": "equal",
        },
        {
            "experiment": "exp1",
            "what": "reported.T_regulator",
            "committed": old.loc["T_regulator", "reproduced"],
            "now": 2.5,
            "allowed": f"{limit_reg:.2g}",
        },
        {
            "experiment": "exp1",
            "what": "reported.t1",
            "committed": "present",
            "now": "absent",
            "allowed": "",
        },
        {
            "experiment": "exp1",
            "what": "reported.t1b",
            "committed": "absent",
            "now": "present",
            "allowed": "",
        },
    ]
    # across machines a reworded note is held to its words, and a missing file is named
    measured = Tolerances("exp1", "", "", 4.0)
    notes = [
        r
        for r in drift("exp1", committed, fresh, measured).to_dict("records")
        if r["what"] == "reported.T.note"
    ]
    assert notes[0]["allowed"] == "equal words"
    (fresh / "comparison.csv").unlink()
    (fresh / "manifest.json").unlink()
    assert drift("exp1", fresh, committed).to_dict("records")[:2] == [
        {
            "experiment": "exp1",
            "what": "manifest.json",
            "committed": "incomplete or missing",
            "now": "",
            "allowed": "a finished run",
        },
        {
            "experiment": "exp1",
            "what": "comparison.csv",
            "committed": "missing",
            "now": "present",
            "allowed": "",
        },
    ]
    rows = drift("exp1", committed, fresh).to_dict("records")
    assert {
        "experiment": "exp1",
        "what": "comparison.csv",
        "committed": "present",
        "now": "missing",
        "allowed": "",
    } in rows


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


def _folder(path, metrics, comparison):
    """A results folder of hand-made metrics.csv and comparison.csv (no manifest)."""
    path.mkdir(parents=True)
    pd.DataFrame({"metric": list(metrics), "value": list(metrics.values())}).to_csv(
        path / "metrics.csv", index=False
    )
    pd.DataFrame(comparison).to_csv(path / "comparison.csv", index=False)
    return path


def test_a_non_finite_committed_number_allows_no_drift_and_a_measured_bound_is_inclusive(
    tmp_path,
):
    # _limit: nothing is allowed around a committed NaN or infinity (a finite value now has
    # moved, whatever the tolerances); _moved: "by more than limit", so exactly limit holds
    rows = [
        {"quantity": "q", "reproduced": 1.0, "status": "reproduced"},
        {"quantity": "s", "reproduced": 1.0, "status": "reproduced"},
    ]
    committed = _folder(tmp_path / "c", {"gone": math.nan, "inf": math.inf, "m": 1.0}, rows)
    rows = [{**rows[0], "reproduced": 1.5}, {**rows[1], "status": "fail"}]
    fresh = _folder(tmp_path / "f", {"gone": 1.0, "inf": 5.0, "m": 1.5}, rows)
    measured = Tolerances("x", "", "", 4.0, allowed={"m": 0.5, "reported.q": 0.5, "inf": 1.0})
    assert drift("x", committed, fresh, measured).map(str).to_dict("records") == [
        {
            "experiment": "x",
            "what": "manifest.json",
            "committed": "incomplete or missing",
            "now": "",
            "allowed": "a finished run",
        },
        {"experiment": "x", "what": "gone", "committed": "nan", "now": "1.0", "allowed": "0"},
        {"experiment": "x", "what": "inf", "committed": "inf", "now": "5.0", "allowed": "1"},
        {
            "experiment": "x",
            "what": "reported.s.status",
            "committed": "reproduced",
            "now": "fail",
            "allowed": "equal",
        },
    ]
    # on the machine that wrote them: 1e-9, so m and reported.q have moved
    assert set(drift("x", committed, fresh).what) == {
        "manifest.json",
        "gone",
        "inf",
        "m",
        "reported.q",
        "reported.s.status",
    }


def test_comparison_tables_without_a_note_column_have_no_note_that_changed(tmp_path):
    rows = [{"quantity": "q", "reproduced": 1.0, "status": "reproduced"}]
    committed = _folder(tmp_path / "c", {"m": 1.0}, rows)
    fresh = _folder(tmp_path / "f", {"m": 1.0}, rows)
    assert set(drift("x", committed, fresh).what) == {"manifest.json"}


def test_a_sweep_cell_that_moved_is_named_with_what_it_was_allowed(tmp_path):
    # sweep_drift: numbers held to the same-machine bound (nothing around NaN or infinity),
    # anything else equal; a table of another shape or missing is named by its shape
    from servo_cli.verify.drift import sweep_drift
    from servo_cli.verify.tolerance import allowed

    runs = {
        "point": [0, 1, 2],
        "run": ["a", "b", "c"],
        "value": [1.0, 2.0, 3.0],
        "x": [math.nan, math.inf, 1.0],
        "kind": [1, 2, 3],
    }
    committed, fresh = tmp_path / "c", tmp_path / "f"
    committed.mkdir()
    fresh.mkdir()
    pd.DataFrame(runs).to_csv(committed / "runs.csv", index=False)
    pd.DataFrame({"a": [1.0, 2.0], "n": [2, 2]}).to_csv(committed / "summary.csv", index=False)
    moved = runs | {
        "run": ["a", "b", "d"],
        "value": [1.0, 2.0 * (1 + 1e-6), 3.0 * (1 + 5e-10)],
        "x": [1.0, 5.0, 1.0],
        "kind": ["one", 2, 3],
    }
    pd.DataFrame(moved).to_csv(fresh / "runs.csv", index=False)
    rows = sweep_drift("s", committed, fresh).map(str).to_dict("records")
    assert rows == [
        {
            "experiment": "s",
            "what": "summary.csv",
            "committed": "2 x 2",
            "now": "missing",
            "allowed": "the same table",
        },
        {
            "experiment": "s",
            "what": "runs.csv[2].run",
            "committed": "c",
            "now": "d",
            "allowed": "equal",
        },
        {
            "experiment": "s",
            "what": "runs.csv[1].value",
            "committed": "2.0",
            "now": str(2.0 * (1 + 1e-6)),
            "allowed": f"{allowed(2.0, 2.0 * (1 + 1e-6)):.2g}",
        },
        {
            "experiment": "s",
            "what": "runs.csv[0].x",
            "committed": "nan",
            "now": "1.0",
            "allowed": "0",
        },
        {
            "experiment": "s",
            "what": "runs.csv[1].x",
            "committed": "inf",
            "now": "5.0",
            "allowed": "0",
        },
        {
            "experiment": "s",
            "what": "runs.csv[0].kind",
            "committed": "1",
            "now": "one",
            "allowed": "equal",
        },
    ]
    # one row more, the same columns: the table is named, not its cells
    pd.DataFrame({k: [*v, v[-1]] for k, v in runs.items()}).to_csv(fresh / "runs.csv", index=False)
    assert sweep_drift("s", committed, fresh).what.tolist() == ["summary.csv", "runs.csv"]
    assert sweep_drift("s", committed, fresh).now.tolist() == ["missing", "4 x 5"]
    assert sweep_drift("s", tmp_path / "none", committed).committed.tolist() == ["missing"] * 2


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
