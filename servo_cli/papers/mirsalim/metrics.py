"""Tracking numbers of a pulse-following run (Sec. 6 of paper B, Figs. 2-3).

Definitions, for the steps of the reference at or after ``t_from`` (each step lasts until the
next switch):

* ``settling`` [s]: time from the switch to the first sample from which
  |theta - u_c| <= band |step| holds until the next switch; NaN if it never holds.
* ``rise`` [s]: time from the switch to the first sample at which theta has covered
  ``rise_fraction`` of the step, sgn(step) (theta - u_c before) >= rise_fraction |step|; NaN if
  it never does. Unlike ``settling`` it stays defined under an offset (a load torque).
* ``overshoot`` [%]: 100 max(sgn(step) (theta - u_c)) / |step| over the step, at least 0.
* ``rms_error`` [rad]: RMS of theta - u_c over t >= t_from.
* ``steady_rms`` [rad]: RMS of theta - u_c over the second half of each step (from halfway to
  the next switch): what is left once the step response has died out (noise, offsets).
* ``saturated`` [-]: share of samples with t >= t_from at which the command sits at the supply
  bound. Measured on the controller's command, before the rig's dead zone: after it the
  control never reaches the bound (|u| <= 1 - dead zone).

``settling_mean``, ``settling_max``, ``rise_mean``, ``rise_max``, ``overshoot_mean``,
``overshoot_max`` summarise the steps; ``steps`` counts them and ``unsettled`` counts those that
never settle.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics.compiled import njit

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]


def _summary(values: Array) -> tuple[float, float]:
    """Return (mean over the finite values, max over all: NaN if any is NaN)."""
    finite = values[np.isfinite(values)]
    return (
        float(finite.mean()) if finite.size else math.nan,
        float(values.max()) if values.size else math.nan,
    )


def pulse_metrics(
    t: Array,
    theta: Array,
    u_c: Array,
    u_cmd: Array,
    V_max: float,
    t_from: float,
    band: float = 0.02,
    u_c_before: float | None = None,
    rise_fraction: float = 0.9,
) -> dict[str, float]:
    """Return the tracking numbers (module docstring) of one run.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times (K,).
    theta : numpy.ndarray
        Angle (K,) [rad], true or measured.
    u_c : numpy.ndarray
        Reference at the samples (K,) [rad].
    u_cmd : numpy.ndarray
        Commanded control (K,) [V, or the unit of another paper's control], before the rig's
        dead zone.
    V_max : float
        Supply bound [V].
    t_from : float
        Start of the evaluated part (after the first transient) [s].
    band : float
        Settling band, a fraction of the step.
    u_c_before : float, optional
        The command before the first sample (e.g. the initial angle): the first level then
        counts as a step at t[0].
    rise_fraction : float
        Share of the step that defines ``rise`` (``[metrics]`` rise_fraction; 0.9, the 90 %
        rise time, by default).
    """
    t, theta, u_c = (np.ascontiguousarray(a, dtype=np.float64) for a in (t, theta, u_c))
    switches = np.flatnonzero(np.diff(u_c) != 0.0) + 1
    if u_c_before is not None and u_c[0] != u_c_before:
        switches = np.insert(switches, 0, 0)
    switches = switches[t[switches] >= t_from - 1e-9]
    bounds = np.append(switches, len(t)).astype(np.int64)
    # start = 0 is a switch only when u_c_before is given (inserted above)
    before = math.nan if u_c_before is None else float(u_c_before)
    settling, rise, overshoot, tail = _steps(t, theta, u_c, bounds, before, band, rise_fraction)
    late = t >= t_from - 1e-9
    settling_mean, settling_max = _summary(settling)
    rise_mean, rise_max = _summary(rise)
    overshoot_mean, overshoot_max = _summary(overshoot)
    tails = (theta - u_c)[tail]  # none without steps: steady_rms is then NaN
    return {
        "settling_mean": settling_mean,
        "settling_max": settling_max,
        "steps": float(settling.size),
        "unsettled": float(np.sum(~np.isfinite(settling))),
        "rise_mean": rise_mean,
        "rise_max": rise_max,
        "overshoot_mean": overshoot_mean,
        "overshoot_max": overshoot_max,
        "rms_error": math.sqrt(mean_or_nan((theta[late] - u_c[late]) ** 2)),
        "steady_rms": math.sqrt(mean_or_nan(tails**2)),
        "saturated": mean_or_nan(np.abs(u_cmd[late]) >= V_max * (1.0 - 1e-9)),
    }


@njit(cache=True)
def _steps(
    t: Array,
    theta: Array,
    u_c: Array,
    bounds: IntArray,
    u_c_before: float,
    band: float,
    rise_fraction: float,
) -> tuple[Array, Array, Array, BoolArray]:
    """Settling time, rise time and overshoot of each step [bounds[k], bounds[k + 1]), and the
    samples of the steps' second halves (``steady_rms``), as the module docstring defines them.

    Step k runs from the switch at sample bounds[k] to the next one; its size is u_c there less
    u_c before (``u_c_before`` before sample 0). The overshoot follows ``max(0, ...)`` of
    Python: 0 when the largest signed error is NaN.
    """
    m = bounds.size - 1
    settling, rise, overshoot = np.empty(m), np.empty(m), np.empty(m)
    tail = np.zeros(t.size, dtype=np.bool_)
    for k in range(m):
        start, end = bounds[k], bounds[k + 1]
        before = u_c[start - 1] if start > 0 else u_c_before
        step = u_c[start] - before
        sign = np.sign(step)
        outside = band * abs(step)
        covered = rise_fraction * abs(step)
        last_out, first_covered = -1, -1
        top, unknown = -np.inf, False
        for i in range(start, end):
            err = theta[i] - u_c[i]
            if abs(err) > outside:
                last_out = i
            if first_covered < 0 and sign * (theta[i] - before) >= covered:
                first_covered = i
            signed = sign * err
            if np.isnan(signed):
                unknown = True
            elif signed > top:
                top = signed
        if last_out < 0:
            settling[k] = 0.0
        elif last_out + 1 < end:
            settling[k] = t[last_out + 1] - t[start]
        else:
            settling[k] = np.nan
        rise[k] = t[first_covered] - t[start] if first_covered >= 0 else np.nan
        share = 100.0 * top / abs(step)
        overshoot[k] = 0.0 if unknown or not share > 0.0 else share
        tail[start + (end - start) // 2 : end] = True
    return settling, rise, overshoot, tail


def mean_or_nan(values: NDArray[Any]) -> float:
    """The mean, NaN for no values (a run shorter than t_from), without numpy's warning."""
    return float(np.mean(values)) if values.size else math.nan
