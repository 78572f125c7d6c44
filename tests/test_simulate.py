"""The simulator against exact discretisation and an independent ODE solver."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from servo_cli.papers.gorczyca.controllers import OpenLoopBangBang, SwitchingCurveRegulator
from servo_cli.sim.effects import Rig
from servo_cli.sim.simulate import Trajectory, simulate


class _Pulses:
    """An open-loop input sequence, one value per sample, for testing the hold."""

    def __init__(self, u):
        self.u, self.k = np.asarray(u), 0

    def reset(self, n_runs):
        self.k, self.n = 0, n_runs

    def signals(self):
        return {}

    def __call__(self, t, y):
        u = self.u[min(self.k, len(self.u) - 1)]
        self.k += 1
        return np.full(self.n, u)


def test_linear_model_equals_the_exact_zero_order_hold_discretisation(linear):
    # x_{k+1} = Ad x_k + Bd u_k with [Ad Bd] from the matrix exponential of [[A, B], [0, 0]] ts
    ts = 0.01
    A = np.array([[0.0, 1.0], [0.0, linear.a]])
    B = np.array([0.0, linear.b])
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 3))]]) * ts)
    Ad, Bd = M[:2, :2], M[:2, 2]
    u = np.sin(np.arange(300) * 0.05)
    tr = simulate(linear, _Pulses(u), Rig(), np.zeros(2), ts, 2.99, [np.random.default_rng(0)])
    x = np.zeros(2)
    for k in range(299):
        x = Ad @ x + Bd * u[k]
        np.testing.assert_allclose(tr.x[0, k + 1], x, rtol=0, atol=1e-11)


def test_nonlinear_model_agrees_with_solve_ivp_sample_by_sample(nonlinear):
    # RK4 with 10 substeps of 1 ms against LSODA at rtol 1e-11 over a bang-bang run that ends at
    # rest (the steep arctan of Eq. 16 at x2 = 0 is the hardest part): within 1e-6, a three
    # thousandth of an encoder increment (measured: 3.7e-7)
    ts, t1, T = 0.01, 1.62, 2.27
    tr = simulate(
        nonlinear, OpenLoopBangBang(t1, T), Rig(), np.zeros(2), ts, 4.0, [np.random.default_rng(0)]
    )
    x = np.zeros(2)
    for k in range(400):
        u = tr.u[0, k : k + 1]
        sol = solve_ivp(
            lambda t, z, u=u: nonlinear.rhs(z[None, :], u)[0],
            (0, ts),
            x,
            method="LSODA",
            rtol=1e-11,
            atol=1e-12,
        )
        x = sol.y[:, -1]
        np.testing.assert_allclose(tr.x[0, k + 1], x, rtol=0, atol=1e-6)


def test_schedule_switches_on_the_sampling_grid(nonlinear):
    tr = simulate(
        nonlinear,
        OpenLoopBangBang(1.62, 2.27),
        Rig(),
        np.zeros(2),
        0.01,
        3.0,
        [np.random.default_rng(0)],
    )
    assert tr.u[0, 161] == 1.0 and tr.u[0, 162] == -1.0
    assert tr.u[0, 226] == -1.0 and tr.u[0, 227] == 0.0


def test_a_batch_equals_its_runs_one_by_one(linear):
    rig = Rig(encoder_step=2 * np.pi / 2000, tach_noise_std=0.004)
    x0s = np.array([[0.0, 0.0], [1.0, 0.5], [5.0, -1.0]])
    seeds = [np.random.SeedSequence(9).spawn(3)[i] for i in range(3)]

    def ctrl():
        return SwitchingCurveRegulator(a=linear.a, b=linear.b, x1f=3.0, M=0.1)

    batch = simulate(linear, ctrl(), rig, x0s, 0.01, 3.0, [np.random.default_rng(s) for s in seeds])
    for i in range(3):
        one = simulate(linear, ctrl(), rig, x0s[i], 0.01, 3.0, [np.random.default_rng(seeds[i])])
        np.testing.assert_array_equal(batch.x[i], one.x[0])
        np.testing.assert_array_equal(batch.y[i], one.y[0])


def test_measurements_carry_the_rig_effects(nonlinear):
    rig = Rig(encoder_step=0.01, tach_noise_std=0.05)
    tr = simulate(
        nonlinear,
        OpenLoopBangBang(1.0, 1.5),
        rig,
        np.zeros(2),
        0.01,
        2.0,
        [np.random.default_rng(5)],
    )
    y1, x1 = tr.y[0, :, 0], tr.x[0, :, 0]
    assert np.all((x1 - y1 >= -1e-12) & (x1 - y1 < 0.01))
    np.testing.assert_allclose(y1 / 0.01, np.round(y1 / 0.01), atol=1e-9)
    noise = tr.y[0, :, 1] - tr.x[0, :, 1]
    assert noise.std() == pytest.approx(0.05, rel=0.2)  # 201 draws: 5 standard errors of 5 %


def test_state_feedback_and_schedule_controllers():
    from servo_cli.papers.gorczyca.controllers import OpenLoopSchedule, StateFeedback

    fb = StateFeedback(K=(0.5, 0.25), x1f=2.0)
    fb.reset(2)
    np.testing.assert_allclose(fb(0.0, np.array([[0.0, 0.0], [2.0, 4.0]])), [1.0, -1.0])
    sched = OpenLoopSchedule(t=np.array([0.0, 1.0, 2.0]), u=np.array([1.0, -1.0, 0.0]))
    sched.reset(1)
    assert [sched(t, np.zeros((1, 2)))[0] for t in (0.0, 0.99, 1.0, 1.5, 5.0)] == [
        1.0,
        1.0,
        -1.0,
        -1.0,
        0.0,
    ]


def test_the_suboptimal_regulator_shrinks_its_bound_as_its_decay_reads():
    # Sec. 3.1, paper A, with M = 0.5 around x1f = 2, x2f = 0.5: |z1| = 0.25 twice then
    # |z1| = M (outside: the full bound again); z2 = 0, below the curve, so rho = +1
    ys = [np.array([[1.75, 0.5]])] * 2 + [np.array([[1.5, 0.5]])]
    for decay, bounds in (("compound", [0.5, 0.25, 1.0]), ("proportional", [0.5, 0.5, 1.0])):
        reg = SwitchingCurveRegulator(a=-0.14, b=0.77, x1f=2.0, x2f=0.5, M=0.5, decay=decay)
        reg.reset(1)
        assert [float(reg(0.0, y)[0]) for y in ys] == bounds, decay
    # at the target itself (z = 0) the plain regulator gives 0: z is measured from (x1f, x2f)
    plain = SwitchingCurveRegulator(a=-0.14, b=0.77, x1f=2.0, x2f=0.5)
    plain.reset(1)
    assert plain(0.0, np.array([[2.0, 0.5]]))[0] == 0.0


def test_a_trajectory_without_labels_names_its_columns_x_i_and_y_i():
    n = np.zeros((1, 2, 3))
    bare = Trajectory(t=np.array([0.0, 0.1]), x=n, y=n[:, :, :2], u_cmd=n[:, :, 0], u=n[:, :, 0])
    assert list(bare.to_frame(["r"]).columns) == [
        "run",
        "t [s]",
        "x1",
        "x2",
        "x3",
        "y1",
        "y2",
        "u_cmd [-]",
        "u [-]",
    ]
    named = Trajectory(
        t=bare.t,
        x=n,
        y=bare.y,
        u_cmd=bare.u_cmd,
        u=bare.u,
        state_labels=("a [m]", "b [m]", "c [m]"),
        output_labels=("y1 [m]", "y2 [m]"),
    )
    three = Trajectory(
        t=bare.t,
        x=np.arange(18.0).reshape(3, 2, 3),
        y=np.zeros((3, 2, 2)),
        u_cmd=np.zeros((3, 2)),
        u=np.zeros((3, 2)),
    )
    assert three.lane(1).n_runs == 1 and np.array_equal(three.lane(1).x, three.x[1:2])
    assert list(named.to_frame(["r"], "V").columns)[2:] == [
        "a [m]",
        "b [m]",
        "c [m]",
        "y1 [m]",
        "y2 [m]",
        "u_cmd [V]",
        "u [V]",
    ]


def test_the_bang_bang_schedule_is_plus_one_then_minus_one_then_off():
    # Sec. 3.3, paper A: u = +1 on [0, t1), -1 on [t1, T), 0 from T on, for every run; an
    # instant counts as t + _GRID_EPS, so T = 1.5 + _GRID_EPS is reached at t = 1.5 (off there)
    from servo_cli.papers.gorczyca.controllers import _GRID_EPS, OpenLoopBangBang

    bang = OpenLoopBangBang(t1=1.0, T=1.5 + _GRID_EPS)
    bang.reset(3)
    got = [bang(t, np.zeros((3, 2))) for t in (0.0, 0.99, 1.0, 1.2, 1.5, 3.0)]
    assert all(u.shape == (3,) and u.dtype == np.float64 for u in got)
    assert [float(u[0]) for u in got] == [1.0, 1.0, -1.0, -1.0, 0.0, 0.0]


def test_a_table_point_on_the_grid_tolerance_is_reached_as_the_bang_bang_switch_is():
    # both schedules count an instant t as t + _GRID_EPS (162 * 0.01 = 1.6199999999999999
    # reaches 1.62); a switch or a table point exactly there is reached, in both alike
    from servo_cli.papers.gorczyca.controllers import (
        _GRID_EPS,
        OpenLoopBangBang,
        OpenLoopSchedule,
    )

    t1 = 1.0 + _GRID_EPS
    bang = OpenLoopBangBang(t1=t1, T=3.0)
    sched = OpenLoopSchedule(t=np.array([0.0, t1]), u=np.array([1.0, -1.0]))
    for c in (bang, sched):
        c.reset(1)
    assert bang(1.0, np.zeros((1, 2)))[0] == sched(1.0, np.zeros((1, 2)))[0] == -1.0


def test_compiled_rk4_equals_the_plain_expressions_to_the_bit(linear, nonlinear):
    # rk4.advance documents its order of operations; the linear plant has no transcendental
    # function, so the plain numpy expressions in that order give the same bits, and the
    # nonlinear one with servo_cli.numerics.portable's exp and arctan does too
    from servo_cli.numerics import portable
    from servo_cli.numerics.rk4 import NO_INPUT, advance
    from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS
    from servo_cli.papers.gorczyca.plants import g_static

    rng = np.random.default_rng(3)
    x2 = np.concatenate((rng.uniform(0.001, 4.0, 300), -rng.uniform(0.001, 4.0, 300), [0.0]))

    def plain(x, a, branch):
        e = portable.exp
        if branch > 0:
            return (
                a[0] * x
                + (((x * a[4] + a[3]) * x + a[2]) * x + a[1]) * e(a[5] * x)
                + (((x * a[9] + a[8]) * x + a[7]) * x + a[6]) * e(a[10] * x)
            )
        p = ((((x * a[5] + a[4]) * x + a[3]) * x + a[2]) * x + a[1]) * e(a[6] * x)
        return a[0] * x + p + (((x * a[10] + a[9]) * x + a[8]) * x + a[7]) * e(a[11] * x)

    g = np.where(x2 > 0, plain(x2, A_PLUS, 1), np.where(x2 < 0, plain(x2, A_MINUS, -1), 0.0))
    assert np.array_equal(g_static(x2, A_MINUS, A_PLUS), g)
    smoothed = (g * (1.0 * (2.0 / np.pi))) * np.abs(portable.arctan(nonlinear.alpha * x2))
    assert np.array_equal(nonlinear.g(x2), smoothed)
    x = np.column_stack((rng.normal(size=x2.size), x2))
    u, h = rng.uniform(-1, 1, x2.size), 1e-3
    for plant in (linear, nonlinear):
        f = plant.rhs
        k1 = f(x, u)
        k2 = f(0.5 * h * k1 + x, u)
        k3 = f(0.5 * h * k2 + x, u)
        k4 = f(h * k3 + x, u)
        step = (((2.0 * k2 + k1) + 2.0 * k3) + k4) * (h / 6.0) + x
        rhs, p = plant.kernel()
        assert np.array_equal(advance(rhs, p, x, u, *NO_INPUT, 0.0, h, 1), step)
        # the plant's own integrator (its right-hand side inlined) gives the same bits
        assert np.array_equal(
            plant.integrator()(p, x, u, *NO_INPUT, 0.0, h, 7),
            advance(rhs, p, x, u, *NO_INPUT, 0.0, h, 7),
        )
    assert np.array_equal(nonlinear.rhs(x, u)[:, 1], (u - smoothed) * nonlinear.c)
    assert np.array_equal(linear.rhs(x, u)[:, 1], linear.a * x2 + linear.b * u)
