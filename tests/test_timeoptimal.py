"""Time-optimal control of paper A: switching curve, regulator, closed form, quadrature."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import lambertw

from servo_cli.papers.gorczyca.controllers import SwitchingCurveRegulator
from servo_cli.papers.gorczyca.phase_plane import (
    coasting_angle,
    linear_time_optimal,
    linear_time_optimal_inverse,
    nonlinear_time_optimal,
    regulator,
    switching_curve,
    switching_curve_entry,
)
from servo_cli.sim.effects import Rig
from servo_cli.sim.simulate import simulate


def _ivp(model, u, z0, t_span):
    def f(t, z):
        return model.rhs(z[None, :], np.array([u]))[0]

    return solve_ivp(f, t_span, z0, rtol=1e-12, atol=1e-12, dense_output=True)


@pytest.mark.parametrize("u", [1.0, -1.0])
def test_switching_curve_is_the_bang_arc_through_the_origin(linear, u):
    # integrate the linear model backwards from the origin with u = +-1: the arcs that reach the
    # origin are the switching curve (u = +1 for z2 <= 0, u = -1 for z2 >= 0)
    sol = _ivp(linear, u, [0.0, 0.0], (0.0, -3.0))
    z1, z2 = sol.y
    assert np.all(np.sign(z2[1:]) == -u)
    np.testing.assert_allclose(switching_curve(z2, linear.a, linear.b), z1, atol=1e-9)


def test_regulator_is_minus_one_above_the_curve_and_on_its_upper_arc(linear):
    a, b = linear.a, linear.b
    z2 = np.array([-1.0, 1.0])
    phi = switching_curve(z2, a, b)
    assert regulator(phi + 0.1, z2, a, b).tolist() == [-1.0, -1.0]
    assert regulator(phi - 0.1, z2, a, b).tolist() == [1.0, 1.0]
    assert regulator(phi, z2, a, b).tolist() == [1.0, -1.0]  # tie-break, Eq. (14) corrected
    assert regulator(0.0, 0.0, a, b) == 0.0


def test_closed_form_solution_reaches_the_target_at_rest(linear, x1f):
    sol = linear_time_optimal(linear.a, linear.b, x1f)
    up = _ivp(linear, 1.0, [0.0, 0.0], (0.0, sol.t1))
    down = _ivp(linear, -1.0, up.y[:, -1], (sol.t1, sol.T))
    np.testing.assert_allclose(down.y[:, -1], [x1f, 0.0], atol=1e-9)
    assert up.y[1, -1] == pytest.approx(sol.x2_peak, rel=1e-10)


def test_closed_form_values_for_the_printed_parameters(linear, x1f):
    # printed Ts, n, Ks, vmax: t1 = 1.6059 s (paper 1.6 s), T = 2.3028 s (paper 2.34 s)
    sol = linear_time_optimal(linear.a, linear.b, x1f)
    assert sol.t1 == pytest.approx(1.6059004, abs=1e-7)
    assert sol.T == pytest.approx(2.3027751, abs=1e-7)


def test_regulator_steers_the_linear_model_to_the_target_in_minimum_time(linear, x1f):
    # sampled finely (1e-4 s), Eq. (14) must bring the motor to rest at the target at the
    # closed-form minimum time: the first zero of the velocity is T within two samples
    ts = 1e-4
    T = linear_time_optimal(linear.a, linear.b, x1f).T
    ctrl = SwitchingCurveRegulator(a=linear.a, b=linear.b, x1f=x1f)
    tr = simulate(linear, ctrl, Rig(), np.zeros(2), ts, 2.5, [np.random.default_rng(0)], 1)
    x2 = tr.x[0, :, 1]
    k_stop = np.flatnonzero((x2[:-1] > 0) & (x2[1:] <= 0))[0] + 1
    assert tr.t[k_stop] == pytest.approx(T, abs=2 * ts)
    assert tr.x[0, k_stop, 0] == pytest.approx(x1f, abs=1e-3)


def test_nonlinear_quadrature_agrees_with_integrating_the_schedule(nonlinear, x1f):
    def accel(x2, u):
        return float(nonlinear.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    sol = nonlinear_time_optimal(accel, x1f)
    up = _ivp(nonlinear, 1.0, [0.0, 0.0], (0.0, sol.t1))
    down = _ivp(nonlinear, -1.0, up.y[:, -1], (sol.t1, sol.T))
    np.testing.assert_allclose(down.y[:, -1], [x1f, 0.0], atol=1e-7)
    # paper: T = 2.2713 s, t1 = 1.596 s; with c = 2.99 and the corrected Table 1
    assert sol.T == pytest.approx(2.29156, abs=1e-5)
    assert sol.t1 == pytest.approx(1.60721, abs=1e-5)


def test_the_suboptimal_band_starts_each_simulation_at_full_bound(linear):
    # Sec. 3.1: inside |z1| < M the bound compounds down; reset() restores u_max = 1, so a
    # second simulation with the same controller gives the first one's command
    reg = SwitchingCurveRegulator(a=linear.a, b=linear.b, x1f=1.0, M=0.1)
    reg.reset(1)
    near = np.array([[0.95, 0.0]])  # |z1| = 0.05: factor 0.5
    first = [float(reg(0.0, near)[0]) for _ in range(3)]
    assert first == pytest.approx([0.5, 0.25, 0.125])  # compounding, with rho = +1 below
    reg.reset(1)
    assert float(reg(0.0, near)[0]) == pytest.approx(0.5)


def test_the_inverse_gives_the_model_whose_closed_form_has_the_papers_t1_and_T(linear, x1f):
    # Sec. 3.1 prints (t1, T) = (1.6, 2.34) s; issue 19's reviewer solved independently for
    # a = -0.6931 1/s, b = 2.8131 rad/s^2
    a, b, residual = linear_time_optimal_inverse(1.6, 2.34, x1f, linear.a, linear.b)
    forward = linear_time_optimal(a, b, x1f)
    assert [forward.t1, forward.T] == pytest.approx([1.6, 2.34], abs=1e-9)
    assert residual < 1e-9
    assert [a, b] == pytest.approx([-0.6931, 2.8131], abs=5e-5)
    # independent: T = 2 t1 - x1f / v_inf gives v_inf; with s = -a the closed form's
    # w (2 - w) = q, w = exp(-s t1), q = exp(-s x1f / v_inf), is one equation in s (> 0)
    t1, T = 1.6, 2.34
    v_inf = x1f / (2 * t1 - T)

    def f(s):
        return 2 * np.exp(-s * t1) - np.exp(-2 * s * t1) - np.exp(-s * x1f / v_inf)

    s = brentq(f, 1e-3, 20.0, xtol=1e-15)
    assert [a, b] == pytest.approx([-s, s * v_inf], rel=1e-9)


def test_the_switching_curve_enters_the_band_where_lamberts_w_says(linear):
    # phi(z2) = -M on the u = -1 arc: with y = 1 + z2 / v_inf, ln y - y = -1 - a^2 M / b, so
    # -y = W_-1(-exp(-1 - a^2 M / b)) (y > 1: the lower branch)
    a, b = linear.a, linear.b
    for M in (0.01, 0.1, 2.0):
        y = -lambertw(-np.exp(-1 - a * a * M / b), -1).real
        assert switching_curve_entry(M, a, b) == pytest.approx((y - 1) * (-b / a), rel=1e-10)


def test_the_coasting_angle_is_the_distance_integrated_in_time(nonlinear):
    # Eq. (16) with u = 0 from x2 = V, integrated in time until the motor is (nearly) at rest:
    # the angle it covers is the phase-plane integral int_0^V x2 / decel(x2) dx2
    def decel(x2):
        return float(-nonlinear.rhs(np.array([[0.0, x2]]), np.array([0.0]))[0, 1])

    V = 0.82
    at_rest = _ivp(nonlinear, 0.0, [0.0, V], (0.0, 20.0))
    assert at_rest.y[1, -1] < 1e-9
    assert coasting_angle(decel, V) == pytest.approx(at_rest.y[0, -1], abs=1e-8)
