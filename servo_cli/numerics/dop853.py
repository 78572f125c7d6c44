"""Compiled DOP853 (Dormand-Prince 8(5,3)) with dense output, for an autonomous ODE held at u.

The method, its coefficients, step-size control and dense output are scipy's ``DOP853`` (scipy's
``dop853_coefficients``; Hairer, Norsett and Wanner, "Solving Ordinary Differential Equations I",
Sec. II.10, and their Fortran code): the order-8 solution, the error of the 5th- and 3rd-order
estimates combined as ``err5^2 / sqrt(err5^2 + 0.01 err3^2)``, SAFETY 0.9, step factors within
[0.2, 10] (at most 1 after a rejection), the initial step of ``select_initial_step`` and the
7th-degree interpolant of three extra stages. The loop is compiled (numba, like the rig's RK4 in
``servo_cli.numerics.rk4``): a solver that integrates a 6-state system a few thousand times per
solve spends its time in scipy's Python step loop otherwise. Sums run in index order with no fused
multiply-add, so a result has the same bits on every CPU as long as the right-hand side does
(``servo_cli.numerics.portable``). ``tests/test_dop853.py`` checks it against scipy's ``solve_ivp``.

The right-hand side is a compiled function of type ``ODE``: ``rhs(y, u, p, out)``, out <- dy/dt
for the state y, the held input u and the constants p.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate._ivp import dop853_coefficients as _dop

from servo_cli.numerics.compiled import njit, types

Array = NDArray[np.float64]

_VEC = types.float64[::1]
ODE_SIGNATURE = types.void(_VEC, types.float64, _VEC, _VEC)
"""Signature of a right-hand side: (y, u, p, out) -> None."""
ODE = types.FunctionType(ODE_SIGNATURE)
OdeFunction = Callable[[Array, float, Array, Array], None]
"""What a compiled right-hand side is to Python: rhs(y, u, p, out)."""

_N_STAGES = _dop.N_STAGES  # 12 stages of the step
_N_EXTENDED = _dop.N_STAGES_EXTENDED  # 16 with the interpolant's three and f at the step's end
_POWER = _dop.INTERPOLATOR_POWER  # 7 coefficient rows of the interpolant
_A = np.ascontiguousarray(_dop.A, dtype=np.float64)
_B = np.ascontiguousarray(_dop.B, dtype=np.float64)
_E3 = np.ascontiguousarray(_dop.E3, dtype=np.float64)
_E5 = np.ascontiguousarray(_dop.E5, dtype=np.float64)
_D = np.ascontiguousarray(_dop.D, dtype=np.float64)
SAFETY, MIN_FACTOR, MAX_FACTOR = 0.9, 0.2, 10.0
MAX_STEPS = 1_000_000
_EXPONENT = -1.0 / 8.0  # -1 / (error estimator order 7 + 1)

_RESULT = types.Tuple((_VEC, types.float64[:, ::1], types.float64[:, :, ::1], types.int64))


@njit(inline="always")
def _rms(v: Array) -> float:
    total = 0.0
    for x in v:
        total += x * x
    return float(np.sqrt(total / v.size))


@njit(inline="always")
def _initial_step(rhs, p, u, y0, f0, span, rtol, atol):  # type: ignore[no-untyped-def]
    """scipy's ``select_initial_step`` for order 7 (Hairer, Norsett, Wanner, Sec. II.4)."""
    n = y0.size
    scale = atol + np.abs(y0) * rtol
    d0, d1 = _rms(y0 / scale), _rms(f0 / scale)
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = min(h0, span)
    f1 = np.empty(n)
    rhs(y0 + h0 * f0, u, p, f1)
    d2 = _rms((f1 - f0) / scale) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
    return min(100.0 * h0, h1, span)


@njit(inline="always")
def _combine(K, row, s, h, y, out):  # type: ignore[no-untyped-def]
    """out <- y + h sum_{j < s} row[j] K[j], summed in index order."""
    for m in range(y.size):
        acc = 0.0
        for j in range(s):
            acc += K[j, m] * row[j]
        out[m] = y[m] + acc * h


@njit(inline="always")
def _grow(a, capacity):  # type: ignore[no-untyped-def]
    out = np.empty((capacity, *a.shape[1:]))
    out[: a.shape[0]] = a
    return out


@njit(inline="always")
def _error(K, h, y, y_new, rtol, atol):  # type: ignore[no-untyped-def]
    """The step's error norm, scipy's ``_estimate_error_norm`` (< 1: the step is accepted)."""
    n = y.size
    e5, e3 = 0.0, 0.0
    for i in range(n):
        scale = atol + max(abs(y[i]), abs(y_new[i])) * rtol
        a5, a3 = 0.0, 0.0
        for j in range(_N_STAGES + 1):
            a5 += K[j, i] * _E5[j]
            a3 += K[j, i] * _E3[j]
        e5 += (a5 / scale) ** 2
        e3 += (a3 / scale) ** 2
    return 0.0 if e5 == 0.0 and e3 == 0.0 else h * e5 / np.sqrt((e5 + 0.01 * e3) * n)


@njit(inline="always")
def _interpolant(K, h, y, y_new, out):  # type: ignore[no-untyped-def]
    """The step's interpolant coefficients into ``out`` (7, n), scipy's ``_dense_output_impl``."""
    for i in range(y.size):
        dy = y_new[i] - y[i]
        out[0, i] = dy
        out[1, i] = h * K[0, i] - dy
        out[2, i] = 2.0 * dy - h * (K[_N_STAGES, i] + K[0, i])
        for r in range(_POWER - 3):
            acc = 0.0
            for j in range(_N_EXTENDED):
                acc += _D[r, j] * K[j, i]
            out[3 + r, i] = h * acc


@njit(
    _RESULT(
        ODE, _VEC, types.float64, _VEC, types.float64, types.float64, types.float64, types.float64
    ),
    cache=True,
)
def dop853(rhs, p, u, y0, t0, t1, rtol, atol):  # type: ignore[no-untyped-def]
    """Integrate dy/dt = rhs(y, u, p) from (t0, y0) to t1 > t0.

    Returns
    -------
    ts : numpy.ndarray
        The accepted step's ends, t0 first and t1 last (m + 1,).
    ys : numpy.ndarray
        The solution there (m + 1, n).
    F : numpy.ndarray
        Each step's interpolant (m, 7, n), scipy's ``Dop853DenseOutput.F`` (see ``dense``).
    status : int
        0 on success, -1 if the step fell below 10 ulp of t, -2 after ``MAX_STEPS`` steps.
    """
    n = y0.size
    capacity = 64
    ts = np.empty(capacity)
    ys = np.empty((capacity, n))
    F = np.empty((capacity, _POWER, n))
    K = np.empty((_N_EXTENDED, n))
    y = y0.copy()
    f = np.empty(n)
    rhs(y, u, p, f)
    y_new = np.empty(n)
    stage = np.empty(n)
    ts[0] = t0
    ys[0] = y
    m = 0
    t = t0
    h_abs = _initial_step(rhs, p, u, y, f, t1 - t0, rtol, atol)
    while t < t1:
        if m + 1 == MAX_STEPS:
            return ts[: m + 1], ys[: m + 1], F[:m], -2
        min_step = 10.0 * (np.nextafter(t, np.inf) - t)
        h_abs = max(h_abs, min_step)
        rejected = False
        while True:
            if h_abs < min_step:
                return ts[: m + 1], ys[: m + 1], F[:m], -1
            t_new = min(t + h_abs, t1)
            h = t_new - t
            h_abs = h
            K[0] = f
            for s in range(1, _N_STAGES):
                _combine(K, _A[s], s, h, y, stage)
                rhs(stage, u, p, K[s])
            _combine(K, _B, _N_STAGES, h, y, y_new)
            rhs(y_new, u, p, K[_N_STAGES])
            error = _error(K, h, y, y_new, rtol, atol)
            if error < 1.0:
                factor = MAX_FACTOR if error == 0.0 else min(MAX_FACTOR, SAFETY * error**_EXPONENT)
                if rejected:
                    factor = min(1.0, factor)
                h_abs *= factor
                break
            h_abs *= max(MIN_FACTOR, SAFETY * error**_EXPONENT)
            rejected = True
        for s in range(_N_STAGES + 1, _N_EXTENDED):  # the interpolant's stages
            _combine(K, _A[s], s, h, y, stage)
            rhs(stage, u, p, K[s])
        if m + 1 == capacity:
            capacity *= 2
            ts, ys, F = _grow(ts, capacity), _grow(ys, capacity), _grow(F, capacity)
        _interpolant(K, h, y, y_new, F[m])
        m += 1
        t = t_new
        ts[m] = t
        f = K[_N_STAGES].copy()
        y = y_new.copy()
        ys[m] = y
    return ts[: m + 1].copy(), ys[: m + 1].copy(), F[:m].copy(), 0


@njit(
    types.float64[:, ::1](_VEC, types.float64[:, ::1], types.float64[:, :, ::1], _VEC), cache=True
)
def dense(ts, ys, F, t):  # type: ignore[no-untyped-def]
    """Evaluate the interpolant at the times t (scipy's ``OdeSolution``): (len(t), n).

    The step of a time is found as scipy finds it (the first step end at or after it; a time at
    a step's end belongs to the step it ends), and the interpolant is evaluated in scipy's
    order: y = y_old + x (1 - x) x ... applied from the highest row down, x the step fraction.
    """
    out = np.empty((t.size, ys.shape[1]))
    m = F.shape[0]
    for q in range(t.size):
        k = np.searchsorted(ts, t[q]) - 1
        k = min(max(k, 0), m - 1)
        x = (t[q] - ts[k]) / (ts[k + 1] - ts[k])
        for i in range(ys.shape[1]):
            acc = 0.0
            for r in range(_POWER):
                acc += F[k, _POWER - 1 - r, i]
                acc *= x if r % 2 == 0 else 1.0 - x
            out[q, i] = acc + ys[k, i]
    return out


@dataclass(frozen=True)
class Trajectory:
    """A DOP853 solution: step ends ``ts`` (m + 1,), states ``ys`` (m + 1, n), interpolant ``F``."""

    ts: Array
    ys: Array
    F: Array

    def at(self, t: Array) -> Array:
        """The solution at the times t within [ts[0], ts[-1]]: (len(t), n)."""
        return dense(self.ts, self.ys, self.F, np.ascontiguousarray(t, dtype=np.float64))


def integrate(
    rhs: OdeFunction, p: Array, u: float, y0: Array, t0: float, t1: float, rtol: float, atol: float
) -> Trajectory:
    """Integrate dy/dt = rhs(y, u, p) from (t0, y0) to t1 > t0 with ``dop853``.

    Raises
    ------
    ArithmeticError
        If the step size fell below 10 ulp of t or the step count reached ``MAX_STEPS``.
    """
    ts, ys, F, status = dop853(
        rhs,
        p,
        float(u),
        np.ascontiguousarray(y0, dtype=np.float64),
        float(t0),
        float(t1),
        rtol,
        atol,
    )
    if status != 0:
        why = "the step fell below 10 ulp of t" if status == -1 else f"{MAX_STEPS} steps"
        raise ArithmeticError(f"DOP853 stopped at t = {ts[-1]:.6g} of {t1:.6g}: {why}")
    return Trajectory(ts, ys, F)
