"""Right-hand sides of paper A's servo models (Sec. 2), and the builders of its plant kinds.

Each plant is a small frozen dataclass with ``rhs(x, u)``: ``x`` has shape ``(N, nx)`` (one row
per run, column 0 the angle x1 [rad], column 1 the velocity x2 [rad/s]) and ``u`` shape ``(N,)``;
it returns dx/dt of shape ``(N, nx)``. The same code serves one run and a batch of runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, linear_coefficients

Array = NDArray[np.float64]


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
        g(x2), with g(0) = 0 (Eq. 7) and the dry-friction jump at zero.
    """
    x = np.asarray(x2, dtype=float)
    if x.size and x.min() > 0.0:  # one reduction, not two masks and their all()
        return _g_plus(x, a_plus)
    if x.size and x.max() < 0.0:
        return _g_minus(x, a_minus)
    positive, negative = x > 0.0, x < 0.0
    if x.size <= _SMALL:  # a few runs: both branches everywhere, then choose (no fancy indexing)
        with np.errstate(over="ignore", invalid="ignore"):  # the branch not chosen may overflow
            plus, minus = _g_plus(x, a_plus), _g_minus(x, a_minus)
        return np.where(positive, plus, np.where(negative, minus, 0.0))
    out = np.zeros_like(x)
    for mask, branch, a in ((positive, _g_plus, a_plus), (negative, _g_minus, a_minus)):
        if mask.any():  # each branch only where it applies (no overflow, half the work)
            out[mask] = branch(x[mask], a)
    return out


_SMALL = 64
"""Up to this many velocities ``g_static`` evaluates both branches on all of them: numpy's
per-call overhead of masking then dominates the arithmetic (each value is the same either way)."""


def _g_plus(x: Array, a: tuple[float, ...]) -> Array:
    """Eq. (8), paper A, in Horner form (in place: this runs 4 times per RK4 step)."""
    return _two_terms(x, a[0], a[1:5], a[5], a[6:10], a[10])


def _g_minus(x: Array, a: tuple[float, ...]) -> Array:
    """Eq. (6), paper A, in Horner form."""
    return _two_terms(x, a[0], a[1:6], a[6], a[7:11], a[11])


def _two_terms(
    x: Array, a0: float, p: tuple[float, ...], k1: float, q: tuple[float, ...], k2: float
) -> Array:
    """a0 x + P(x) exp(k1 x) + Q(x) exp(k2 x), P and Q by their coefficients, lowest first.

    Every operation is that of the plain expression ``a0 * x + (p0 + x * (p1 + ...)) *
    np.exp(k1 * x) + (...) * np.exp(k2 * x)``, in the same order, so the values are the same
    to the bit; only the temporaries are reused.
    """
    shape = np.shape(x)
    if len(shape) != 1:  # a 0-d x (in place needs arrays) or more dimensions: as a vector
        x = np.ravel(x)
    out = a0 * x
    for coef, k in ((p, k1), (q, k2)):
        acc = x * coef[-1]
        for i in range(len(coef) - 2, -1, -1):
            acc += coef[i]
            if i:
                acc *= x
        e = k * x
        np.exp(e, out=e)
        acc *= e
        out += acc
    return out if len(shape) == 1 else out.reshape(shape)


@dataclass(frozen=True)
class LinearServo:
    """Linear model, Eqs. (2)-(3), paper A: dx1 = x2, dx2 = a x2 + b u."""

    a: float
    b: float
    nx: int = 2

    def rhs(self, x: Array, u: Array) -> Array:
        """Return ``(x2, a x2 + b u)`` row by row."""
        x2 = x[:, 1]
        out = np.empty_like(x)
        out[:, 0] = x2
        out[:, 1] = self.a * x2 + self.b * u
        return out


@dataclass(frozen=True)
class NonlinearServo:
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

    def g(self, x2: ArrayLike) -> Array:
        """Return the smoothed characteristic (2 / pi) g(x2) |arctan(alpha x2)| of Eq. (16)."""
        x2 = np.asarray(x2, dtype=float)
        return self._smoothed(np.atleast_1d(x2)).reshape(x2.shape)

    def _smoothed(self, x2: Array) -> Array:
        """``g`` of a 1-d array, as (friction_scale (2 / pi)) g(x2) |arctan(alpha x2)| in this
        order, with the temporaries reused (this runs 4 times per RK4 step)."""
        at = self.alpha * x2
        np.arctan(at, out=at)
        np.abs(at, out=at)
        g = g_static(x2, self.a_minus, self.a_plus)  # a new array: safe to scale in place
        g *= self.friction_scale * (2.0 / np.pi)
        g *= at
        return g

    def rhs(self, x: Array, u: Array) -> Array:
        """Return ``(x2, c (u - g_smoothed(x2)))`` row by row."""
        x2 = np.ascontiguousarray(x[:, 1])  # one copy; the 25 operations on it then run 18 %
        out = np.empty_like(x)  # faster than on the strided column. Not column_stack: this
        out[:, 0] = x2  # runs 4 times per RK4 step
        g = self._smoothed(x2)  # a new array: u - g and c (u - g) can go into it
        np.subtract(u, g, out=g)
        g *= self.c
        out[:, 1] = g
        return out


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
