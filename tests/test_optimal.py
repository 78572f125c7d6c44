"""Optimal control of paper A (servo_cli.papers.gorczyca.mse): structural solver, adjoints,
direct method.

Every asserted number has a source named next to it: a closed form, the phase-plane quadrature
of servo_cli.papers.gorczyca.phase_plane, finite differences, the independent direct method, or
paper A with a
stated tolerance.
"""

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from servo_cli.errors import SolverError
from servo_cli.papers.gorczyca.analyses.cost_readings import readings_table, standard_readings
from servo_cli.papers.gorczyca.mse import (
    AffineModel,
    Arc,
    QuadraticIndex,
    cost,
    dg_smoothed,
    dg_static,
    direct_quadratic,
    direct_time_optimal,
    lq_gain,
    simulate_lq,
    solve_quadratic,
    solve_structure,
    solve_time_optimal,
    state_adjoint_sweep,
    time_optimal_sensitivities,
)
from servo_cli.papers.gorczyca.mse.direct import X2_BOUND
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A, linear_coefficients
from servo_cli.papers.gorczyca.phase_plane import linear_time_optimal, nonlinear_time_optimal
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo, g_static

P = {k: v.value for k, v in PAPER_A.items()}
X1F = P["x1f"]
INDEX = QuadraticIndex(X1F, q1=P["q1"], q2=P["q2"], R=P["R"])  # Eq. (10), Sec. 3.5, paper A


def _linear() -> LinearServo:
    a, b = linear_coefficients(P["Ts"], P["n"], P["Ks"], P["vmax"])
    return LinearServo(a=a, b=b)


def _nonlinear(**changes: float) -> NonlinearServo:
    kw = {"c": P["c"], "alpha": P["alpha"], "a_minus": A_MINUS, "a_plus": A_PLUS} | changes
    return NonlinearServo(**kw)


def _quadrature(model: NonlinearServo):
    """The phase-plane quadrature of servo_cli.papers.gorczyca.phase_plane (independent of the
    adjoint solver)."""

    def accel(x2: float, u: float) -> float:
        return float(model.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    return nonlinear_time_optimal(accel, X1F)


@pytest.fixture(scope="module")
def time_nl():
    return solve_time_optimal(_nonlinear(), X1F)


@pytest.fixture(scope="module")
def quad_nl():
    return solve_quadratic(_nonlinear(), INDEX)


@pytest.fixture(scope="module")
def lq_nl():
    K, _ = lq_gain(_linear().a, _linear().b, INDEX)
    return simulate_lq(_nonlinear(), K, INDEX, T=1500.0)


# --- model derivatives ---------------------------------------------------------------------------


def test_branch_form_equals_the_plant_model():
    # drag on the branch sgn(x2) is c (2/pi) g |arctan(alpha x2)| of plants.NonlinearServo.g
    nl = _nonlinear()
    x2 = np.concatenate((-np.geomspace(1e-7, 4.0, 80), [0.0], np.geomspace(1e-7, 3.8, 80)))
    drag = AffineModel.of(nl).drag(x2, np.where(x2 < 0, -1, 1))[0]
    np.testing.assert_allclose(drag, nl.c * nl.g(x2), rtol=1e-13, atol=1e-16)
    lin = _linear()
    np.testing.assert_allclose(AffineModel.of(lin).drag(x2)[0], -lin.a * x2, rtol=1e-15)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_dg_static_against_finite_differences(sign):
    x2 = sign * np.geomspace(1e-3, 3.5, 40)
    h = 1e-6
    fd = (g_static(x2 + h, A_MINUS, A_PLUS) - g_static(x2 - h, A_MINUS, A_PLUS)) / (2 * h)
    np.testing.assert_allclose(dg_static(x2, A_MINUS, A_PLUS), fd, rtol=1e-7, atol=1e-8)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_dg_smoothed_against_finite_differences(sign):
    # includes |x2| ~ 1/alpha, where the arctan factor varies fastest
    nl = _nonlinear()
    x2 = sign * np.geomspace(1e-5, 3.5, 60)
    h = 1e-4 * np.abs(x2)
    fd = (nl.g(x2 + h) - nl.g(x2 - h)) / (2 * h)
    np.testing.assert_allclose(dg_smoothed(nl, x2), fd, rtol=1e-6)
    # one-sided slopes at 0: (2/pi) alpha g(0+-), 65.2 and 43.4 (Table 1, a7+ corrected)
    assert dg_smoothed(nl, 1e-12) == pytest.approx(2 / np.pi * 1000 * (A_PLUS[1] + A_PLUS[6]))
    assert dg_smoothed(nl, -1e-12) == pytest.approx(-2 / np.pi * 1000 * (A_MINUS[1] + A_MINUS[7]))


@pytest.mark.parametrize("name", ["c", "a7+", "a3-"])
def test_parameter_derivative_against_finite_differences(name):
    nl = _nonlinear()
    am = AffineModel.of(nl)
    x2 = np.array([0.3, 1.5, -0.7, -2.0])
    br = np.where(x2 < 0, -1, 1)
    h = 1e-6
    if name == "c":
        plus, minus = _nonlinear(c=P["c"] + h), _nonlinear(c=P["c"] - h)
    else:
        i, col = int(name[1:-1]) - 1, A_PLUS if name[-1] == "+" else A_MINUS
        cp, cm = list(col), list(col)
        cp[i] += h
        cm[i] -= h
        key = "a_plus" if name[-1] == "+" else "a_minus"
        plus, minus = _nonlinear(**{key: tuple(cp)}), _nonlinear(**{key: tuple(cm)})
    fd = (plus.c * plus.g(x2) - minus.c * minus.g(x2)) / (2 * h)
    np.testing.assert_allclose(am.ddrag_dparam(x2, br, name), fd, rtol=1e-7, atol=1e-9)


# --- time-optimal control (Secs. 3.1-3.2) --------------------------------------------------------


def test_linear_time_optimal_matches_the_closed_form():
    lin = _linear()
    res = solve_time_optimal(lin, X1F)
    exact = linear_time_optimal(lin.a, lin.b, X1F)  # closed form of Sec. 3.1
    assert res.structure == ("+1", "-1")
    assert res.t1 == pytest.approx(exact.t1, abs=1e-6)
    assert res.T == pytest.approx(exact.T, abs=1e-6)


def test_nonlinear_time_optimal_matches_the_quadrature(time_nl):
    ref = _quadrature(_nonlinear())  # phase-plane quadrature, servo_cli.papers.gorczyca.phase_plane
    assert time_nl.structure == ("+1", "-1")
    assert time_nl.t1 == pytest.approx(ref.t1, abs=1e-6)
    assert time_nl.T == pytest.approx(ref.T, abs=1e-6)


def test_structural_loop_starts_from_one_arc_and_inserts_the_switch(time_nl):
    assert time_nl.iterations == 2
    assert time_nl.history[0].startswith("1. (+1): u = sgn psi2 violated")
    assert "insert -1" in time_nl.history[0]
    assert "maximum principle holds" in time_nl.history[-1]


def test_time_optimal_necessary_conditions_hold(time_nl):
    r = time_nl.residuals
    assert r["terminal"] < 1e-9
    assert r["max_condition"] < 1e-9  # u = sgn psi2 everywhere
    assert r["switching"] < 1e-9  # psi2(t1) = 0
    assert r["hamiltonian"] < 1e-8  # H = psi' f = 1 along the solution
    t = np.array([0.5 * time_nl.t1, 0.5 * (time_nl.t1 + time_nl.T), time_nl.T + 0.1])
    assert time_nl.control(t).tolist() == [1.0, -1.0, 0.0]


@pytest.mark.parametrize("model", [_linear(), _nonlinear()], ids=["linear", "nonlinear"])
def test_adjoint_gradient_of_the_terminal_state_against_finite_differences(model):
    tau = np.array([1.4, 0.9])  # a generic point, not the optimum
    sw = state_adjoint_sweep(model, (0.0, 0.0), [1.0, -1.0], tau)
    h = 1e-6
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        xp = state_adjoint_sweep(model, (0.0, 0.0), [1.0, -1.0], tau + e, adjoint=False).x_end
        xm = state_adjoint_sweep(model, (0.0, 0.0), [1.0, -1.0], tau - e, adjoint=False).x_end
        np.testing.assert_allclose(sw.jac[:, k], (xp - xm) / (2 * h), rtol=1e-6, atol=1e-8)


def test_sensitivities_against_the_quadrature(time_nl):
    # implicit-function-theorem sensitivities versus central differences of the quadrature
    sens = time_optimal_sensitivities(_nonlinear(), time_nl, ["c", "a7+"])
    h = 1e-4
    a7 = list(A_PLUS)
    a7p, a7m = list(a7), list(a7)
    a7p[6] += h
    a7m[6] -= h
    cases = {
        "c": (_nonlinear(c=P["c"] + h), _nonlinear(c=P["c"] - h)),
        "a7+": (_nonlinear(a_plus=tuple(a7p)), _nonlinear(a_plus=tuple(a7m))),
    }
    for name, (mp, mm) in cases.items():
        qp, qm = _quadrature(mp), _quadrature(mm)
        assert sens[name]["t1"] == pytest.approx((qp.t1 - qm.t1) / (2 * h), rel=1e-5)
        assert sens[name]["T"] == pytest.approx((qp.T - qm.T) / (2 * h), rel=1e-5)


@pytest.mark.reproduction
def test_paper_time_optimal_values_with_c_305():
    # paper A, Sec. 3.2: T = 2.2713 s, t1 = 1.596 s (c = 3.05 reproduces them, see params.py)
    res = solve_time_optimal(_nonlinear(c=3.05), X1F)
    assert res.T == pytest.approx(2.2713, abs=5e-5)
    assert res.t1 == pytest.approx(1.596, abs=1e-3)


def test_direct_method_agrees_on_the_minimum_time(time_nl):
    # Direct multiple shooting, N = 40 piecewise-constant controls: its error is O(1/N), 3.4e-4 s
    # on the linear model against the closed form; the structural solution is within that.
    lin = _linear()
    exact = linear_time_optimal(lin.a, lin.b, X1F)
    d_lin = direct_time_optimal(lin, X1F, N=40)
    assert 0.0 < d_lin.T - exact.T < 5e-4
    d_nl = direct_time_optimal(_nonlinear(), X1F, N=40)
    assert 0.0 < d_nl.T - time_nl.T < 5e-4
    assert d_nl.t1 == pytest.approx(time_nl.t1, abs=5e-3)


def test_time_optimal_loop_reports_non_convergence():
    with pytest.raises(SolverError, match="maximum principle"):
        solve_time_optimal(_linear(), X1F, max_iter=1)


# --- quadratic index (Sec. 3.5) ------------------------------------------------------------------


def test_lq_gain_against_the_riccati_equation_and_the_paper():
    lin = _linear()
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
    K = lq_gain(_linear().a, _linear().b, INDEX)[0]
    # the linearised (Lyapunov) tail estimate improves as alpha x2 -> 0 along the creep: at 200 s
    # (alpha x2 = 0.1) it is within 0.2 % of the true rest, at 400 s (0.025) within 1e-4
    for T, rel in ((200.0, 2e-3), (400.0, 1e-4)):
        short = simulate_lq(_nonlinear(), K, INDEX, T=T)
        rest = lq_nl.S - short.S
        assert short.remainder == pytest.approx(rest, rel=rel)


def test_sampled_cost_matches_the_integrated_cost(lq_nl):
    t = np.linspace(0.0, 20.0, 20_001)
    x = np.column_stack([np.interp(t, lq_nl.t, lq_nl.x[:, i]) for i in range(2)])
    K, _ = lq_gain(_linear().a, _linear().b, INDEX)
    u = np.clip(-(K[0] * (x[:, 0] - X1F) + K[1] * x[:, 1]), -1, 1)
    ref = simulate_lq(_nonlinear(), K, INDEX, T=20.0).S  # the ODE-integrated cost
    assert cost(t, x, u, INDEX, hold=False) == pytest.approx(ref, rel=1e-4)


def test_quadratic_linear_model_structure_and_residuals():
    lin = _linear()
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
    nl = _nonlinear()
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
        model = _linear()
        base = solve_quadratic(model, INDEX)
        P_T = lq_gain(model.a, model.b, INDEX)[1]
    else:
        model, base, P_T = _nonlinear(), quad_nl, _tail_P(_nonlinear(), -1)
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
    d = direct_quadratic(_nonlinear(), INDEX, grid)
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


def test_linear_model_rejects_parameter_sensitivities():
    with pytest.raises(ValueError, match="nonlinear"):
        AffineModel.of(_linear()).ddrag_dparam(np.array([0.1]), 1, "c")


def test_arc_labels():
    assert Arc("+1").u_bang == 1.0 and Arc("-1").u_bang == -1.0
    assert np.isnan(Arc("interior").u_bang)


def test_an_arc_the_canonical_equations_shrink_away_is_dropped():
    # q1 = 200: at alpha = 10 the motion crosses x2 = 0 twice (four arcs); at alpha = 50 Newton
    # drives the third arc's length to zero (once a negative length it called converged)
    index = QuadraticIndex(X1F, q1=200.0, q2=1.0, R=240.0)
    res = solve_quadratic(_nonlinear(), index)
    assert any("shrank to zero; dropped" in h for h in res.history)
    assert [a.control for a in res.arcs] == ["+1", "interior", "interior"]
    r = res.residuals
    assert r["max_condition"] < 1e-6 and r["collocation"] < 1e-6 and r["branch"] < 1e-20
    assert r["hamiltonian"] < 1e-5 and abs(r["H_0"]) < 1e-5


def test_a_failed_homotopy_step_is_split_and_reaches_the_same_optimum():
    # R = 60 on the path 10, 50: Newton fails from alpha = 50 to 1000 and succeeds through
    # alpha = 224 (the geometric mean); a fixed path of 12 geometric levels, an independent
    # route, ends at the same S
    index = QuadraticIndex(X1F, q1=50.0, q2=1.0, R=60.0)
    res = solve_quadratic(_nonlinear(), index, alpha_path=(10.0, 50.0))
    assert any("first alpha = 223.6" in h for h in res.history)
    fine = solve_quadratic(_nonlinear(), index, alpha_path=tuple(np.geomspace(10, 900, 12)))
    assert res.S_total == pytest.approx(fine.S_total, rel=1e-12)
    r = res.residuals
    assert r["max_condition"] < 1e-6 and r["collocation"] < 1e-6 and r["hamiltonian"] < 1e-6


def test_state_feedback_is_minus_k_times_the_error_of_each_state():
    from servo_cli.papers.gorczyca.controllers import StateFeedback

    law = StateFeedback(K=(2.0, 0.5), x1f=3.0, x2f=1.0)
    law.reset(2)
    y = np.array([[1.0, 0.0], [3.0, 3.0]])
    assert law(0.0, y).tolist() == [-(2.0 * -2.0 + 0.5 * -1.0), -(0.0 + 0.5 * 2.0)]


@pytest.mark.reproduction
def test_direct_method_on_120_intervals_stays_in_the_model_and_converges(quad_nl):
    # The benchmark's grid of 120 intervals (100 to 5 s, 20 geometric to 30 s): unbounded, one of
    # SLSQP's trial points put x2 = 31.5 rad/s into the shooting states and the Radau stage
    # equations failed there (direct.X2_BOUND); bounded, the O(h^2) error is 0.035 (the comment
    # above), and the optimum stays far inside the bound.
    grid = np.unique(np.concatenate((np.linspace(0, 5, 101), np.geomspace(5, 30, 21))))
    d = direct_quadratic(_nonlinear(), INDEX, grid)
    assert 0.0 < d.S - quad_nl.S_total < 0.05
    assert np.max(np.abs(d.x[:, 1])) < X2_BOUND / 2
