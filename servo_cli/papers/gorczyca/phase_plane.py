"""Time-optimal control of paper A in closed form and by phase-plane quadrature (Secs. 3.1-3.2).

All functions are pure and vectorised where it makes sense; nothing here simulates the rig.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad
from scipy.optimize import brentq, root

from servo_cli.numerics import portable

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BangBang:
    """A one-switch bang-bang solution: u = +1 on [0, t1), u = -1 on [t1, T).

    Attributes
    ----------
    t1 : float
        Switching time [s].
    T : float
        Horizon [s], the time at which the target is reached.
    x2_peak : float
        Velocity at the switch [rad/s].
    """

    t1: float
    T: float
    x2_peak: float


def switching_curve(z2: ArrayLike, a: float, b: float) -> Array:
    """Return z1 = phi(z2), the switching curve of the linear model (Sec. 3.1, paper A).

    phi(z2) = (1/a) (z2 - (b/a) ln(1 + (a/b) z2)) for z2 <= 0 (the u = +1 arc into the origin)
    and (1/a) (z2 + (b/a) ln(1 - (a/b) z2)) for z2 >= 0 (the u = -1 arc). Both are Eq. (13) with
    z(0) = 0, and follow from Eqs. (11)-(12). The logarithm is ``servo_cli.numerics.portable``'s:
    the regulator decides from it at every sample of a quantised rig, so its bits must not depend
    on the CPU.
    """
    z2 = np.asarray(z2, dtype=float)
    r = a / b
    with np.errstate(invalid="ignore", divide="ignore"):
        neg = (z2 - portable.log1p(r * np.minimum(z2, 0.0)) / r) / a
        pos = (z2 + portable.log1p(-r * np.maximum(z2, 0.0)) / r) / a
    return np.where(z2 <= 0.0, neg, pos)


def regulator(z1: ArrayLike, z2: ArrayLike, a: float, b: float) -> Array:
    """Time-optimal feedback u = rho(z), Eq. (14) of paper A, with its tie-break corrected.

    u = -1 above the switching curve (z1 > phi(z2)) and +1 below it. On the curve itself the
    printed Eq. (14) gives u = -1 for z2 < 0 and u = +1 for z2 > 0; that is swapped: the arc with
    z2 < 0 is the u = +1 trajectory into the origin (phi for z2 <= 0 is Eq. 13 with u = +1), so on
    it u = +1, and on the z2 > 0 arc u = -1. Here: u = -sgn(z2) on the curve, 0 at the origin.
    """
    z1 = np.asarray(z1, dtype=float)
    z2 = np.asarray(z2, dtype=float)
    phi = switching_curve(z2, a, b)
    return np.where(z1 > phi, -1.0, np.where(z1 < phi, 1.0, -np.sign(z2)))


def linear_time_optimal(a: float, b: float, x1f: float) -> BangBang:
    """Closed-form time-optimal rest-to-rest solution of the linear model (Sec. 3.1, paper A).

    From rest at x1 = 0 to rest at x1f > 0 with |u| <= 1. With tau = -1/a and v_inf = -b/a,
    u = +1 up to t1 gives x2(t1) = v_inf (1 - w), w = exp(-t1 / tau) (Eq. 11), and u = -1 then
    stops the motor after s = tau ln(2 - w). Eq. (12) on both arcs gives the travelled angle
    v_inf (t1 - s), so w (2 - w) = q := exp(-x1f a^2 / b), hence
    ``t1 = -tau ln(1 - sqrt(1 - q))`` and ``T = 2 t1 - x1f / v_inf``.
    """
    tau, v_inf = -1.0 / a, -b / a
    q = portable.exp(-x1f * a * a / b)
    w = 1.0 - np.sqrt(1.0 - q)
    t1 = -tau * portable.log(w)
    return BangBang(t1=float(t1), T=float(2.0 * t1 - x1f / v_inf), x2_peak=float(v_inf * (1 - w)))


def linear_time_optimal_inverse(
    t1: float, T: float, x1f: float, a0: float, b0: float
) -> tuple[float, float, float]:
    """Return the linear model (a, b) whose time-optimal solution has switch t1 and horizon T.

    Inverts ``linear_time_optimal`` (Sec. 3.1, paper A): the two equations t1(a, b) = t1 and
    T(a, b) = T of the closed form are solved by ``scipy.optimize.root`` from (a0, b0), in the
    variables ln(-a) and ln(b) (so the iterates keep a < 0 < b). A solution exists for
    t1 < T < 2 t1: the top speed -b/a is then x1f / (2 t1 - T) (``linear_time_optimal``).

    Returns
    -------
    a, b : float
        Coefficients of Eq. (3) [1/s, rad/s^2].
    residual : float
        max(|t1(a, b) - t1|, |T(a, b) - T|) [s] of the forward closed form at the solution.

    Raises
    ------
    ValueError
        The solver did not bring the residual down to 1e-12 T.
    """

    def miss(v: Array) -> list[float]:
        sol = linear_time_optimal(-float(portable.exp(v[0])), float(portable.exp(v[1])), x1f)
        return [sol.t1 - t1, sol.T - T]

    start = [float(portable.log(-a0)), float(portable.log(b0))]
    found = root(miss, start, method="hybr", options={"xtol": 1e-14})
    residual = float(np.max(np.abs(miss(found.x))))
    if not residual <= 1e-12 * T:  # converged to rounding, whether or not xtol was reached
        raise ValueError(f"no (a, b) gives t1 = {t1} s, T = {T} s: {found.message}")
    return -float(portable.exp(found.x[0])), float(portable.exp(found.x[1])), residual


def switching_curve_entry(M: float, a: float, b: float) -> float:
    """Return the velocity z2 > 0 at which the switching curve enters the band |z1| < M.

    The root of phi(z2) = -M on the u = -1 arc (``switching_curve``, Sec. 3.1, paper A): the
    time-suboptimal regulator of Sec. 3.1 starts shrinking its bound there. phi falls from 0
    without bound on z2 >= 0, so the root exists for every M > 0.
    """
    hi = -b / a
    while switching_curve(hi, a, b) + M > 0.0:
        hi *= 2.0
    return float(brentq(lambda z2: float(switching_curve(z2, a, b)) + M, 0.0, hi, xtol=1e-14))


def coasting_angle(decel: Callable[[float], float], V: float) -> float:
    """Return the angle covered from x2 = V > 0 to rest with the control off (u = 0).

    With dx2/dt = -decel(x2), decel > 0 for x2 > 0, dx1 = x2 dt = x2 dx2 / -decel(x2), so the
    angle is ``int_0^V x2 / decel(x2) dx2``, finite although the arctan smoothing of Eq. (16)
    makes the time to rest infinite.
    """
    return _integral(lambda x: x / decel(x), V)


def _integral(f: Callable[[float], float], V: float) -> float:
    """Return int_0^V f dx2 by adaptive quadrature, refined near the friction jump at 0."""
    pts = [p for p in (1e-5, 1e-4, 1e-3, 1e-2) if p < V]
    return float(quad(f, 0.0, V, points=pts or None, limit=400, epsabs=1e-12, epsrel=1e-11)[0])


def nonlinear_time_optimal(
    accel: Callable[[float, float], float], x1f: float, x2_search: float = 20.0
) -> BangBang:
    """Time-optimal rest-to-rest bang-bang solution of a model dx2 = accel(x2, u) by quadrature.

    For x2 > 0 the phase-plane trajectories of u = +1 and u = -1 give, for a peak velocity V,
    the angle ``int_0^V x2 / accel(x2, +1) dx2 + int_0^V x2 / -accel(x2, -1) dx2`` and the times
    ``t1 = int_0^V dx2 / accel(x2, +1)`` and ``T - t1 = int_0^V dx2 / -accel(x2, -1)``. V is the
    root of angle(V) = x1f. An independent check on the switching-time solvers (Sec. 3.2).

    Parameters
    ----------
    accel : callable
        ``accel(x2, u)``, the right-hand side of dx2/dt for scalar x2 and u.
    x1f : float
        Target angle [rad].
    x2_search : float
        Upper end of the search for the top speed, where accel(x2, +1) = 0.

    Raises
    ------
    ValueError
        If the top speed or the peak velocity is not bracketed.
    """

    def angle(V: float) -> float:
        up = _integral(lambda x: x / accel(x, 1.0), V)
        down = _integral(lambda x: -x / accel(x, -1.0), V)
        return up + down - x1f

    top = brentq(lambda v: accel(v, 1.0), 1e-3, x2_search, xtol=1e-14)
    V = brentq(angle, 1e-6, top * (1.0 - 1e-6), xtol=1e-14, rtol=1e-14)
    t1 = _integral(lambda x: 1.0 / accel(x, 1.0), V)
    t2 = _integral(lambda x: -1.0 / accel(x, -1.0), V)
    return BangBang(t1=t1, T=t1 + t2, x2_peak=V)
