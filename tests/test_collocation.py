"""The multi-arc collocation solver (servo_cli.numerics.collocation) against closed
forms, against scipy's solve_bvp on a one-arc problem, and its Newton matrix against finite
differences."""

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_bvp

from servo_cli.numerics.collocation import JunctionCondition, solve_multiarc
from servo_cli.numerics.collocation_mesh import Mesh, Problem
from servo_cli.papers.gorczyca.mse import bvp
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.mse.lq import QuadraticIndex
from servo_cli.papers.gorczyca.mse.solution import Arc
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A, linear_coefficients
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

P = {k: v.value for k, v in PAPER_A.items()}
INDEX = QuadraticIndex(P["x1f"], q1=P["q1"], q2=P["q2"], R=P["R"])


def _double_integrator(u: float):
    """x1' = x2, x2' = u, with its Jacobian."""

    def f(y, jacobian=True):
        F = np.vstack((y[1], np.full(y.shape[1], u)))
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = 1.0
        return F, J

    return f


def _solve(junction, t1_guess):
    return solve_multiarc(
        [_double_integrator(1.0), _double_integrator(-1.0)],
        (np.eye(2), np.zeros(2)),  # x(0) = 0
        (np.zeros((0, 2)), np.zeros(0)),  # nothing at T
        [junction],
        [t1_guess],
        2.0,
        lambda t: np.vstack((0.5 * t, 0.5 + 0 * t)),
        [np.linspace(0.0, 1.0, 5)] * 2,
        tol=1e-10,
    )


def test_free_junction_time_of_a_bang_bang_arc_pair():
    # u = +1 until x1 = 1/2, then -1, on [0, 2]: the switch is at t = 1 (x1 = t^2 / 2) and the
    # motion ends at rest at x1 = 1; quadratic arcs, which the cubic collocation holds exactly
    sol = _solve(JunctionCondition(np.array([1.0, 0.0]), 0.5), t1_guess=0.6)
    assert sol.status == 0
    assert sol.times[1] == pytest.approx(1.0, abs=1e-12)
    y, k = sol.evaluate(np.array([0.5, 1.5, 2.0]))
    assert k.tolist() == [0, 1, 1]
    np.testing.assert_allclose(y[:, 0], [0.125, 0.5], atol=1e-12)
    np.testing.assert_allclose(y[:, 1], [0.875, 0.5], atol=1e-12)
    np.testing.assert_allclose(y[:, 2], [1.0, 0.0], atol=1e-12)


def test_fixed_junction_time_stays_where_it_is_put():
    # switch at 0.8: x(0.8) = (0.32, 0.8), then x(2) = (0.32 + 0.8 * 1.2 - 0.72, 0.8 - 1.2)
    sol = _solve(None, t1_guess=0.8)
    assert sol.status == 0
    assert sol.times[1] == pytest.approx(0.8, abs=1e-15)
    y, _ = sol.evaluate(np.array([2.0]))
    np.testing.assert_allclose(y[:, 0], [0.56, -0.4], atol=1e-12)


def _canonical_problem():
    model = NonlinearServo(c=P["c"], alpha=100.0, a_minus=A_MINUS, a_plus=A_PLUS)
    am = AffineModel.of(model)
    arcs = [Arc("+1", 1), Arc("interior", 1), Arc("interior", -1)]
    eye = np.eye(5)
    return Problem(
        rhs=tuple(bvp._arc_rhs(a, am, INDEX) for a in arcs),
        A0=eye[[0, 1, 4]],
        b0=np.zeros(3),
        A1=eye[[2, 3]],
        b1=np.zeros(2),
        junctions=(bvp._junction_condition(arcs[0], arcs[1], am, INDEX), None),
        tau=np.array([0.0, 0.5, 3.8, 10.0]),
    )


def test_newton_matrix_against_finite_differences():
    # the banded matrix, unpacked, equals the central differences of the residual vector
    mesh = Mesh(_canonical_problem(), [np.linspace(0, 1, n) for n in (5, 4, 6)])
    rng = np.random.default_rng(0)
    Z = 0.2 * rng.normal(size=mesh.size)
    Z[5::7] = np.abs(Z[5::7]) + 0.5  # arc durations h > 0
    mesh.residual(Z)
    ab, kl, ku = mesh.jacobian(), mesh.kl, mesh.ku
    N = mesh.size
    J = np.zeros((N, N))
    for j in range(N):
        for i in range(max(0, j - ku), min(N, j + kl + 1)):
            J[i, j] = ab[kl + ku + i - j, j]
    fd = np.zeros((N, N))
    for j in range(N):
        e = np.zeros(N)
        e[j] = 1e-7
        fd[:, j] = (mesh.residual(Z + e)[0] - mesh.residual(Z - e)[0]) / 2e-7
    assert np.max(np.abs(J - fd)) < 1e-6 * np.max(np.abs(fd))
    assert np.all(fd[J == 0.0] == 0.0)  # nothing outside the band and the blocks


def test_one_interior_arc_agrees_with_solve_bvp():
    # the linear servo's unbounded LQ problem on [0, 10] with psi(10) = 0: one interior arc,
    # solved by scipy's solve_bvp (its own mesh and Newton) and by solve_multiarc
    a, b = linear_coefficients(P["Ts"], P["n"], P["Ks"], P["vmax"])
    am = AffineModel.of(LinearServo(a=a, b=b))
    rhs = bvp._arc_rhs(Arc("interior", 1), am, INDEX)

    def f(y, jacobian=True):
        return rhs(y, jacobian)

    eye = np.eye(5)
    t0 = np.linspace(0.0, 10.0, 101)
    y0 = np.vstack((INDEX.x1f * (1 - np.exp(-t0)), np.exp(-t0), 0 * t0, 0 * t0, 0 * t0))
    mine = solve_multiarc(
        [f],
        (eye[[0, 1, 4]], np.zeros(3)),
        (eye[[2, 3]], np.zeros(2)),
        [],
        [],
        10.0,
        lambda t: np.vstack([np.interp(t, t0, r) for r in y0]),
        [t0 / 10.0],
        tol=1e-8,
    )
    ref = solve_bvp(
        lambda t, y: f(y)[0],
        lambda ya, yb: np.array([ya[0], ya[1], ya[4], yb[2], yb[3]]),
        t0,
        y0,
        tol=1e-8,
        max_nodes=100_000,
    )
    assert mine.status == 0 and ref.status == 0
    t = np.linspace(0.0, 10.0, 7)
    np.testing.assert_allclose(mine.evaluate(t)[0], ref.sol(t), rtol=1e-6, atol=1e-8)
    assert mine.splines[0](1.0)[4] == pytest.approx(ref.sol(10.0)[4], rel=1e-8)


def test_diverging_newton_is_a_status_not_an_exception():
    # a guess far outside the smoothed friction's range overflows exp: status 4, no warning
    problem = _canonical_problem()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sol = solve_multiarc(
            problem.rhs,
            (problem.A0, problem.b0),
            (problem.A1, problem.b1),
            problem.junctions,
            [0.5, 3.8],
            10.0,
            lambda t: np.vstack((t, 1e3 + t, t, t, t)),
            [np.linspace(0, 1, 5)] * 3,
        )
    assert sol.status == 4
    assert "diverged" in sol.message


def test_an_arc_that_would_need_a_negative_length_is_reported_collapsed():
    # x1 = 1/2 needs t = 1 under u = +1: on a horizon of 0.9 s the second arc would have to
    # last -0.1 s, which Newton reached as a 'solution' before durations were kept positive
    sol = solve_multiarc(
        [_double_integrator(1.0), _double_integrator(-1.0)],
        (np.eye(2), np.zeros(2)),
        (np.zeros((0, 2)), np.zeros(0)),
        [JunctionCondition(np.array([1.0, 0.0]), 0.5)],
        [0.4],
        0.9,
        lambda t: np.vstack((0.5 * t, 0.5 + 0 * t)),
        [np.linspace(0.0, 1.0, 5)] * 2,
        tol=1e-10,
    )
    assert sol.status == 5 and sol.collapsed == 1
    assert "arc 1 shrank to zero length" in sol.message
