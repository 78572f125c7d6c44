"""Right-hand sides of paper A's servo models (Sec. 2), and the builders of its plant kinds.

Each plant is a small frozen dataclass with a compiled right-hand side (``kernel``, the form
``servo_cli.numerics.rk4`` integrates) and, from it, ``rhs(x, u)``: ``x`` has shape ``(N, nx)`` (one
row per run, column 0 the angle x1 [rad], column 1 the velocity x2 [rad/s]) and ``u`` shape
``(N,)``; it returns dx/dt of shape ``(N, nx)``. exp and arctan are
``servo_cli.numerics.portable``'s, so a simulation gives the same bits on every CPU.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from servo_cli.numerics.compiled import njit
from servo_cli.numerics.portable import arctan_scalar, exp_scalar
from servo_cli.numerics.rk4 import (
    INTEGRATOR_SIGNATURE,
    RHS_SIGNATURE,
    CompiledPlant,
    Integrator,
    RhsFunction,
    constants,
    rk4_lanes,
)
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, linear_coefficients
from servo_cli.sim.simulate import Measurement

Array = NDArray[np.float64]


# Layout of a column of Table 1 in g's compiled form: g = a1 x + P(x) exp(k1 x) + Q(x) exp(k2 x),
# the coefficients in the order of the table: a1, then P's (lowest first), k1, Q's, k2.
_P_TERMS = {+1: 4, -1: 5}
"""Number of coefficients of P in Eq. (8) (branch +1, x2 > 0) and Eq. (6) (branch -1, x2 < 0);
Q has four in both."""


@njit("float64(float64, float64[::1], int64, int64)", cache=True)
def _two_terms(x: float, c: Array, s: int, n_p: int) -> float:
    """a1 x + P(x) exp(k1 x) + Q(x) exp(k2 x) with the coefficients c[s:] in Table 1's order.

    Horner's form, the highest coefficient first: P(x) = ((p_top x + ...) x + p1) x + p0.
    """
    out = c[s] * x
    first = s + 1
    for n in (n_p, 4):
        acc = x * c[first + n - 1]
        for i in range(n - 2, -1, -1):
            acc = acc + c[first + i]
            if i:
                acc = acc * x
        acc = acc * exp_scalar(c[first + n] * x)
        out = out + acc
        first += n + 1
    return out


@njit("float64(float64, float64[::1], int64, int64)", cache=True)
def _g(x2: float, c: Array, plus: int, minus: int) -> float:
    """g(x2) of Eqs. (6)-(8): Eq. (8) for x2 > 0, Eq. (6) for x2 < 0, 0 at x2 = 0 (Eq. 7)."""
    if x2 > 0.0:
        return _two_terms(x2, c, plus, 4)
    if x2 < 0.0:
        return _two_terms(x2, c, minus, 5)
    return 0.0


@njit("float64[::1](float64[::1], float64[::1])", cache=True)
def _g_array(x2: Array, c: Array) -> Array:
    out = np.empty_like(x2)
    for i in range(x2.size):
        out[i] = _g(x2[i], c, 0, 11)
    return out


def g_static(x2: ArrayLike, a_minus: tuple[float, ...], a_plus: tuple[float, ...]) -> Array:
    """Inverted steady-state characteristic u = g(x2), Eqs. (6)-(8), paper A.

    Parameters
    ----------
    x2 : array_like
        Output-shaft velocity [rad/s].
    a_minus, a_plus : tuple of float
        The 12 coefficients a_i^- (Eq. 6) and the 11 coefficients a_i^+ (Eq. 8) of Table 1.

    Returns
    -------
    numpy.ndarray
        g(x2), with g(0) = 0 (Eq. 7) and the dry-friction jump at zero; the same compiled code
        as the rig's right-hand side (``servo_cli.numerics.portable.exp``).
    """
    x = np.asarray(x2, dtype=float)
    coef = np.array((*a_plus, *a_minus), dtype=float)
    return _g_array(np.ascontiguousarray(x.ravel()), coef).reshape(x.shape)


@njit(RHS_SIGNATURE, cache=True)
def _linear_rhs(x: Array, u: float, w: float, p: Array, out: Array) -> None:
    """Eqs. (2)-(3): dx1 = x2, dx2 = a x2 + b u with p = (a, b)."""
    out[0] = x[1]
    out[1] = p[0] * x[1] + p[1] * u


@njit(INTEGRATOR_SIGNATURE, cache=True, nogil=True)
def _integrate_linear(
    p: Array, X: Array, U: Array, levels: Array, t_switch: Array, t0: float, h: float, substeps: int
) -> Array:
    """``rk4_lanes`` with Eqs. (2)-(3) inlined."""
    return rk4_lanes(_linear_rhs, p, X, U, levels, t_switch, t0, h, substeps)


@dataclass(frozen=True)
class LinearServo(CompiledPlant):
    """Linear model, Eqs. (2)-(3), paper A: dx1 = x2, dx2 = a x2 + b u."""

    state_labels: ClassVar[tuple[str, ...]] = ("x1 [rad]", "x2 [rad/s]")
    outputs: ClassVar[tuple[Measurement, ...]] = (
        Measurement("x1", "encoder"),
        Measurement("x2", "tachogenerator"),
    )

    a: float
    b: float
    nx: int = 2

    def kernel(self) -> tuple[RhsFunction, Array]:
        """Return the compiled right-hand side and its constants (a, b)."""
        return _linear_rhs, constants(self.a, self.b)

    def integrator(self) -> Integrator:
        """Return the compiled RK4 with Eqs. (2)-(3) inlined."""
        return _integrate_linear

    def linearised(self) -> tuple[Array, Array]:
        """Return (A, B) of dx/dt = A x + B u: Eqs. (2)-(3) are linear already."""
        return np.array([[0.0, 1.0], [0.0, self.a]]), np.array([[0.0], [self.b]])


@njit("float64(float64, float64[::1])", cache=True)
def _smoothed(x2: float, p: Array) -> float:
    """(g(x2) s) |arctan(alpha x2)| of Eq. (16), in that order; p = (c, alpha, s, a+, a-)."""
    return (_g(x2, p, 3, 14) * p[2]) * abs(arctan_scalar(p[1] * x2))


@njit("float64[::1](float64[::1], float64[::1])", cache=True)
def _smoothed_array(x2: Array, p: Array) -> Array:
    out = np.empty_like(x2)
    for i in range(x2.size):
        out[i] = _smoothed(x2[i], p)
    return out


@njit(RHS_SIGNATURE, cache=True)
def _nonlinear_rhs(x: Array, u: float, w: float, p: Array, out: Array) -> None:
    """Eq. (16): dx1 = x2, dx2 = c (u - s g(x2) |arctan(alpha x2)|), s = friction_scale (2 / pi),
    p = (c, alpha, s, a+, a-)."""
    out[0] = x[1]
    out[1] = (u - _smoothed(x[1], p)) * p[0]


@njit(INTEGRATOR_SIGNATURE, cache=True, nogil=True)
def _integrate_nonlinear(
    p: Array, X: Array, U: Array, levels: Array, t_switch: Array, t0: float, h: float, substeps: int
) -> Array:
    """``rk4_lanes`` with Eq. (16) inlined."""
    return rk4_lanes(_nonlinear_rhs, p, X, U, levels, t_switch, t0, h, substeps)


@dataclass(frozen=True)
class NonlinearServo(CompiledPlant):
    """Nonlinear model with arctan-smoothed friction, Eqs. (15)-(16), paper A.

    dx1 = x2, dx2 = c (u - (2 / pi) g(x2) |arctan(alpha x2)|). The factor ``friction_scale``
    multiplies g; it is 1 for the paper's model and a calibrated rig property otherwise.
    """

    c: float
    alpha: float
    a_minus: tuple[float, ...]
    a_plus: tuple[float, ...]
    friction_scale: float = 1.0
    nx: int = 2
    state_labels: ClassVar[tuple[str, ...]] = ("x1 [rad]", "x2 [rad/s]")
    outputs: ClassVar[tuple[Measurement, ...]] = (
        Measurement("x1", "encoder"),
        Measurement("x2", "tachogenerator"),
    )

    def kernel(self) -> tuple[RhsFunction, Array]:
        """Return the compiled right-hand side and its constants (c, alpha, s, a+, a-)."""
        scale = self.friction_scale * (2.0 / np.pi)
        return _nonlinear_rhs, constants(self.c, self.alpha, scale, *self.a_plus, *self.a_minus)

    def integrator(self) -> Integrator:
        """Return the compiled RK4 with Eq. (16) inlined."""
        return _integrate_nonlinear

    def g(self, x2: ArrayLike) -> Array:
        """Return the smoothed characteristic (2 / pi) g(x2) |arctan(alpha x2)| of Eq. (16)."""
        x2 = np.asarray(x2, dtype=float)
        flat = np.ascontiguousarray(x2.ravel())
        return _smoothed_array(flat, self.kernel()[1][0]).reshape(x2.shape)


def linear_model(p: Mapping[str, float]) -> LinearServo:
    """Return the linear model (Eqs. 2-3, paper A) of a parameter table (``PAPER_A``)."""
    a, b = linear_coefficients(p["Ts"], p["n"], p["Ks"], p["vmax"])
    return LinearServo(a=a, b=b)


def nonlinear_model(p: Mapping[str, float]) -> NonlinearServo:
    """Return the nonlinear model (Eqs. 15-16, corrected Table 1) of a parameter table.

    a7+ comes from the table (``a7p``) so that a spec can vary the corrected coefficient; the
    rest of Table 1 is ``A_MINUS`` and ``A_PLUS``.
    """
    a_plus = (*A_PLUS[:6], p["a7p"], *A_PLUS[7:])
    return NonlinearServo(c=p["c"], alpha=p["alpha"], a_minus=A_MINUS, a_plus=a_plus)
