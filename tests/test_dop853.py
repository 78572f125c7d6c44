"""The compiled DOP853 (servo_cli.numerics.dop853) against closed forms and scipy's DOP853."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from servo_cli.numerics.compiled import njit
from servo_cli.numerics.dop853 import ODE_SIGNATURE, integrate
from servo_cli.papers.gorczyca.mse.arc_rhs import arc_rhs, linear_arc
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

P = {k: v.value for k, v in PAPER_A.items()}


@njit(ODE_SIGNATURE)
def _damped(y, u, p, out):  # type: ignore[no-untyped-def]
    """A nonlinear test system: y1' = y2, y2' = u - p0 y1 - p1 y2 |y2|."""
    out[0] = y[1]
    out[1] = u - p[0] * y[0] - p[1] * y[1] * abs(y[1])


@njit(ODE_SIGNATURE)
def _blow_up(y, u, p, out):  # type: ignore[no-untyped-def]
    """y' = y^2, y(0) = 1: y = 1 / (1 - t), singular at t = 1."""
    out[0] = y[0] * y[0]


def test_linear_arc_and_its_transition_matrix_match_the_matrix_exponential() -> None:
    """Eqs. (2)-(3) with Phi: x(t) = e^{At} x0 + int e^{As} B u ds and Phi(t) = e^{At}."""
    a, b, u, t1 = -0.69307, 2.81312, 1.0, 2.3
    y0 = np.array([0.1, -0.4, 1.0, 0.0, 0.0, 1.0])
    arc = integrate(linear_arc, np.array([a, b]), u, y0, 0.0, t1, 1e-13, 1e-14)
    A = np.array([[0.0, 1.0], [0.0, a]])
    for t, y in zip(arc.ts[::7], arc.ys[::7], strict=True):
        # augmented exponential: d/dt (x, 1) = [[A, B u], [0, 0]] (x, 1)
        M = np.zeros((3, 3))
        M[:2, :2], M[1, 2] = A, b * u
        x = (expm(M * t) @ np.array([*y0[:2], 1.0]))[:2]
        np.testing.assert_allclose(y[:2], x, rtol=0, atol=2e-13)
        np.testing.assert_allclose(y[2:].reshape(2, 2), expm(A * t), rtol=0, atol=2e-13)


def test_the_step_sequence_is_scipys_at_a_loose_tolerance() -> None:
    """Where the error estimate is far above rounding (rtol 1e-3), scipy's DOP853 and the
    compiled one take the same steps: the same count, step ends within 1e-8 s, and their
    interpolants agree to 1e-10 between the steps."""
    y0, p = np.array([0.2, 0.1]), np.array([4.0, 0.3])
    sol = solve_ivp(
        lambda t, y: [y[1], 1.0 - 4.0 * y[0] - 0.3 * y[1] * abs(y[1])],
        (0.0, 20.0),
        y0,
        method="DOP853",
        rtol=1e-3,
        atol=1e-6,
        dense_output=True,
    )
    arc = integrate(_damped, p, 1.0, y0, 0.0, 20.0, 1e-3, 1e-6)
    assert arc.ts.size == sol.t.size
    np.testing.assert_allclose(arc.ts, sol.t, rtol=0, atol=1e-8)
    t = np.linspace(0.0, 20.0, 1001)
    np.testing.assert_allclose(arc.at(t), sol.sol(t).T, rtol=0, atol=1e-10)


def test_the_interpolant_ends_each_step_at_its_solution() -> None:
    """The dense output at a step's end is that step's solution (to rounding)."""
    arc = integrate(
        _damped, np.array([4.0, 0.3]), 1.0, np.array([0.2, 0.1]), 0.0, 5.0, 1e-10, 1e-12
    )
    np.testing.assert_allclose(arc.at(arc.ts), arc.ys, rtol=0, atol=1e-15)


def test_a_singular_solution_stops_with_an_error() -> None:
    """y = 1 / (1 - t) has no solution past t = 1: the step collapses, an ArithmeticError."""
    with pytest.raises(ArithmeticError, match="10 ulp"):
        integrate(_blow_up, np.zeros(1), 0.0, np.ones(1), 0.0, 2.0, 1e-10, 1e-12)


@pytest.mark.parametrize("x2", [-3.0, -0.5, -1e-4, 0.0, 1e-5, 0.3, 3.0])
def test_nonlinear_arc_is_the_affine_model(x2: float) -> None:
    """The compiled arc's dx2/dt and Phi' agree with ``AffineModel.drag`` on both branches."""
    model = NonlinearServo(c=P["c"], alpha=P["alpha"], a_minus=A_MINUS, a_plus=A_PLUS)
    f, p = arc_rhs(model)
    out = np.empty(6)
    f(np.array([0.0, x2, 1.0, 2.0, 3.0, 4.0]), -1.0, p, out)
    drag, slope, _ = AffineModel.of(model).drag(x2, -1 if x2 < 0.0 else 1)
    np.testing.assert_allclose(
        out, [x2, -model.c - drag, 3.0, 4.0, -3.0 * slope, -4.0 * slope], rtol=1e-14, atol=1e-14
    )


def test_linear_arc_reads_the_plants_constants() -> None:
    """``arc_rhs`` of the linear model is dx2 = a x2 + b u with the plant's a and b."""
    f, p = arc_rhs(LinearServo(a=-0.5, b=2.0))
    out = np.empty(2)
    f(np.array([0.0, 3.0]), 1.0, p, out)
    assert out.tolist() == [3.0, -0.5 * 3.0 + 2.0]
