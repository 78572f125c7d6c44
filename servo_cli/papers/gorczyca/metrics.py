"""Per-run metrics of paper A's set-point runs (rest to rest at x1f, Eq. 9 of paper A).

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
* ``leave_time`` [s]: the first sample time after ``arrival_time`` outside that band (the run
  overshoots it or passes through); NaN if it never leaves.
* ``stay_time`` [s]: the first sample time from which the run stays in that band to its end; NaN
  if it ends outside.
* ``settled`` [-]: 1 if |y2| <= band_x2 over the last tenth of the run (the motor is at rest, so
  ``steady_err`` is a steady state), else 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def first_time_from_which(t: Array, ok: NDArray[np.bool_]) -> float:
    """Return the first ``t[k]`` such that ``ok[k:]`` all hold, NaN if ``ok[-1]`` fails."""
    if not ok[-1]:
        return math.nan
    bad = np.flatnonzero(~ok)
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


def rest_to_rest_metrics(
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
        "leave_time": math.nan,
        "stay_time": first_time_from_which(t, inside),
    }
    if hits.size:
        gone = np.flatnonzero(~inside[hits[0] :])
        out["leave_time"] = float(t[hits[0] + gone[0]]) if gone.size else math.nan
    if T is not None:
        k = round(T / (t[1] - t[0]))
        out |= {
            "x1_T": float(y[k, 0]),
            "x2_T": float(y[k, 1]),
            "rel_err_T": float(100.0 * (y[k, 0] - x1f) / x1f),
            "rel_err_rest": float(100.0 * (y[-1, 0] - x1f) / x1f),
        }
    return out
