"""Paper A's quadratic index (Eq. 10, Sec. 3.5): the LQ gain and its saturated cost, the structural
solutions on both models, their switching-time gradient, the direct method and the readings."""

import math

import numpy as np
import pytest
from paper_a_models import INDEX, X1F, linear_model, nonlinear_model
from scipy.linalg import solve_continuous_are

from servo_cli.papers.gorczyca.analyses.cost_readings import readings_table, standard_readings
from servo_cli.papers.gorczyca.mse import (
    AffineModel,
    cost,
    direct_quadratic,
    lq_gain,
    simulate_lq,
    solve_quadratic,
    solve_structure,
)
from servo_cli.papers.gorczyca.mse.direct import X2_BOUND
from servo_cli.papers.gorczyca.mse.quadratic import _exp, _floored


@pytest.fixture(scope="module")
def quad_nl():
    return solve_quadratic(nonlinear_model(), INDEX)


@pytest.fixture(scope="module")
def lq_nl():
    K, _ = lq_gain(linear_model().a, linear_model().b, INDEX)
    return simulate_lq(nonlinear_model(), K, INDEX, T=1500.0)


def test_lq_gain_against_the_riccati_equation_and_the_paper():
    lin = linear_model()
    K, P_ = lq_gain(lin.a, lin.b, INDEX)
    A = np.array([[0.0, 1.0], [0.0, lin.a]])
    B = np.array([[0.0], [lin.b]])
    Q, R = np.diag([50.0, 1.0]), np.array([[240.0]])
    np.testing.assert_allclose(P_, solve_continuous_are(A, B, Q, R), rtol=1e-12)
    # closed form of this 2 x 2 Riccati equation: K1 = sqrt(q1 / R),
    # K2 = (a + sqrt(a^2 + (b^2 / R) (2 sqrt(q1 R) / b + q2))) / b
    a, b = lin.a, lin.b
    K2 = (a + np.sqrt(a * a + b * b / 240 * (2 * np.sqrt(50 * 240) / b + 1))) / b
    np.testing.assert_allclose(K, [np.sqrt(50 / 240), K2], rtol=1e-12)
    np.testing.assert_allclose(K, [0.4564, 0.3569], atol=5e-5)  # paper A, Sec. 3.5 (4 digits)


def test_saturated_lq_cost_and_its_remainder(lq_nl):
    # Eq. (10) on the saturated LQ trajectory; the motor sticks short of the target and creeps
    # (time constant ~140 s), so the part beyond 1500 s, estimated by the linearised tail, is tiny
    assert lq_nl.remainder < 1e-7
    assert lq_nl.S == pytest.approx(INDEX.S_of(lq_nl.integrals), abs=1e-6)
    K = lq_gain(linear_model().a, linear_model().b, INDEX)[0]
    # the linearised (Lyapunov) tail estimate improves as alpha x2 -> 0 along the creep: at 200 s
    # (alpha x2 = 0.1) it is within 0.2 % of the true rest, at 400 s (0.025) within 1e-4
    for T, rel in ((200.0, 2e-3), (400.0, 1e-4)):
        short = simulate_lq(nonlinear_model(), K, INDEX, T=T)
        rest = lq_nl.S - short.S
        assert short.remainder == pytest.approx(rest, rel=rel)


def test_sampled_cost_matches_the_integrated_cost(lq_nl):
    t = np.linspace(0.0, 20.0, 20_001)
    x = np.column_stack([np.interp(t, lq_nl.t, lq_nl.x[:, i]) for i in range(2)])
    K, _ = lq_gain(linear_model().a, linear_model().b, INDEX)
    u = np.clip(-(K[0] * (x[:, 0] - X1F) + K[1] * x[:, 1]), -1, 1)
    ref = simulate_lq(nonlinear_model(), K, INDEX, T=20.0).S  # the ODE-integrated cost
    assert cost(t, x, u, INDEX, hold=False) == pytest.approx(ref, rel=1e-4)


def test_quadratic_linear_model_structure_and_residuals():
    lin = linear_model()
    res = solve_quadratic(lin, INDEX)
    assert res.structure == ("+1", "interior")
    for key in ("max_condition", "collocation", "hamiltonian", "junction_jump"):
        assert res.residuals[key] < 1e-6
    # on the linear model the saturated LQ control is optimal to within 1e-10: it saturates on
    # [0, t1) and is the exact (unbounded) optimum from x(t1) on
    lq = simulate_lq(lin, lq_gain(lin.a, lin.b, INDEX)[0], INDEX, T=200.0)
    assert res.S_total == pytest.approx(lq.S + lq.remainder, rel=1e-10)


def test_quadratic_nonlinear_structure_and_residuals(quad_nl):
    assert quad_nl.structure == ("+1 x2>0", "interior x2>0", "interior x2<0")
    r = quad_nl.residuals
    assert r["max_condition"] < 1e-6  # u = sat((c / R) psi2)
    assert r["collocation"] < 1e-6
    assert r["hamiltonian"] < 1e-6  # H constant ...
    assert abs(r["H_0"]) < 1e-6  # ... and 0, as on an infinite horizon
    assert r["junction_jump"] < 1e-9
    assert r["branch"] < 1e-20  # x2 has each arc's sign
    assert quad_nl.S_total == pytest.approx(INDEX.S_of(quad_nl.integrals), rel=1e-9)


def _guess_from(res):
    def guess(t):
        t = np.minimum(t, res.T)
        cols = [res.x[:, 0], res.x[:, 1], res.psi[:, 0], res.psi[:, 1], np.zeros(res.t.size)]
        return np.vstack([np.interp(t, res.t, c) for c in cols])

    return guess


def _tail_P(model, branch):
    am = AffineModel.of(model)
    d = float(am.drag(0.0, branch)[1])
    A = np.array([[0.0, 1.0], [0.0, -d]])
    B = np.array([[0.0], [am.gain]])
    return solve_continuous_are(A, B, np.diag([50.0, 1.0]), np.array([[240.0]]))


def test_quadratic_horizon_does_not_matter(quad_nl):
    # splitting the infinite integral at T = 30 s or 60 s changes S + tail by < 1e-8 of S
    nl = nonlinear_model()
    sol = solve_structure(
        nl,
        INDEX,
        quad_nl.arcs,
        quad_nl.switching_times,
        _guess_from(quad_nl),
        60.0,
        P_T=_tail_P(nl, -1),
    )
    z = sol.evaluate(np.array([60.0]))[0][:2, 0] - [X1F, 0.0]
    total = sol.S + 0.5 * z @ _tail_P(nl, -1) @ z
    assert total == pytest.approx(quad_nl.S_total, rel=1e-8)


@pytest.mark.parametrize("problem", ["linear", "nonlinear"])
def test_switching_time_gradient_against_finite_differences(problem, quad_nl):
    # dS/dt1 = H(t1+) - H(t1-) with the interior arcs re-optimised (t1 fixed, other junctions
    # free); away from the optimum it is (R/2) (u(t1+) - 1)^2 > 0
    if problem == "linear":
        model = linear_model()
        base = solve_quadratic(model, INDEX)
        P_T = lq_gain(model.a, model.b, INDEX)[1]
    else:
        model, base, P_T = nonlinear_model(), quad_nl, _tail_P(nonlinear_model(), -1)
    t = np.array(base.switching_times)
    free = [False] + [True] * (t.size - 1)
    guess = _guess_from(base)

    def at(t1):
        tj = t.copy()
        tj[0] = t1
        return solve_structure(model, INDEX, base.arcs, tj, guess, base.T, free=free, P_T=P_T)

    t1, h = t[0] + 0.05, 1e-4
    sol = at(t1)
    fd = (at(t1 + h).S - at(t1 - h).S) / (2 * h)
    u_after = sol.evaluate(np.array([t1 + 1e-9]))[1][0]
    assert sol.jumps[0] == pytest.approx(0.5 * 240 * (u_after - 1.0) ** 2, rel=1e-6)
    assert sol.jumps[0] == pytest.approx(fd, rel=1e-3)


@pytest.mark.reproduction
def test_direct_method_agrees_on_the_quadratic_cost(quad_nl):
    # Direct multiple shooting, 60 intervals on [0, 30] s (h = 0.1 s to 5 s), same tail value:
    # its own error is O(h^2), 0.107 here (0.035 at 120 intervals, 0.013 at 230, see the
    # benchmark); the structural optimum lies below it by no more than that.
    grid = np.unique(np.concatenate((np.linspace(0, 5, 51), np.geomspace(5, 30, 11))))
    d = direct_quadratic(nonlinear_model(), INDEX, grid)
    assert 0.0 < d.S - quad_nl.S_total < 0.15


def test_readings_table_identities(quad_nl, lq_nl):
    rows = readings_table(INDEX, lq_nl.integrals, quad_nl.integrals, standard_readings(8, 30))
    printed, no_half, volts = rows[0], rows[1], rows[2]
    assert printed["S_lq"] == pytest.approx(lq_nl.S + lq_nl.remainder, rel=1e-9)
    assert printed["S_opt"] == pytest.approx(quad_nl.S_total, rel=1e-9)
    assert no_half["S_opt"] == pytest.approx(2 * printed["S_opt"])
    ie, iv, iu = quad_nl.integrals
    assert volts["S_opt"] == pytest.approx(0.5 * (50 * ie + iv + 240 * 64 * iu))
    assert all(r["ratio"] <= r["max_ratio"] for r in rows)


def test_solution_costs_less_than_the_saturated_lq(quad_nl, lq_nl):
    # the optimum under the bounds is below the saturated LQ control's cost (paper: ratio 1.0703)
    assert quad_nl.S_total < lq_nl.S + lq_nl.remainder
    assert quad_nl.structure[0] == "+1 x2>0"
    t = np.linspace(0.0, quad_nl.T, 3001)
    u = quad_nl.control(t)
    assert np.all(np.abs(u) <= 1.0 + 1e-12)
    assert quad_nl.control(np.array([quad_nl.T + 1.0]))[0] == 0.0


@pytest.mark.reproduction
def test_direct_method_on_120_intervals_stays_in_the_model_and_converges(quad_nl):
    # The benchmark's grid of 120 intervals (100 to 5 s, 20 geometric to 30 s): unbounded, one of
    # SLSQP's trial points put x2 = 31.5 rad/s into the shooting states and the Radau stage
    # equations failed there (direct.X2_BOUND); bounded, the O(h^2) error is 0.035 (the comment
    # above), and the optimum stays far inside the bound.
    grid = np.unique(np.concatenate((np.linspace(0, 5, 101), np.geomspace(5, 30, 21))))
    d = direct_quadratic(nonlinear_model(), INDEX, grid)
    assert 0.0 < d.S - quad_nl.S_total < 0.05
    assert np.max(np.abs(d.x[:, 1])) < X2_BOUND / 2


def test_values_zero_by_construction_are_written_exactly_zero(quad_nl):
    # u = sat((c / R) psi2) inside the arcs, the continuity of H and x2(t_j) = 0 at a branch
    # change are conditions the solver imposes (quadratic.solve_quadratic): their rounding, 2.2e-16,
    # 5.7e-14 and 1e-31 on this problem, moved with the CPU; at or below 16 ulps of each one's
    # scale they are written +0.0, the same on every machine
    r = quad_nl.residuals
    for key in ("max_condition", "junction_jump", "branch"):
        assert r[key] == 0.0 and math.copysign(1.0, r[key]) == 1.0, key
    at = np.flatnonzero(quad_nl.t == quad_nl.switching_times[1])  # interior x2>0 | x2<0
    assert at.size == 1 and quad_nl.x[at[0], 1] == 0.0
    # the floor is rounding, not a band: the samples either side keep their 1e-7 rad/s
    assert min(abs(quad_nl.x[at[0] - 1, 1]), abs(quad_nl.x[at[0] + 1, 1])) > 1e-8


@pytest.mark.parametrize(
    ("value", "scale", "written"),
    [
        (1e-31, 1.0, 0.0),
        (-2.6e-31, 1.7, 0.0),
        (3.5e-15, 1.0, 0.0),
        (-0.0, 1.0, 0.0),
        (3.6e-15, 1.0, 3.6e-15),
        (5.7e-14, 1.0, 5.7e-14),
        (5.7e-14, 815.0, 0.0),
    ],
)
def test_noise_floor_is_16_ulps_of_the_scale(value, scale, written):
    # ROUNDING = 16 eps = 3.55e-15 (collocation_mesh): at or below it times the scale, +0.0
    out = _floored(value, scale)
    assert out == written and math.copysign(1.0, out) == math.copysign(1.0, written)


def test_the_tail_guess_exp_is_numpys_to_rounding_for_real_and_complex_eigenvalues():
    # _extend_guess's exp(w t) by servo_cli.numerics.portable; an underdamped tail has complex w
    a = np.array([-0.0105 * 7.0, -132.3 * 0.01, 0.0, -2.5 + 3.75j, -0.5 - 40.0j, 1e-3j])
    assert np.allclose(_exp(a), np.exp(a), rtol=1e-14, atol=0.0)
    assert not np.iscomplexobj(_exp(a[:3].real))
