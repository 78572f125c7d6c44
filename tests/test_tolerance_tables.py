"""The committed tables of cross-machine tolerances cannot be loosened silently (issue 31).

``servo tolerance`` derives each ``allowed`` of ``results/tolerance/EXP.json`` from what the
table records: max(factor x spread, 1e-9 x |committed value| + 1e-11), factor 4, nothing at all
around a committed value that is not finite (``servo_cli.verify.tolerance.measure``); the table pins
the ``metrics.csv`` it was measured around by its SHA-256. These tests recompute every value from
that definition, and ``servo check`` refuses a table that is not as measured.
"""

import json
import math
import shutil

import pandas as pd
import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.defaults import shipped_experiments, spec_files
from servo_cli.record.files import sha256

RESULTS = shipped_experiments().parent / "results"
IDS = [p.stem for p in spec_files(shipped_experiments())]
CLI = CliRunner()


def _committed_values(exp_id):
    metrics = pd.read_csv(RESULTS / exp_id / "metrics.csv").set_index("metric")["value"]
    reported = pd.read_csv(RESULTS / exp_id / "comparison.csv").set_index("quantity")
    values = metrics.astype(float).to_dict()
    values |= {f"reported.{q}": float(v) for q, v in reported["reproduced"].items()}
    return values


@pytest.mark.parametrize("exp_id", IDS)
def test_every_allowed_value_of_every_committed_table_is_derived_from_its_spread(exp_id):
    path = RESULTS / "tolerance" / f"{exp_id}.json"
    table = json.loads(path.read_text())
    values = _committed_values(exp_id)
    assert table["metrics_sha256"] == sha256(RESULTS / exp_id / "metrics.csv")
    assert table["factor"] == 4.0
    assert set(table["allowed"]) == set(table["spread"]) == set(values)
    wrong = {}
    for name, value in values.items():
        floor = 1e-9 * abs(value) + 1e-11 if math.isfinite(value) else 0.0
        derived = max(4.0 * table["spread"][name], floor)
        if table["allowed"][name] != derived:
            wrong[name] = (table["allowed"][name], derived)
    assert not wrong, f"{path}: allowed values not derived from their spreads: {wrong}"


def _loosened(tmp_path, exp_id, scale=10.0, only=None):
    """A results root holding a copy of results/EXP and its table with allowed values scaled."""
    root = tmp_path / "res"
    shutil.copytree(RESULTS / exp_id, root / exp_id)
    table = json.loads((RESULTS / "tolerance" / f"{exp_id}.json").read_text())
    for name in [only] if only else list(table["allowed"]):
        table["allowed"][name] *= scale
    (root / "tolerance").mkdir()
    (root / "tolerance" / f"{exp_id}.json").write_text(json.dumps(table, indent=1))
    return root


def test_check_refuses_a_table_with_one_allowed_value_changed_before_it_runs(tmp_path, monkeypatch):
    root = _loosened(tmp_path, "exp1", scale=1.000001, only="linear.T")
    monkeypatch.setenv("SERVO_RESULTS", str(root))
    result = CLI.invoke(app, ["check", "exp1"])
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    assert "exp1.json: not as measured: linear.T" in lines[0]
    assert "servo tolerance exp1 --force" in lines[0]
    assert not (root / "check.json").exists()


def test_a_loosened_table_is_measured_again_not_skipped_as_current(tmp_path, monkeypatch):
    root = _loosened(tmp_path, "exp1")
    monkeypatch.setenv("SERVO_RESULTS", str(root))
    result = CLI.invoke(app, ["tolerance", "exp1", "--trials", "1", "--no-environments"])
    assert result.exit_code == 0, result.output
    assert "skipped" not in result.output
    from servo_cli.verify.tolerance import path_of, underived, verified

    table = verified(path_of(root, "exp1"), root / "exp1")
    assert table is not None and underived(table, root / "exp1") == []
