"""The drift table (servo_cli.verify.drift): what moved, from what to what, and what was allowed,
for an experiment's files and a sweep's cells; a committed number that is not finite allows no
drift."""

import math
import shutil

import pandas as pd

from servo_cli.defaults import shipped_experiments
from servo_cli.verify.drift import drift
from servo_cli.verify.tolerance import Tolerances

RESULTS = shipped_experiments().parent / "results"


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
