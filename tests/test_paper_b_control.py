"""Self-tuning control of Secs. 5-6, paper B: Diophantine equation, pole locations, tracking."""

import itertools

import numpy as np
import pytest
from scipy import signal

from servo_cli.errors import SolverError
from servo_cli.papers.mirsalim.controllers.rls import parameters_of, prior_without_arm
from servo_cli.papers.mirsalim.controllers.selftuning import (
    MinimumVarianceSelfTuner,
    PolePlacementSelfTuner,
    PulseReference,
    diophantine,
    double_pole,
    mv_design,
    polynomials,
    pp_design,
)
from servo_cli.papers.mirsalim.metrics import pulse_metrics
from servo_cli.papers.mirsalim.params import design_coefficients, nominal
from servo_cli.papers.mirsalim.plants import MotorArm2, MotorArm3
from servo_cli.sim.effects import Rig
from servo_cli.sim.simulate import simulate

P = nominal()
DELTA = P["Delta"]
Q = parameters_of(P)
C = double_pole(P["omega_c"], DELTA)
AM = double_pole(P["omega_m"], DELTA)
ENCODER = 2 * np.pi / 2048  # an encoder with 512 lines read in quadrature


def _closed_loop_polynomial(q, d):
    # B R + A S with the paper's B (poles) and A (zeros), highest power first
    B, A = polynomials(q)
    BR = np.polymul([1.0, *B[0]], [1.0, d.r0[0]])
    AS = np.polymul(A[0], [d.s1[0], d.s2[0]])
    return np.polyadd(BR, AS)


def test_diophantine_satisfies_eq38_identically():
    rng = np.random.default_rng(0)
    qs = np.vstack((Q, Q + rng.normal(scale=[0.01, 0.01, 1e-3, 1e-3, 1e-4, 1e-4], size=(5, 6))))
    for q in qs:
        d = mv_design(q, C)
        # B R + A S = q C (Eq. 38): q^3 + c1 q^2 + c2 q
        assert _closed_loop_polynomial(q, d) == pytest.approx([1.0, C[1], C[2], 0.0], abs=1e-12)
        d = pp_design(q, AM, 0.3)
        assert _closed_loop_polynomial(q, d) == pytest.approx(
            np.polymul(AM, [1.0, -0.3]), abs=1e-12
        )


def test_diophantine_has_no_solution_for_a_common_root():
    # A(q) = q - 0.5 divides B(q) = (q - 0.5)(q - 1)
    with pytest.raises(SolverError):
        diophantine(np.array([-1.5, 0.5]), np.array([1.0, -0.5]), np.array([0.0, 0.0, 0.0]))


def test_pulse_reference():
    r = PulseReference(amplitude=np.pi / 2, period=4.0)
    assert [r(t) for t in (0.0, 1.99, 2.0, 3.99, 4.0, 6.0)] == [
        np.pi / 2,
        np.pi / 2,
        -np.pi / 2,
        -np.pi / 2,
        np.pi / 2,
        -np.pi / 2,
    ]


def _known_loop(ctrl_cls, amplitude, x0, t_final, **design):
    # the arm without gravity (g = 0: the regression model is exact, Eq. 25 is the ZOH model)
    # with the true parameters frozen (P0 = 0) and no saturation
    p = P | {"g": 0.0}
    q = parameters_of(p)
    ref = PulseReference(amplitude=amplitude, period=1.0)
    ctrl = ctrl_cls(reference=ref, q0=q, P0=0.0, V_max=1e3, g=0.0, **design)
    plant = MotorArm2.from_params(p)
    tr = simulate(plant, ctrl, Rig(u_bound=1e3), x0, DELTA, t_final, [np.random.default_rng(0)])
    return q, tr, np.array([ref(t) for t in tr.t])


@pytest.mark.parametrize("kind", ["mv", "pp"])
def test_known_parameters_place_the_closed_loop_poles(kind):
    # regulation (u_c = 0) after an unmeasured initial velocity of 2 rad/s (the controller starts
    # from rest): the output obeys D(q) y = 0 with D = q C (minimum variance, Eq. 38) or
    # A_m A_o (pole placement)
    x0 = np.array([0.0, 2.0])
    if kind == "mv":
        _, tr, _ = _known_loop(MinimumVarianceSelfTuner, 0.0, x0, 0.5, C=C)
        D = np.polymul([1.0, 0.0], C)
    else:
        _, tr, _ = _known_loop(PolePlacementSelfTuner, 0.0, x0, 0.5, Am=AM, p_o=0.5)
        D = np.polymul(AM, [1.0, -0.5])
    y = tr.y[0, :, 0]
    residual = np.convolve(y, D, mode="valid")[2:]  # after the initial histories have passed
    assert np.max(np.abs(residual)) < 1e-9 * np.max(np.abs(y))
    assert np.max(np.abs(y[5:])) > 1e-3  # the loop is not trivially at rest


@pytest.mark.parametrize("p_o", [0.0, 0.3])
def test_known_parameters_give_the_designed_reference_responses(p_o):
    # MV, Eq. (40) in its causal form T(q) / q: y_k = (b1 u_c(k-1) + b2 u_c(k-2)) / (b1 + b2)
    q, tr, uc = _known_loop(MinimumVarianceSelfTuner, 0.05, np.zeros(2), 2.0, C=C)
    y = tr.y[0, :, 0]
    b1, b2 = q[2], q[3]
    assert y[2:] == pytest.approx((b1 * uc[1:-1] + b2 * uc[:-2]) / (b1 + b2), abs=1e-10)
    # pole placement: y = t0 A(q) / A_m(q) u_c, t0 = A_m(1) / A(1) (Astrom & Wittenmark): the
    # observer A_o = q - p_o cancels from the reference response whatever its root
    q, tr, uc = _known_loop(PolePlacementSelfTuner, 0.05, np.zeros(2), 2.0, Am=AM, p_o=p_o)
    t0 = AM.sum() / (q[2] + q[3])
    _, y_model = signal.dlsim((t0 * np.array([q[2], q[3]]), AM, DELTA), uc)
    assert tr.y[0, :, 0] == pytest.approx(y_model[:, 0], abs=1e-10)


def _adaptive_run(ctrl_cls, plant, x0, t_final, substeps, **design):
    ref = PulseReference(P["pulse_amplitude"], P["pulse_period"])
    ctrl = ctrl_cls(
        reference=ref, q0=prior_without_arm(P), P0=P["P0"], V_max=P["V_s"], g=P["g"], **design
    )
    rig = Rig(u_bound=P["V_s"], encoder_step=ENCODER)
    tr = simulate(plant, ctrl, rig, x0, DELTA, t_final, [np.random.default_rng(0)], substeps)
    uc = np.array([ref(t) for t in tr.t])
    return ctrl, tr, uc


@pytest.mark.parametrize(
    ("ctrl_cls", "design"),
    [(MinimumVarianceSelfTuner, {"C": C}), (PolePlacementSelfTuner, {"Am": AM, "p_o": P["p_o"]})],
)
def test_self_tuners_track_the_pulse(ctrl_cls, design):
    # from the motor-only prior on the design model with the encoder, two pulse periods after the
    # first one. Bound: the designed double pole at 10 rad/s settles a step to 2 % in 0.58 s
    # ((1 + w t) exp(-w t) = 0.02); we allow 0.8 s for the estimation error and the saturation
    ctrl, tr, uc = _adaptive_run(
        ctrl_cls, MotorArm2.from_params(P), np.zeros(2), 11.99, 10, **design
    )
    m = pulse_metrics(tr.t, tr.x[0, :, 0], uc, tr.u[0], P["V_s"], t_from=4.0)
    assert m["unsettled"] == 0 and m["settling_max"] < 0.8
    assert m["overshoot_max"] < 2.0
    late = (tr.t >= 4.0) & (tr.t % 2.0 > 1.0)  # the second half of each level
    assert np.max(np.abs(tr.x[0, late, 0] - uc[late])) < 3 * ENCODER
    assert m["saturated"] < 0.02
    # the gravity coefficient of Eq. (33), (c1 + c2) / (b1 + b2), converges to gamma m l / beta;
    # measured 3.4 % (MV) and 2.8 % (PP) off after 12 s, 0.3 % without the encoder: its 0.9 mrad
    # RMS quantisation error enters both sides of Eq. (25) and biases least squares
    d = design_coefficients(P)
    q_hat = ctrl.estimates[0, -1]
    kappa = (q_hat[4] + q_hat[5]) / (q_hat[2] + q_hat[3])
    assert kappa == pytest.approx(d.gamma * P["m"] * P["l"] / d.beta, rel=0.05)


def test_minimum_variance_self_tuner_on_the_third_order_model():
    # the design model neglects the current (mu = 0.09 ms << Delta = 10 ms): on Eq. (3) the loop
    # tracks as on Eq. (12). 110 substeps keep RK4 stable on the electrical pole -1/mu
    plant = MotorArm3.from_params(P)
    _, tr, uc = _adaptive_run(MinimumVarianceSelfTuner, plant, np.zeros(3), 3.99, 110, C=C)
    m = pulse_metrics(tr.t, tr.x[0, :, 0], uc, tr.u[0], P["V_s"], t_from=2.0)
    assert m["unsettled"] == 0 and m["settling_max"] < 0.8


def test_pulse_metrics():
    t = np.arange(6) * 0.1
    uc = np.array([0.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    theta = np.array([0.0, 0.0, 0.5, 1.1, 1.01, 1.0])
    m = pulse_metrics(t, theta, uc, np.array([0, 6, 6, 1, 0, 0.0]), 6.0, t_from=0.0, band=0.02)
    assert m["settling_max"] == pytest.approx(0.3) and m["overshoot_max"] == pytest.approx(10.0)
    assert m["saturated"] == pytest.approx(2 / 6)


def _pulse_numbers_by_slices(t, theta, u_c, t_from, band, before0, fraction):
    """The step numbers of metrics' module docstring, written again with numpy slices."""
    switches = np.flatnonzero(np.diff(u_c) != 0.0) + 1
    if before0 is not None and u_c[0] != before0:
        switches = np.insert(switches, 0, 0)
    bounds = np.append(switches[t[switches] >= t_from - 1e-9], len(t))
    rows, tails = [], []
    for start, end in itertools.pairwise(bounds):
        before = u_c[start - 1] if start > 0 else before0
        step = u_c[start] - before
        err = theta[start:end] - u_c[start:end]
        out = np.flatnonzero(np.abs(err) > band * abs(step))
        settle = (
            0.0
            if not out.size
            else (t[start + out[-1] + 1] - t[start] if out[-1] + 1 < end - start else np.nan)
        )
        cov = np.flatnonzero(np.sign(step) * (theta[start:end] - before) >= fraction * abs(step))
        rise = t[start + cov[0]] - t[start] if cov.size else np.nan
        rows.append(
            (settle, rise, max(0.0, 100.0 * float(np.max(np.sign(step) * err)) / abs(step)))
        )
        tails.append(err[(end - start) // 2 :])
    return rows, np.concatenate(tails) if tails else np.array([np.nan])


def test_pulse_metrics_give_the_numbers_of_a_slice_by_slice_reading():
    # random pulse trains with noise, a NaN stretch, a level that never settles: every number
    # bit for bit as the definitions read with numpy slices
    rng = np.random.default_rng(4)
    for trial in range(40):
        K = int(rng.integers(20, 400))
        t = np.arange(K) * 0.01
        u_c = np.repeat(rng.choice([-1.0, 0.5, 2.0], size=K // 10 + 1), 10)[:K]
        theta = u_c + rng.normal(0.0, 0.05, K) * np.exp(-rng.uniform(0, 5) * (t % 0.1))
        if trial % 5 == 0:
            theta[K // 3 : K // 3 + 4] = np.nan
        before0 = None if trial % 2 else 0.0
        t_from, band, fraction = float(rng.uniform(0.0, 0.5)), 0.05, 0.9
        m = pulse_metrics(t, theta, u_c, np.zeros(K), 6.0, t_from, band, before0, fraction)
        rows, tails = _pulse_numbers_by_slices(t, theta, u_c, t_from, band, before0, fraction)
        if not rows:
            assert m["steps"] == 0.0 and np.isnan(m["steady_rms"])
            continue
        settle, rise, over = (np.array(c) for c in zip(*rows, strict=True))
        assert m["steps"] == len(rows) and m["unsettled"] == np.sum(np.isnan(settle))
        for name, v in (("settling", settle), ("rise", rise), ("overshoot", over)):
            finite = v[np.isfinite(v)]
            _same(m[f"{name}_max"], v.max())
            _same(m[f"{name}_mean"], finite.mean() if finite.size else np.nan)
        _same(m["steady_rms"], np.sqrt(np.mean(tails**2)))


def test_pulse_metrics_read_integer_and_float32_arrays_as_their_float64_values():
    # an encoder's counts, a reference in whole radians, a trace recorded in float32: the
    # numbers of the same values in float64 (the kernel computes in float64 only)
    rng = np.random.default_rng(7)
    t = np.arange(400) * 0.01
    u_c = np.repeat([0, 2, -1, 1], 100)
    theta = u_c + np.round(rng.normal(0.0, 0.2, 400) * np.exp(-(t % 1.0) * 4), 3)
    for kind in (np.int64, np.float32):
        raw = (theta * 1000).astype(kind) if kind is np.int64 else theta.astype(kind)
        u_ref = u_c * 1000 if kind is np.int64 else u_c.astype(kind)
        got = pulse_metrics(t, raw, u_ref, np.zeros(400), 6.0, 0.5, 0.05, 0, 0.9)
        want = pulse_metrics(
            t,
            raw.astype(np.float64),
            u_ref.astype(np.float64),
            np.zeros(400),
            6.0,
            0.5,
            0.05,
            0.0,
            0.9,
        )
        assert got.keys() == want.keys() and want["steps"] == 3.0
        for key, value in want.items():
            _same(got[key], value)


def _same(a: float, b: float) -> None:
    assert a == b or (np.isnan(a) and np.isnan(b)), (a, b)


def test_pulse_reference_with_one_amplitude_and_period_per_run():
    r = PulseReference(amplitude=np.array([1.0, 2.0]), period=np.array([4.0, 1.0]))
    assert r(0.6) == pytest.approx([1.0, -2.0])
    assert r(2.0) == pytest.approx([-1.0, 2.0])


def test_pulse_metrics_rise_steady_state_and_first_step():
    # one step from the initial angle 0 to 1 at t = 0 (u_c_before): 90 % reached at 0.2 s, the
    # 2 % band kept from 0.4 s, 5 % overshoot; the second half of the level (k >= 4) has errors
    # 0, 0, 0.01, 0, RMS 0.005
    t = np.arange(8) * 0.1
    uc = np.ones(8)
    theta = np.array([0.0, 0.5, 0.95, 1.05, 1.0, 1.0, 1.01, 1.0])
    m = pulse_metrics(t, theta, uc, np.zeros(8), 6.0, t_from=0.0, u_c_before=0.0)
    assert m["rise_max"] == pytest.approx(0.2) and m["settling_max"] == pytest.approx(0.4)
    assert m["overshoot_max"] == pytest.approx(5.0)
    assert m["steady_rms"] == pytest.approx(0.005)
    # without u_c_before the first level is no step
    m = pulse_metrics(t, theta, uc, np.zeros(8), 6.0, t_from=0.0)
    assert m["unsettled"] == 0 and np.isnan(m["settling_max"]) and np.isnan(m["rise_mean"])


def test_the_settling_band_is_a_fraction_of_the_step():
    # a step of 2 rad at t = 0 with an error of 0.03 rad until t = 0.5 s: inside the 2 % band
    # of 0.04 rad from the start (settling 0), though outside 0.02 rad (the band unscaled)
    t = np.arange(101) * 0.01
    u_c = np.full(101, 2.0)
    theta = np.where(t < 0.5, 2.03, 2.0)
    m = pulse_metrics(t, theta, u_c, np.zeros(101), 6.0, 0.0, band=0.02, u_c_before=0.0)
    assert m["settling_mean"] == 0.0
    m = pulse_metrics(t, theta, u_c, np.zeros(101), 6.0, 0.0, band=0.01, u_c_before=0.0)
    assert m["settling_mean"] == pytest.approx(0.5)  # 0.02 rad: outside until t = 0.5 s


def test_the_self_tuner_recursion_sees_the_saturated_voltage():
    # anti-windup (Secs. 5-6): Var_{k-1} in R(q) Var = T u_c - S y is the voltage applied,
    # Va_{k-1} + kappa g sin(y_{k-1}), not the unsaturated law. Known parameters, no arm
    # (kappa = 0), the angle held at 0: Var_0 = t0 a, Var_1 = -r0 Var_0 + (t0 + t1) a
    q = parameters_of(P | {"m": 0.0})
    a, V_max = 0.35, 1.0
    ctrl = MinimumVarianceSelfTuner(
        reference=PulseReference(a, 100.0), q0=q, P0=0.0, V_max=V_max, g=P["g"], C=C
    )
    ctrl.reset(1)
    d = mv_design(q, C)
    t0, t1 = d.t[0, 0], d.t[0, 1]
    y = np.zeros((1, 2))
    assert t0 * a > V_max and ctrl(0.0, y)[0] == V_max  # the first command saturates
    applied = -d.r0[0] * V_max + (t0 + t1) * a
    windup = -d.r0[0] * t0 * a + (t0 + t1) * a
    assert abs(applied) < V_max and abs(applied - windup) > 5e-3  # the two readings part
    assert ctrl(0.01, y)[0] == pytest.approx(applied, abs=1e-12)
