"""The committed results/ against this session's run: nothing may move, and the check can fail.

The same comparison as ``servo check`` (``servo_cli.drift``), on the results the test session
computes once (``conftest.written``).
"""

import shutil

import pandas as pd
import pytest

from servo_cli.defaults import shipped_experiments, spec_files
from servo_cli.drift import RTOL, drift
from servo_cli.loading import load
from servo_cli.summary import README_END, README_START, experiments_table

EXPERIMENTS_DIR = shipped_experiments()

RESULTS = EXPERIMENTS_DIR.parent / "results"
IDS = [p.stem for p in spec_files(EXPERIMENTS_DIR)]  # the README's order: exp2 before exp10


@pytest.mark.reproduction
@pytest.mark.parametrize("exp_id", IDS)
def test_committed_results_have_not_moved(exp_id, written):
    moved = drift(exp_id, RESULTS / exp_id, written(exp_id))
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
    specs = [load(EXPERIMENTS_DIR / f"{i}.toml") for i in IDS]
    table = experiments_table(RESULTS, specs)
    readme = (EXPERIMENTS_DIR.parent / "README.md").read_text()
    assert readme.split(README_START, 1)[1].split(README_END, 1)[0].strip() == table
    assert table in (RESULTS / "REPORT.md").read_text()


@pytest.mark.parametrize("exp_id", IDS)
def test_no_placeholder_is_left_in_a_committed_comparison(exp_id):
    notes = pd.read_csv(RESULTS / exp_id / "comparison.csv", keep_default_na=False).note
    assert not notes.str.contains("[{}]", regex=True).any()
    assert not notes.str.contains("\n", regex=False).any()
