"""Optimal control of paper A (servo_cli.papers.gorczyca.mse): structural solver, adjoints,
direct method.

Every asserted number has a source named next to it: a closed form, the phase-plane quadrature
of servo_cli.papers.gorczyca.phase_plane, finite differences, the independent direct method, or
paper A with a
stated tolerance.
"""

import numpy as np
import pytest
from paper_a_models import X1F, P, linear_model, nonlinear_model

from servo_cli.errors import SolverError
from servo_cli.papers.gorczyca.mse import (
    AffineModel,
    Arc,
    QuadraticIndex,
    dg_smoothed,
    dg_static,
    direct_time_optimal,
    solve_quadratic,
    solve_time_optimal,
    state_adjoint_sweep,
    time_optimal_sensitivities,
)
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS
from servo_cli.papers.gorczyca.phase_plane import linear_time_optimal, nonlinear_time_optimal
from servo_cli.papers.gorczyca.plants import NonlinearServo, g_static


def _quadrature(model: NonlinearServo):
    """The phase-plane quadrature of servo_cli.papers.gorczyca.phase_plane (independent of the
    adjoint solver)."""

    def accel(x2: float, u: float) -> float:
        return float(model.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    return nonlinear_time_optimal(accel, X1F)


@pytest.fixture(scope="module")
def time_nl():
    return solve_time_optimal(nonlinear_model(), X1F)


# --- model derivatives ---------------------------------------------------------------------------


def test_branch_form_equals_the_plant_model():
    # drag on the branch sgn(x2) is c (2/pi) g |arctan(alpha x2)| of plants.NonlinearServo.g
    nl = nonlinear_model()
    x2 = np.concatenate((-np.geomspace(1e-7, 4.0, 80), [0.0], np.geomspace(1e-7, 3.8, 80)))
    drag = AffineModel.of(nl).drag(x2, np.where(x2 < 0, -1, 1))[0]
    np.testing.assert_allclose(drag, nl.c * nl.g(x2), rtol=1e-13, atol=1e-16)
    lin = linear_model()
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
    nl = nonlinear_model()
    x2 = sign * np.geomspace(1e-5, 3.5, 60)
    h = 1e-4 * np.abs(x2)
    fd = (nl.g(x2 + h) - nl.g(x2 - h)) / (2 * h)
    np.testing.assert_allclose(dg_smoothed(nl, x2), fd, rtol=1e-6)
    # one-sided slopes at 0: (2/pi) alpha g(0+-), 65.2 and 43.4 (Table 1, a7+ corrected)
    assert dg_smoothed(nl, 1e-12) == pytest.approx(2 / np.pi * 1000 * (A_PLUS[1] + A_PLUS[6]))
    assert dg_smoothed(nl, -1e-12) == pytest.approx(-2 / np.pi * 1000 * (A_MINUS[1] + A_MINUS[7]))


@pytest.mark.parametrize("name", ["c", "a7+", "a3-"])
def test_parameter_derivative_against_finite_differences(name):
    nl = nonlinear_model()
    am = AffineModel.of(nl)
    x2 = np.array([0.3, 1.5, -0.7, -2.0])
    br = np.where(x2 < 0, -1, 1)
    h = 1e-6
    if name == "c":
        plus, minus = nonlinear_model(c=P["c"] + h), nonlinear_model(c=P["c"] - h)
    else:
        i, col = int(name[1:-1]) - 1, A_PLUS if name[-1] == "+" else A_MINUS
        cp, cm = list(col), list(col)
        cp[i] += h
        cm[i] -= h
        key = "a_plus" if name[-1] == "+" else "a_minus"
        plus, minus = nonlinear_model(**{key: tuple(cp)}), nonlinear_model(**{key: tuple(cm)})
    fd = (plus.c * plus.g(x2) - minus.c * minus.g(x2)) / (2 * h)
    np.testing.assert_allclose(am.ddrag_dparam(x2, br, name), fd, rtol=1e-7, atol=1e-9)


# --- time-optimal control (Secs. 3.1-3.2) --------------------------------------------------------


def test_linear_time_optimal_matches_the_closed_form():
    lin = linear_model()
    res = solve_time_optimal(lin, X1F)
    exact = linear_time_optimal(lin.a, lin.b, X1F)  # closed form of Sec. 3.1
    assert res.structure == ("+1", "-1")
    assert res.t1 == pytest.approx(exact.t1, abs=1e-6)
    assert res.T == pytest.approx(exact.T, abs=1e-6)


def test_nonlinear_time_optimal_matches_the_quadrature(time_nl):
    ref = _quadrature(
        nonlinear_model()
    )  # phase-plane quadrature, servo_cli.papers.gorczyca.phase_plane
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


@pytest.mark.parametrize("model", [linear_model(), nonlinear_model()], ids=["linear", "nonlinear"])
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
    sens = time_optimal_sensitivities(nonlinear_model(), time_nl, ["c", "a7+"])
    h = 1e-4
    a7 = list(A_PLUS)
    a7p, a7m = list(a7), list(a7)
    a7p[6] += h
    a7m[6] -= h
    cases = {
        "c": (nonlinear_model(c=P["c"] + h), nonlinear_model(c=P["c"] - h)),
        "a7+": (nonlinear_model(a_plus=tuple(a7p)), nonlinear_model(a_plus=tuple(a7m))),
    }
    for name, (mp, mm) in cases.items():
        qp, qm = _quadrature(mp), _quadrature(mm)
        assert sens[name]["t1"] == pytest.approx((qp.t1 - qm.t1) / (2 * h), rel=1e-5)
        assert sens[name]["T"] == pytest.approx((qp.T - qm.T) / (2 * h), rel=1e-5)


@pytest.mark.reproduction
def test_paper_time_optimal_values_with_c_305():
    # paper A, Sec. 3.2: T = 2.2713 s, t1 = 1.596 s (c = 3.05 reproduces them, see params.py)
    res = solve_time_optimal(nonlinear_model(c=3.05), X1F)
    assert res.T == pytest.approx(2.2713, abs=5e-5)
    assert res.t1 == pytest.approx(1.596, abs=1e-3)


def test_direct_method_agrees_on_the_minimum_time(time_nl):
    # Direct multiple shooting, N = 40 piecewise-constant controls: its error is O(1/N), 3.4e-4 s
    # on the linear model against the closed form; the structural solution is within that.
    lin = linear_model()
    exact = linear_time_optimal(lin.a, lin.b, X1F)
    d_lin = direct_time_optimal(lin, X1F, N=40)
    assert 0.0 < d_lin.T - exact.T < 5e-4
    d_nl = direct_time_optimal(nonlinear_model(), X1F, N=40)
    assert 0.0 < d_nl.T - time_nl.T < 5e-4
    assert d_nl.t1 == pytest.approx(time_nl.t1, abs=5e-3)


def test_time_optimal_loop_reports_non_convergence():
    with pytest.raises(SolverError, match="maximum principle"):
        solve_time_optimal(linear_model(), X1F, max_iter=1)


# --- quadratic index (Sec. 3.5): the solver's edge cases (its solutions: test_optimal_quadratic) --


def test_linear_model_rejects_parameter_sensitivities():
    with pytest.raises(ValueError, match="nonlinear"):
        AffineModel.of(linear_model()).ddrag_dparam(np.array([0.1]), 1, "c")


def test_arc_labels():
    assert Arc("+1").u_bang == 1.0 and Arc("-1").u_bang == -1.0
    assert np.isnan(Arc("interior").u_bang)


def test_an_arc_the_canonical_equations_shrink_away_is_dropped():
    # q1 = 200: at alpha = 10 the motion crosses x2 = 0 twice (four arcs); at alpha = 50 Newton
    # drives the third arc's length to zero (once a negative length it called converged)
    index = QuadraticIndex(X1F, q1=200.0, q2=1.0, R=240.0)
    res = solve_quadratic(nonlinear_model(), index)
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
    res = solve_quadratic(nonlinear_model(), index, alpha_path=(10.0, 50.0))
    assert any("first alpha = 223.6" in h for h in res.history)
    fine = solve_quadratic(nonlinear_model(), index, alpha_path=tuple(np.geomspace(10, 900, 12)))
    assert res.S_total == pytest.approx(fine.S_total, rel=1e-12)
    r = res.residuals
    assert r["max_condition"] < 1e-6 and r["collocation"] < 1e-6 and r["hamiltonian"] < 1e-6


def test_state_feedback_is_minus_k_times_the_error_of_each_state():
    from servo_cli.papers.gorczyca.controllers import StateFeedback

    law = StateFeedback(K=(2.0, 0.5), x1f=3.0, x2f=1.0)
    law.reset(2)
    y = np.array([[1.0, 0.0], [3.0, 3.0]])
    assert law(0.0, y).tolist() == [-(2.0 * -2.0 + 0.5 * -1.0), -(0.0 + 0.5 * 2.0)]
