"""Numbers from trajectories, and the comparison of numbers with a paper.

Arrays in, plain values out. The definitions (also in the README):

* ``rel_err_T`` [%]: relative angle error at the horizon T of a bang-bang run,
  100 (y1(T) - x1f) / x1f, from the measured (encoder) angle.
* ``x2_T`` [rad/s]: measured velocity at T.
* ``rel_err_rest`` [%]: the other reading of a bang-bang run's error, 100 (y1(t_final) - x1f) / x1f,
  the measured angle once the motor has come to rest after the control is switched off at T
  (``settled`` says whether it has).
* ``steady_err`` [%]: steady-state error of x1, 100 |y1(t_final) - x1f| / x1f, the measured angle
  at the end of the run (long enough for the motor to have come to rest).
* ``control_time`` [s]: the first sample time from which the control applied to the motor
  (after saturation and dead zone) stays within |u| <= u_off until the end of the run; for a
  bang-bang schedule this is T. NaN if the control never dies out.
* ``arrival_time`` [s]: the first sample time with |y1 - x1f| <= band_x1 and |y2 - x2f| <= band_x2.
* ``settled`` [-]: 1 if |y2| <= band_x2 over the last tenth of the run (the motor is at rest, so
  ``steady_err`` is a steady state), else 0.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from servo_cli.errors import SpecError
from servo_cli.placeholders import fill, placeholders, unknown_metrics

Array = NDArray[np.float64]


COMPARISON_COLUMNS = [
    "quantity",
    "unit",
    "paper",
    "reproduced",
    "abs_dev",
    "rel_dev",
    "tolerance",
    "relative",
    "expected_lo",
    "expected_hi",
    "status",
    "note",
]
"""Columns of ``comparison.csv``: ``tolerance`` bounds |abs_dev| (|rel_dev| where ``relative``);
``expected_lo``, ``expected_hi`` are the band a deviation's reason explains (empty if none)."""


def first_time_from_which(t: Array, ok: NDArray[np.bool_]) -> float:
    """Return the first ``t[k]`` such that ``ok[k:]`` all hold, NaN if ``ok[-1]`` fails."""
    if not ok[-1]:
        return math.nan
    bad = np.flatnonzero(~ok)
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


def run_metrics(
    t: Array,
    y: Array,
    u: Array,
    x1f: float,
    x2f: float,
    u_off: float,
    band_x1: float,
    band_x2: float,
    T: float | None = None,
) -> dict[str, float]:
    """Return the metrics of one run (see the module docstring for their definitions).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (K + 1,).
    y : numpy.ndarray
        Measured outputs (K + 1, 2).
    u : numpy.ndarray
        Applied control (K + 1,).
    x1f, x2f : float
        Target state.
    u_off, band_x1, band_x2 : float
        Thresholds of ``control_time`` and ``arrival_time``.
    T : float, optional
        Horizon of a bang-bang schedule; adds ``x1_T``, ``x2_T``, ``rel_err_T`` and
        ``rel_err_rest``.
    """
    inside = (np.abs(y[:, 0] - x1f) <= band_x1) & (np.abs(y[:, 1] - x2f) <= band_x2)
    hits = np.flatnonzero(inside)
    tail = t >= t[-1] - 0.1 * (t[-1] - t[0])
    out = {
        "settled": float(np.all(np.abs(y[tail, 1]) <= band_x2)),
        "x1_final": float(y[-1, 0]),
        "steady_err": float(100.0 * abs(y[-1, 0] - x1f) / x1f),
        "control_time": first_time_from_which(t, np.abs(u) <= u_off),
        "arrival_time": float(t[hits[0]]) if hits.size else math.nan,
    }
    if T is not None:
        k = round(T / (t[1] - t[0]))
        out |= {
            "x1_T": float(y[k, 0]),
            "x2_T": float(y[k, 1]),
            "rel_err_T": float(100.0 * (y[k, 0] - x1f) / x1f),
            "rel_err_rest": float(100.0 * (y[-1, 0] - x1f) / x1f),
        }
    return out


STATUSES = ("reproduced", "calibrated", "by_construction", "deviation", "fail")
"""How a reported number was obtained (``compare``), in the order reports count them."""


def in_band(value: float, band: tuple[float, float] | None) -> bool:
    """Whether ``value`` lies in the closed interval ``band`` (True without a band)."""
    return band is None or (math.isfinite(value) and band[0] <= value <= band[1])


def _status(rep, value: float, metrics: dict[str, float]) -> tuple[str, str]:
    """Return the status and note of one reported number (rules in ``compare``)."""
    measure = abs(value - rep.paper) / abs(rep.paper) if rep.relative else abs(value - rep.paper)
    within = math.isfinite(measure) and measure <= rep.tolerance
    text = fill(rep.reason or rep.note or "", metrics)
    left = [
        f"{name} = {metrics[name]:.6g} left [{lo:g}, {hi:g}]"
        for name, (lo, hi) in rep.evidence.items()
        if not in_band(metrics[name], (lo, hi))
    ]
    if not math.isfinite(value):
        return "fail", "metric not finite"
    if rep.calibrated or rep.by_construction:
        what = "calibrated" if rep.calibrated else "by_construction"
        how = rep.calibrated or rep.by_construction
        if not within:
            return "fail", f"{what} ({how}) yet outside the tolerance: the construction is broken"
        return what, " ".join(f"{how}. {text}".split()) if text else how
    if rep.expected is not None and not in_band(value, rep.expected):
        lo, hi = rep.expected
        left.insert(0, f"value {value:.6g} left [{lo:g}, {hi:g}], the band the reason explains")
    if left:
        return "fail", "; ".join(left)
    if within:
        return "reproduced", text
    if rep.reason:
        return "deviation", text
    return "fail", "outside the tolerance and no reason given"


def compare(metrics: dict[str, float], reported: dict) -> pd.DataFrame:
    """Compare reproduced metrics with a paper's reported values.

    Parameters
    ----------
    metrics : dict
        Metric name to value.
    reported : dict
        Quantity name to a ``servo_cli.spec.Reported`` entry.

    Returns
    -------
    pandas.DataFrame
        One row per quantity with ``COMPARISON_COLUMNS``. ``status``: a ``calibrated`` or
        ``by_construction`` row within the tolerance has that status (outside it: ``fail``);
        any other row is ``reproduced`` within the tolerance and ``deviation`` outside it when
        the spec gives a reason; it is ``fail`` when there is none, when the value is not
        finite, or when the value leaves ``expected`` or an ``evidence`` metric leaves its band
        (the reason no longer describes what was measured). ``{metric}`` fields in notes and
        reasons are filled in (``fill``).

    Raises
    ------
    SpecError
        A reported metric, an evidence metric or a placeholder names no metric.
    """
    rows = []
    for name, rep in reported.items():
        texts = f"{rep.reason or ''} {rep.note or ''}"
        names = [rep.metric, *rep.evidence, *(n for n, _ in placeholders(texts))]
        unknown = unknown_metrics(names, metrics)
        if unknown:
            raise SpecError(f"reported.{name}: no metric {unknown[0]}")
        value = float(metrics[rep.metric])
        status, note = _status(rep, value, metrics)
        abs_dev = value - rep.paper
        lo, hi = rep.expected if rep.expected is not None else (math.nan, math.nan)
        rows.append(
            {
                "quantity": name,
                "unit": rep.unit,
                "paper": rep.paper,
                "reproduced": value,
                "abs_dev": abs_dev,
                "rel_dev": abs_dev / rep.paper if rep.paper != 0 else math.nan,
                "tolerance": rep.tolerance,
                "relative": rep.relative,
                "expected_lo": lo,
                "expected_hi": hi,
                "status": status,
                "note": note,
            }
        )
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)
