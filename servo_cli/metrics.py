"""Numbers from trajectories, and the comparison of numbers with a paper.

Arrays in, plain values out. The definitions (also in the README):

* ``rel_err_T`` [%]: relative angle error at the horizon T of a bang-bang run,
  100 (y1(T) - x1f) / x1f, from the measured (encoder) angle.
* ``x2_T`` [rad/s]: measured velocity at T.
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
import re

import numpy as np
import pandas as pd
from numpy.typing import NDArray

Array = NDArray[np.float64]

METRIC_UNITS = {
    "x1_final": "rad",
    "steady_err": "%",
    "control_time": "s",
    "arrival_time": "s",
    "settled": "-",
    "x1_T": "rad",
    "x2_T": "rad/s",
    "rel_err_T": "%",
}
"""Units of the per-run metrics (for axis labels and tables)."""

COMPARISON_COLUMNS = [
    "quantity",
    "unit",
    "paper",
    "reproduced",
    "abs_dev",
    "rel_dev",
    "tolerance",
    "status",
    "note",
]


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
        Horizon of a bang-bang schedule; adds ``x1_T``, ``x2_T`` and ``rel_err_T``.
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
        }
    return out


_FIELD = re.compile(r"\{([A-Za-z0-9_.]+)(?::([^{}]*))?\}")


def fill(text: str, metrics: dict[str, float]) -> str:
    """Replace ``{metric}`` and ``{metric:fmt}`` in a note or reason with measured values.

    Lets a spec state the evidence of a claim in words with the numbers filled in at run time
    (``"MV {mv.rms:.3g} rad against PP {pp.rms:.3g} rad"``); unknown names are left as they are.
    """

    def sub(m: re.Match[str]) -> str:
        name, fmt = m.group(1), m.group(2) or ".4g"
        return format(metrics[name], fmt) if name in metrics else m.group(0)

    return _FIELD.sub(sub, text)


def compare(metrics: dict[str, float], reported: dict) -> pd.DataFrame:
    """Compare reproduced metrics with a paper's reported values.

    Parameters
    ----------
    metrics : dict
        Metric name to value.
    reported : dict
        Quantity name to a ``servo_cli.spec.Reported`` entry (``paper``, ``metric``,
        ``tolerance``, ``relative``, ``unit``, ``reason``, ``note``).

    Returns
    -------
    pandas.DataFrame
        One row per quantity with ``COMPARISON_COLUMNS``. ``status`` is ``reproduced`` within
        the tolerance, ``deviation`` outside it when the spec gives a reason, ``fail`` otherwise
        (also when the metric is missing or not a number). ``{metric}`` fields in notes and
        reasons are filled in (``fill``).
    """
    rows = []
    for name, rep in reported.items():
        value = metrics.get(rep.metric, math.nan)
        abs_dev = value - rep.paper
        rel_dev = abs_dev / rep.paper if rep.paper != 0 else math.nan
        measure = abs(rel_dev) if rep.relative else abs(abs_dev)
        if math.isfinite(measure) and measure <= rep.tolerance:
            status, note = "reproduced", fill(rep.note or "", metrics)
        elif rep.reason and math.isfinite(value):
            status, note = "deviation", fill(rep.reason, metrics)
        else:
            status = "fail"
            note = "metric missing or not finite" if not math.isfinite(value) else "no reason given"
        rows.append(
            {
                "quantity": name,
                "unit": rep.unit,
                "paper": rep.paper,
                "reproduced": value,
                "abs_dev": abs_dev,
                "rel_dev": rel_dev,
                "tolerance": f"{rep.tolerance:g}{' (relative)' if rep.relative else ''}",
                "status": status,
                "note": note,
            }
        )
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)
