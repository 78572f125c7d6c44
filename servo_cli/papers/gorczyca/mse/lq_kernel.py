"""Compiled closed loop of the saturated LQ control, the quadratic solver's first guess (paper A).

u = sat(-K (x - xf)) with |u| <= 1 (Eq. 1), on dx1 = x2, dx2 = gain u - drag(x2), with the
running cost S' = L = (1/2)(q1 (x1 - x1f)^2 + q2 x2^2 + R u^2) of Eq. (10) as a third state.
A right-hand side of the type ``servo_cli.numerics.dop853.ODE`` (its input u unused): the
nonlinear drag is ``drag_kernel.drag_terms`` on the branch of sgn x2, the linear one -a x2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics.compiled import njit
from servo_cli.numerics.dop853 import ODE_SIGNATURE
from servo_cli.papers.gorczyca.mse.drag_kernel import model_drag

Array = NDArray[np.float64]

N_CONSTANTS = 8
"""Entries of ``constants`` before the plant kernel's own constants."""


def constants(
    gain: float, x1f: float, q1: float, q2: float, R: float, K: Array, linear: bool, kernel: Array
) -> Array:
    """Pack what ``saturated_lq`` reads: the index, the gain K and the plant's constants."""
    head = [gain, x1f, q1, q2, R, float(K[0]), float(K[1]), float(linear)]
    return np.ascontiguousarray(np.concatenate((head, kernel)), dtype=np.float64)


@njit(ODE_SIGNATURE, cache=True)
def saturated_lq(y: Array, _u: float, c: Array, out: Array) -> None:
    """(x1, x2, S)' under u = sat(-K (x - xf)); the constants c from ``constants``."""
    gain, x1f, q1, q2, R = c[0], c[1], c[2], c[3], c[4]
    p = c[N_CONSTANTS:]
    x2 = y[1]
    e = y[0] - x1f
    u = min(max(-(c[5] * e + c[6] * x2), -1.0), 1.0)
    drag, _, _ = model_drag(x2, -1.0 if x2 < 0.0 else 1.0, p, c[7] > 0.0)
    out[0] = x2
    out[1] = gain * u - drag
    out[2] = 0.5 * (q1 * e**2 + q2 * x2**2 + R * u**2)
