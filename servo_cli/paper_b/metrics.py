"""Tracking numbers of a pulse-following run (Sec. 6 of paper B, Figs. 2-3).

Definitions, for the steps of the reference at or after ``t_from`` (each step lasts until the
next switch):

* ``settling`` [s]: time from the switch to the first sample from which
  |theta - u_c| <= band |step| holds until the next switch; NaN if it never holds.
* ``overshoot`` [%]: 100 max(sgn(step) (theta - u_c)) / |step| over the step, at least 0.
* ``rms_error`` [rad]: RMS of theta - u_c over t >= t_from.
* ``saturated`` [-]: share of samples with t >= t_from at the supply bound.

``settling_mean``, ``settling_max``, ``overshoot_mean``, ``overshoot_max`` summarise the steps;
``unsettled`` counts the steps that never settle.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def pulse_metrics(
    t: Array, theta: Array, u_c: Array, Va: Array, V_max: float, t_from: float, band: float = 0.02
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
    Va : numpy.ndarray
        Applied voltage (K,) [V].
    V_max : float
        Supply bound [V].
    t_from : float
        Start of the evaluated part (after the first transient) [s].
    band : float
        Settling band, a fraction of the step.
    """
    switches = np.flatnonzero(np.diff(u_c) != 0.0) + 1
    switches = switches[t[switches] >= t_from - 1e-9]
    bounds = np.append(switches, len(t))
    settling, overshoot = [], []
    for start, end in itertools.pairwise(bounds):
        step = u_c[start] - u_c[start - 1]
        err = theta[start:end] - u_c[start:end]
        outside = np.flatnonzero(np.abs(err) > band * abs(step))
        if outside.size == 0:
            settling.append(0.0)
        elif outside[-1] + 1 < end - start:
            settling.append(float(t[start + outside[-1] + 1] - t[start]))
        else:
            settling.append(math.nan)
        overshoot.append(max(0.0, 100.0 * float(np.max(np.sign(step) * err)) / abs(step)))
    late = t >= t_from - 1e-9
    s = np.array(settling)
    finite = s[np.isfinite(s)]
    return {
        "settling_mean": float(finite.mean()) if finite.size else math.nan,
        "settling_max": float(s.max()) if s.size else math.nan,
        "unsettled": float(np.sum(~np.isfinite(s))),
        "overshoot_mean": float(np.mean(overshoot)) if overshoot else math.nan,
        "overshoot_max": float(np.max(overshoot)) if overshoot else math.nan,
        "rms_error": float(np.sqrt(np.mean((theta[late] - u_c[late]) ** 2))),
        "saturated": float(np.mean(np.abs(Va[late]) >= V_max * (1.0 - 1e-9))),
    }
