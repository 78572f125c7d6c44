"""The committed results/ against a fresh run: drift is named, and README agrees with REPORT."""

import math

import pytest
from conftest import experiment

from servo_cli.report import README_END, README_START, experiments_table, read_comparison
from servo_cli.spec import EXPERIMENTS_DIR, load

RESULTS = EXPERIMENTS_DIR.parent / "results"
IDS = sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml"))


def _allowed(tolerance: str, paper: float) -> float:
    value = float(tolerance.split()[0])
    return value * abs(paper) if "relative" in tolerance else value


@pytest.mark.reproduction
@pytest.mark.parametrize("exp_id", IDS)
def test_committed_comparison_has_not_drifted(exp_id):
    committed = read_comparison(RESULTS / exp_id / "comparison.csv").set_index("quantity")
    fresh = experiment(exp_id).comparison.set_index("quantity")
    assert sorted(fresh.index) == sorted(committed.index), f"{exp_id}: reported quantities changed"
    drifted = []
    for q, row in fresh.iterrows():
        old = committed.loc[q, "reproduced"]
        allowed = _allowed(row["tolerance"], row["paper"])
        same_nan = math.isnan(old) and math.isnan(row["reproduced"])
        if not same_nan and not abs(row["reproduced"] - old) <= allowed:
            drifted.append(f"{exp_id}.{q}: committed {old:.6g}, now {row['reproduced']:.6g}")
    assert not drifted, "drift beyond tolerance: " + "; ".join(drifted)


def test_readme_table_agrees_with_the_report():
    specs = [load(EXPERIMENTS_DIR / f"{i}.toml") for i in IDS]
    table = experiments_table(RESULTS, specs)
    readme = (EXPERIMENTS_DIR.parent / "README.md").read_text()
    assert readme.split(README_START, 1)[1].split(README_END, 1)[0].strip() == table
    assert table in (RESULTS / "REPORT.md").read_text()
