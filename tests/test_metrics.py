"""Metrics on hand-made trajectories, and the comparison's three statuses."""

import math

import numpy as np
import pytest

from servo_cli.metrics import COMPARISON_COLUMNS, compare, first_time_from_which, run_metrics
from servo_cli.spec import Reported


def _traj():
    t = np.arange(0, 501) * 0.01
    x1f = 2.0
    y1 = np.where(t < 3.0, x1f * t / 3.0, x1f * 0.99)  # ramp, then rest 1 % short
    y2 = np.where(t < 3.0, x1f / 3.0, 0.0)
    u = np.where(t < 2.5, 1.0, np.where(t < 3.2, 0.005, 0.0))
    return t, np.column_stack((y1, y2)), u, x1f


def test_run_metrics_follow_their_definitions():
    t, y, u, x1f = _traj()
    m = run_metrics(t, y, u, x1f, 0.0, u_off=0.01, band_x1=0.05, band_x2=0.05, T=2.4)
    assert m["steady_err"] == pytest.approx(1.0)
    assert m["settled"] == 1.0
    assert m["control_time"] == pytest.approx(2.5)  # |u| <= 0.01 from 2.5 s on
    assert m["arrival_time"] == pytest.approx(3.0)
    assert m["x1_T"] == pytest.approx(x1f * 2.4 / 3.0)
    assert m["rel_err_T"] == pytest.approx(100 * (2.4 / 3.0 - 1.0))


def test_control_that_never_dies_out_has_no_control_time():
    t = np.arange(5.0)
    assert math.isnan(first_time_from_which(t, np.array([True, False, True, True, False])))
    assert first_time_from_which(t, np.array([True] * 5)) == 0.0


def _rep(**kw):
    base = dict(paper=2.0, unit="s", source="test", metric="m", tolerance=0.1)
    return Reported(**(base | kw))


def test_compare_statuses():
    reported = {
        "inside": _rep(),
        "outside_with_reason": _rep(reason="explained"),
        "outside": _rep(),
        "relative": _rep(tolerance=0.01, relative=True, metric="r"),
        "missing": _rep(metric="nosuch", reason="explained"),
    }
    metrics = {"m": 2.05, "r": 2.03}
    metrics_out = {"m": 2.5, "r": 2.03}
    rows = compare(metrics, {k: reported[k] for k in ("inside", "relative")})
    assert list(rows.columns) == COMPARISON_COLUMNS
    assert rows.status.tolist() == ["reproduced", "fail"]  # 1.5 % > 1 %, no reason
    rows = compare(metrics_out, reported).set_index("quantity")
    assert rows.loc["outside_with_reason", "status"] == "deviation"
    assert rows.loc["outside_with_reason", "note"] == "explained"
    assert rows.loc["outside", "status"] == "fail"
    assert rows.loc["missing", "status"] == "fail"
    assert rows.loc["outside", "abs_dev"] == pytest.approx(0.5)
    assert rows.loc["outside", "rel_dev"] == pytest.approx(0.25)


def test_fill_puts_measured_numbers_into_notes():
    from servo_cli.metrics import fill

    metrics = {"mv.rms": 0.0123456, "pp.rms": 2.0}
    assert fill("MV {mv.rms:.3g} rad, PP {pp.rms} rad, {nosuch}", metrics) == (
        "MV 0.0123 rad, PP 2 rad, {nosuch}"
    )
