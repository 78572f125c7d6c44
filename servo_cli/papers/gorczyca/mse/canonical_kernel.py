"""Compiled canonical equations of one arc of the quadratic problem, Eq. (10) of paper A.

y = (x1, x2, psi1, psi2, S); with e = x1 - x1f and L = (1/2)(q1 e^2 + q2 x2^2 + R u^2):

    x1'   = x2
    x2'   = gain u - drag(x2)
    psi1' = q1 e                                   (-dH/dx1, H = psi1 x2 + psi2 f2 - L)
    psi2' = -psi1 + drag'(x2) psi2 + q2 x2         (-dH/dx2)
    S'    = L

u is the bound u_b on a bang arc and (gain / R) psi2 on an interior arc (the maximum condition
dH/du = 0). ``canonical`` returns F (5, N) and its Jacobian dF/dy (5, 5, N); the drag of the
nonlinear model is ``drag_kernel.drag_terms`` on the arc's branch, of the linear one -a x2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics.compiled import njit
from servo_cli.papers.gorczyca.mse.drag_kernel import model_drag

Array = NDArray[np.float64]

N_CONSTANTS = 9
"""Entries of ``constants`` before the plant kernel's own constants."""


def constants(
    gain: float,
    x1f: float,
    q1: float,
    q2: float,
    R: float,
    interior: bool,
    u_bang: float,
    branch: int,
    linear: bool,
    kernel: Array,
) -> Array:
    """Pack what ``canonical`` reads: the index, the arc and the plant's kernel constants."""
    head = [gain, x1f, q1, q2, R, float(interior), u_bang, float(branch), float(linear)]
    return np.ascontiguousarray(np.concatenate((head, kernel)), dtype=np.float64)


@njit(
    "Tuple((float64[:, ::1], float64[:, :, ::1]))(float64[:, :], float64[::1], boolean)", cache=True
)
def canonical(y: Array, c: Array, jacobian: bool) -> tuple[Array, Array]:
    """F (5, N) and dF/dy (5, 5, N) of the canonical equations at the columns of y (5, N); dF/dy
    of shape (5, 5, 0) without ``jacobian``."""
    gain, x1f, q1, q2, R = c[0], c[1], c[2], c[3], c[4]
    interior, u_bang, branch, linear = c[5] > 0.0, c[6], c[7], c[8] > 0.0
    p = c[N_CONSTANTS:]
    N = y.shape[1]
    F = np.empty((5, N))
    J = np.zeros((5, 5, N if jacobian else 0))
    du = gain / R if interior else 0.0
    for i in range(N):
        x1, x2, p1, p2 = y[0, i], y[1, i], y[2, i], y[3, i]
        u = gain * p2 / R if interior else u_bang
        drag, slope, curve = model_drag(x2, branch, p, linear)
        e = x1 - x1f
        F[0, i] = x2
        F[1, i] = gain * u - drag
        F[2, i] = q1 * e
        F[3, i] = -p1 + slope * p2 + q2 * x2
        F[4, i] = 0.5 * (q1 * e**2 + q2 * x2**2 + R * u**2)
        if not jacobian:
            continue
        J[0, 1, i] = 1.0
        J[1, 1, i] = -slope
        J[1, 3, i] = gain * du
        J[2, 0, i] = q1
        J[3, 1, i] = curve * p2 + q2
        J[3, 2, i] = -1.0
        J[3, 3, i] = slope
        J[4, 0, i] = q1 * e
        J[4, 1, i] = q2 * x2
        J[4, 3, i] = R * u * du
    return F, J
