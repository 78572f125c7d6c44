"""Compiled drag of Eq. (16) and its first two derivatives, branch by branch (paper A).

drag = c k s g_s(x2) arctan(alpha x2) with k = friction_scale 2/pi and s the branch (+1: Eq. 8,
-1: Eq. 6, each continued across x2 = 0; see ``dynamics``), g_s = a1 x + P(x) exp(k1 x) + Q(x)
exp(k2 x) (Table 1, ``dynamics.layout``). With A = arctan(alpha x), w = A' = alpha / (1 +
alpha^2 x^2) and w' = -2 alpha^3 x / (1 + alpha^2 x^2)^2:

    drag'  = c k s (g' A + g w)                 (the bracket of the adjoint equation, Sec. 3.2)
    drag'' = c k s (g'' A + 2 g' w + g w').

The constants are those of the plant's compiled kernel (``plants.NonlinearServo.kernel``: c,
alpha, friction_scale 2/pi, the 11 a+ of Eq. 8, the 12 a- of Eq. 6), and exp and arctan are
``servo_cli.numerics.portable``'s: the solvers and the rig read one set of numbers, with the same
bits on every CPU. ``tests/test_optimal.py`` checks the derivatives against finite differences.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics.compiled import njit
from servo_cli.numerics.portable import arctan_scalar, exp_scalar

Array = NDArray[np.float64]

# Where each column of Table 1 starts in the kernel's constants, and the number of coefficients
# of P there (Eq. 8: a2..a5; Eq. 6: a2..a6); Q has four in both.
_PLUS, _PLUS_P = 3, 4
_MINUS, _MINUS_P = 14, 5


@njit(inline="always")
def _branch_terms(x: float, c: Array, first: int, n_p: int) -> tuple[float, float, float]:
    """g, g' and g'' of one branch, a1 x + P(x) exp(k1 x) + Q(x) exp(k2 x), with c[first] = a1.

    Horner's scheme for each polynomial and its two derivatives, the highest coefficient first;
    with E = exp(k x), (P E)' = (P' + k P) E and (P E)'' = (P'' + 2 k P' + k^2 P) E.
    """
    g, dg, d2g = c[first] * x, c[first], 0.0
    start = first + 1
    for n in (n_p, 4):
        c0, c1, c2 = 0.0, 0.0, 0.0
        for i in range(n - 1, -1, -1):
            c2 = c2 * x + 2.0 * c1
            c1 = c1 * x + c0
            c0 = c0 * x + c[start + i]
        k = c[start + n]
        e = exp_scalar(k * x)
        g += c0 * e
        dg += (c1 + k * c0) * e
        d2g += (c2 + 2.0 * k * c1 + k * k * c0) * e
        start += n + 1
    return g, dg, d2g


@njit(inline="always")
def drag_terms(x2: float, s: float, p: Array) -> tuple[float, float, float]:
    """drag, drag' and drag'' at x2 on the branch s (+1 or -1) for the kernel's constants p."""
    if s > 0.0:
        g, dg, d2g = _branch_terms(x2, p, _PLUS, _PLUS_P)
    else:
        g, dg, d2g = _branch_terms(x2, p, _MINUS, _MINUS_P)
    alpha = p[1]
    at = arctan_scalar(alpha * x2)
    q = 1.0 + (alpha * x2) ** 2
    w = alpha / q
    dw = -2.0 * alpha**3 * x2 / (q * q)
    k = p[0] * p[2] * s
    return k * g * at, k * (dg * at + g * w), k * (d2g * at + 2.0 * dg * w + g * dw)


@njit(inline="always")
def model_drag(x2: float, s: float, p: Array, linear: bool) -> tuple[float, float, float]:
    """``drag_terms``, or for the linear model (Eqs. 2-3, p = (a, b)) -a x2, -a and 0."""
    if linear:
        return -p[0] * x2, -p[0], 0.0
    return drag_terms(x2, s, p)


@njit("float64[:, ::1](float64[::1], float64[::1], float64[::1])", cache=True)
def drag_array(x2: Array, s: Array, p: Array) -> Array:
    """Rows drag, drag', drag'' (3, N) at the velocities x2 on the branches s (N,)."""
    out = np.empty((3, x2.size))
    for i in range(x2.size):
        out[0, i], out[1, i], out[2, i] = drag_terms(x2[i], s[i], p)
    return out
