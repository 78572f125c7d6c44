"""Compiled right-hand sides of one bang arc of paper A's servo, with its transition matrix.

On an arc u is held at a bound and dx1 = x2, dx2 = gain u - drag(x2) (``dynamics``). With six
states the variational equation rides along: Phi' = A Phi, A = [[0, 1], [0, -drag'(x2)]],
Phi stored row by row in y[2:6] (rows (phi0, phi1), (phi2, phi3)). Both are of the type
``servo_cli.numerics.dop853.ODE`` and read the constants of the plant's own compiled kernel
(``plants.LinearServo.kernel``: (a, b); ``plants.NonlinearServo.kernel``: (c, alpha,
friction_scale 2/pi, a+, a-)), so the solver and the rig share one set of numbers. The nonlinear
drag and drag' are ``drag_kernel.drag_terms`` on the branch of the direction of motion (Eq. 8 at
x2 = 0), with portable exp and arctan: a sweep has the same bits on every CPU.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics.compiled import njit
from servo_cli.numerics.dop853 import ODE_SIGNATURE, OdeFunction
from servo_cli.papers.gorczyca.mse.drag_kernel import drag_terms
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

Array = NDArray[np.float64]


@njit(ODE_SIGNATURE, cache=True)
def nonlinear_arc(y: Array, u: float, p: Array, out: Array) -> None:
    """Eq. (16) on the branch of sgn x2 (x2 = 0 on Eq. 8), and with six states Phi' = A Phi."""
    x2 = y[1]
    drag, slope, _ = drag_terms(x2, -1.0 if x2 < 0.0 else 1.0, p)
    out[0] = x2
    out[1] = p[0] * u - drag
    if y.size > 2:
        out[2] = y[4]
        out[3] = y[5]
        out[4] = -slope * y[4]
        out[5] = -slope * y[5]


@njit(ODE_SIGNATURE, cache=True)
def linear_arc(y: Array, u: float, p: Array, out: Array) -> None:
    """Eqs. (2)-(3), dx2 = a x2 + b u with p = (a, b), and with six states Phi' = A Phi."""
    out[0] = y[1]
    out[1] = p[0] * y[1] + p[1] * u
    if y.size > 2:
        out[2] = y[4]
        out[3] = y[5]
        out[4] = p[0] * y[4]
        out[5] = p[0] * y[5]


def arc_rhs(model: LinearServo | NonlinearServo) -> tuple[OdeFunction, Array]:
    """Return the compiled right-hand side of a bang arc of ``model`` and its constants."""
    p = np.ascontiguousarray(model.kernel()[1][0])
    return (linear_arc if isinstance(model, LinearServo) else nonlinear_arc), p
