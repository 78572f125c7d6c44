"""Paper B's parameter table, the datasheet's self-consistency and the continuous models."""

import dataclasses
import math

import numpy as np
import pytest

from servo_cli.papers.mirsalim.analyses.timescales import (
    compare_time_scales,
    parasitic_voltage,
    sine_input,
    square_input,
)
from servo_cli.papers.mirsalim.params import (
    OZ_IN,
    PAPER_B,
    RPM,
    datasheet_consistency,
    design_coefficients,
    inconsistent,
    nominal,
)
from servo_cli.papers.mirsalim.plants import MotorArm2, MotorArm3
from servo_cli.sim.effects import LoadSchedule, Rig

P = nominal()


def test_unit_conversions():
    # NIST SP 811, App. B.8: 1 ozf in = 7.061552e-3 N m; 1 r/min = 2 pi / 60 rad/s
    assert pytest.approx(7.061552e-3, rel=1e-7) == OZ_IN
    assert pytest.approx(0.10471975512, rel=1e-10) == RPM


def test_datasheet_in_si_units():
    # Appendix of paper B, printed values times the factors above
    assert P["Ka"] == pytest.approx(1.42 * 7.061552e-3, rel=1e-7)  # 1.0027e-2 N m/A
    assert P["Kb"] == pytest.approx(1.049e-3 * 60 / (2 * math.pi), rel=1e-12)  # 1.0017e-2 V s/rad
    assert P["Kv"] == pytest.approx(99.80, abs=0.01)  # 953 RPM/V in rad/(V s)
    assert P["omega_nl"] == pytest.approx(575.96, abs=0.01)  # 5500 RPM
    assert P["Jm"] == pytest.approx(2.3444e-6, rel=1e-4)  # 3.32e-4 oz-in s^2
    assert P["T_stall"] == pytest.approx(0.052538, rel=1e-4)  # 7.44 oz-in
    assert P["T_f"] == pytest.approx(2.1185e-3, rel=1e-4)  # 0.30 oz-in
    assert P["La"] == 1e-4 and P["Ra"] == 1.10 and P["I_nl"] == 0.21


def test_every_entry_has_unit_and_source_and_unsourced_values_are_marked_chosen():
    for name, p in PAPER_B.items():
        assert p.unit and p.source, name
    for name in ("m", "l", "Delta", "pulse_period", "omega_c", "omega_m", "p_o", "P0", "lam"):
        assert PAPER_B[name].source.startswith("chosen"), name


def test_datasheet_consistency():
    checks = {c.quantity: c for c in datasheet_consistency(P)}
    # consistent to the printed digits: 1/Kv = Kb = Ka (SI), Ka I_nl = T_f, the no-load speed
    # (V - Ra I_nl) / Kb, the stall torque Ka V / Ra - T_f, V^2 / (4 Ra) = 8.18 W, and the
    # efficiency (1 - sqrt(I_nl Ra / V))^2 = 64.6 %
    for name in ("Kb", "Ka", "T_f", "omega_nl", "T_stall", "P_max", "eta_max"):
        assert abs(checks[name].rel_dev) < 0.01, name
    # inconsistent: tau_m = Jm Ra / (Ka Kb) = 25.7 ms against the printed 30 ms, and the
    # maximum power with friction T_stall omega_nl / 4 = 7.56 W against 8.18 W
    assert checks["tau_m"].computed == pytest.approx(25.67e-3, abs=0.01e-3)
    assert checks["P_max (friction)"].computed == pytest.approx(7.565, abs=0.001)
    assert {c.quantity for c in inconsistent(list(checks.values()))} == {
        "tau_m",
        "P_max (friction)",
    }


def test_design_coefficients_and_the_chosen_arm():
    d = design_coefficients(P)
    J = 2.3444e-6 + 0.02 * 0.05**2  # Jm + m l^2
    assert d.J == pytest.approx(J, rel=1e-4)
    assert d.alpha == pytest.approx(-(P["B"] + P["Ka"] * P["Kb"] / P["Ra"]) / J, rel=1e-4)
    assert d.beta == pytest.approx(P["Ka"] / (J * P["Ra"]), rel=1e-4)
    assert d.gamma == pytest.approx(-1 / J, rel=1e-4)
    assert d.mu == pytest.approx(1e-4 / 1.1)
    # holding the arm horizontal (Eq. 13, sin = 1) takes Ra m g l / Ka = 1.08 V of the 6 V supply
    # and m g l is below a fifth of the stall torque
    assert P["Ra"] * d.mgl / P["Ka"] == pytest.approx(1.076, abs=1e-3)
    assert d.mgl < P["T_stall"] / 5


def test_second_order_model_is_third_order_on_its_slow_manifold():
    # Eq. (12) is Eq. (3) with mu = 0, i.e. I = (Va - Kb omega) / Ra
    rng = np.random.default_rng(0)
    m3, m2 = MotorArm3.from_params(P), MotorArm2.from_params(P)
    x2 = rng.normal(size=(5, 2)) * [1.0, 20.0]
    Va = rng.uniform(-6, 6, 5)
    current = (Va - P["Kb"] * x2[:, 1]) / P["Ra"]
    f3 = m3.rhs(np.column_stack((x2, current)), Va)
    assert np.allclose(f3[:, :2], m2.rhs(x2, Va), rtol=1e-12, atol=1e-9)
    assert np.allclose(f3[:, 2] * P["La"], 0.0, atol=1e-12)  # the slow manifold is invariant


def test_parasitic_voltage_obeys_eq_8():
    # V_ud = Ra I - (Va - Kb omega), Eqs. (6)-(7); for constant Va its derivative along Eq. (3)
    # is -V_ud / mu + Kb theta'' (Eq. 8 with Va' = 0)
    rng = np.random.default_rng(1)
    m3 = MotorArm3.from_params(P)
    x = rng.normal(size=(5, 3)) * [1.0, 20.0, 1.0]
    Va = rng.uniform(-6, 6, 5)
    f = m3.rhs(x, Va)
    V_ud = parasitic_voltage(x, Va, P["Ra"], P["Kb"])
    dV_ud = P["Ra"] * f[:, 2] + P["Kb"] * f[:, 1]
    assert np.allclose(dV_ud, -V_ud / m3.mu + P["Kb"] * f[:, 1], rtol=1e-12)


def test_two_time_scales_smooth_against_switching_input():
    m3, m2 = MotorArm3.from_params(P), MotorArm2.from_params(P)
    mu, A = design_coefficients(P).mu, 3.0
    h = mu / 10  # 0.01 s / h = 1100: the 50 Hz switches fall on steps
    smooth = compare_time_scales(m3, m2, sine_input(A, 2.0), 0.04, h).summary()
    switching = compare_time_scales(m3, m2, square_input(A, 50.0), 0.04, h).summary()
    # smooth input: V_ud ~ -mu Va' (Eq. 7b with mu p << 1), peak mu A 2 pi f = 3.4 mV
    assert smooth["V_ud_max"] == pytest.approx(mu * A * 2 * np.pi * 2.0, rel=0.1)
    # square wave: at each switch V_ud jumps by minus the jump of Va (A at t = 0, 2A at 0.01,
    # 0.02, 0.03 s) and decays as exp(-t / mu) (Eq. 8); so its peak is 2A, and on the samples
    # t = n h its mean square is (A^2 + 3 (2A)^2) / (1 - exp(-2 h / mu)) / (number of samples)
    n_samples = round(0.04 / h) + 1
    ms = (A**2 + 3 * (2 * A) ** 2) / (1 - np.exp(-2 * h / mu)) / n_samples
    assert switching["V_ud_max"] == pytest.approx(2 * A, rel=1e-3)
    assert switching["V_ud_rms"] == pytest.approx(np.sqrt(ms), rel=0.01)
    assert switching["V_ud_rel"] > 30 * smooth["V_ud_rel"]
    # the velocity sees only the integral of the torque: beta times the integral of V_ud, which
    # after a jump of Va by J is -J mu; so both inputs move omega by at most about mu beta A
    mu_beta_A = mu * design_coefficients(P).beta * A
    assert smooth["domega_max"] < mu_beta_A
    assert switching["domega_max"] == pytest.approx(mu_beta_A, rel=0.1)


def test_load_torque_adds_to_gravity_by_interval():
    m2 = MotorArm2.from_params(P)
    load = LoadSchedule(t_switch=np.array([0.5]), levels=np.array([[0.0, 0.01], [0.02, 0.0]]))
    assert np.array_equal(load.at(0.7), [0.01, 0.0]) and np.array_equal(load.at(0.2), [0.0, 0.02])
    assert np.array_equal(load.at(0.5), [0.01, 0.0])  # the new level from the switch on
    x = np.array([[0.3, 1.0], [0.3, 1.0]])
    f = m2.rhs(x, np.array([1.0, 1.0]), load.at(0.7))
    # Eq. (12) with T_d = m g l sin(theta) + T_ext (Eq. 13): the load torque enters like gravity
    gravity = m2.rhs(x, np.array([1.0, 1.0]), 0.0)
    assert np.allclose(f[:, 1] - gravity[:, 1], m2.gamma * np.array([0.01, 0.0]))
    # the simulator's stages: step j of a sample from t = 0.49 s with h = 0.004 s has its stages
    # at 0.49 + 0.004 j + (0, 0.002, 0.004); the switch at 0.5 falls inside step 2, where the
    # torque of 0.01 N m enters from its second stage on (run 0; run 1 loses its 0.02 there)
    from servo_cli.numerics.rk4 import advance

    rhs, p = m2.kernel()
    h, u = 0.004, np.array([1.0, 1.0])

    def step(x, w0, wh, w1):
        k1 = m2.rhs(x, u, w0)
        k2 = m2.rhs(0.5 * h * k1 + x, u, wh)
        k3 = m2.rhs(0.5 * h * k2 + x, u, wh)
        k4 = m2.rhs(h * k3 + x, u, w1)
        return (((2.0 * k2 + k1) + 2.0 * k3) + k4) * (h / 6.0) + x

    before, after = load.levels[:, 0], load.levels[:, 1]
    by_hand = step(step(x, before, before, before), before, before, before)
    by_hand = step(by_hand, before, after, after)
    kernel = advance(rhs, p, x, u, load.levels, load.t_switch, 0.49, h, 3)
    assert np.array_equal(kernel, by_hand)
    assert np.array_equal(m2.integrator()(p, x, u, load.levels, load.t_switch, 0.49, h, 3), kernel)


def test_third_order_integrator_in_simd_lanes_has_the_bits_of_rk4_lanes():
    # MotorArm3's integrator advances every run a step at a time (the runs in SIMD lanes); it
    # must give the bits of the generic rk4_lanes with Eq. (3) through a function pointer: any
    # batch size (whole vectors and a remainder), one plant or one per run, load switches
    # inside a sample or none
    from servo_cli.numerics.rk4 import NO_INPUT, advance

    m3 = MotorArm3.from_params(nominal() | {"m": 0.02, "l": 0.05})
    rhs, p = m3.kernel()
    rng = np.random.default_rng(11)
    n = 13
    x = np.column_stack((rng.uniform(-2.5, 2.5, n), rng.uniform(-20, 20, n), rng.uniform(-1, 1, n)))
    u, h = rng.uniform(-6.0, 6.0, n), 0.01 / 60
    load = LoadSchedule(t_switch=np.array([0.5, 0.5051]), levels=rng.uniform(-3e-3, 3e-3, (n, 3)))
    stacked = np.ascontiguousarray(p * rng.uniform(0.9, 1.1, (n, p.shape[1])))
    for k in (1, 4, n):
        for pk in (p, stacked[:k]):
            for levels, t_switch in ((load.levels[:k], load.t_switch), NO_INPUT):
                args = (pk, x[:k], u[:k], np.ascontiguousarray(levels), t_switch, 0.49, h, 60)
                assert np.array_equal(m3.integrator()(*args), advance(rhs, *args))


@pytest.mark.slow  # compiles the kernel afresh: about 20 s
def test_third_order_integrator_compiles_to_simd_code_without_fused_multiply_add():
    import re

    import numba

    from servo_cli.numerics.rk4 import INTEGRATOR_SIGNATURE
    from servo_cli.papers.mirsalim import plants

    # compiled now, with the kernel's options (cached code shows no machine code)
    fresh = numba.njit(INTEGRATOR_SIGNATURE, error_model="numpy")
    asm = fresh(plants._integrate_third_order.py_func).inspect_asm(INTEGRATOR_SIGNATURE.args)
    assert re.search(r"\bv?divpd\b", asm)  # packed divisions: the loop over runs is vectorised
    assert not re.search(r"\bv?f(?:n)?m(?:add|sub)\w*", asm)


def test_rig_draws_each_runs_load_from_its_own_generator():
    rig = Rig(
        u_bound=6.0, load_torque=np.array([0.003, 0.0, 0.003]), load_interval=0.5, load_offset=0.005
    )
    rngs = [np.random.default_rng(s) for s in (1, 2, 1)]
    load = rig.load_schedule(rngs, 2.0)
    assert np.allclose(load.t_switch, [0.505, 1.005, 1.505])
    assert np.array_equal(load.levels[0], load.levels[2]) and np.all(load.levels[1] == 0.0)
    assert np.all(np.abs(load.levels[0]) <= 0.003) and len(set(load.levels[0])) == 4
    alone = Rig(u_bound=6.0, load_torque=0.003, load_interval=0.5, load_offset=0.005)
    assert np.array_equal(
        alone.load_schedule([np.random.default_rng(1)], 2.0).levels[0], load.levels[0]
    )


def test_angle_noise_rig():
    rig = Rig(u_bound=6.0, angle_noise_std=0.01)
    e = rig.noise_draws([np.random.default_rng(s) for s in range(2)], 20000)
    y = np.stack(
        [
            rig.measure(np.zeros((2, 2)), ("encoder", "tachogenerator"), e[:, k])
            for k in range(e.shape[1])
        ],
        axis=1,
    )
    assert np.std(y[:, :, 0]) == pytest.approx(0.01, rel=0.02)
    assert np.all(y[:, :, 1] == 0.0)


class _Hold:
    """Half the supply bound, every sample (a controller without state)."""

    def reset(self, n_runs):
        pass

    def signals(self):
        return {}

    def __call__(self, t, y):
        return np.full(y.shape[0], 0.5)


def test_the_simulator_hands_the_rigs_load_schedule_to_the_integrator():
    # simulate draws the noise, then the load levels, from each run's generator, and advances
    # every sample with the schedule: the same bits as the integrator called sample by sample
    from servo_cli.sim.simulate import simulate

    m2 = MotorArm2.from_params(P)
    rig = Rig(load_torque=0.02, load_interval=0.25, tach_noise_std=0.01)  # noise drawn first
    tr = simulate(
        m2,
        _Hold(),
        rig,
        np.zeros(2),
        0.01,
        1.0,
        [np.random.default_rng(s) for s in (1, 2)],
        substeps=4,
    )
    rngs = [np.random.default_rng(s) for s in (1, 2)]
    rig.noise_draws(rngs, 101)
    load = rig.load_schedule(rngs, 1.0)
    integrate, (_, p) = m2.integrator(), m2.kernel()
    x, u = np.zeros((2, 2)), np.full(2, 0.5)
    for k in range(100):
        x = integrate(p, x, u, load.levels, load.t_switch, 0.01 * k, 0.0025, 4)
    assert np.array_equal(tr.x[:, -1], x)
    quiet = simulate(
        m2,
        _Hold(),
        Rig(),
        np.zeros(2),
        0.01,
        1.0,
        [np.random.default_rng(s) for s in (1, 2)],
        substeps=4,
    )
    assert not np.allclose(quiet.x[:, -1], x, rtol=1e-6)


def test_the_simulator_refuses_a_load_on_a_plant_without_one_and_steps_rk4_cannot_take():
    from servo_cli.errors import SpecError
    from servo_cli.papers.gorczyca.plants import LinearServo
    from servo_cli.sim.simulate import simulate

    rngs = [np.random.default_rng(0)]
    with pytest.raises(
        SpecError, match=r"^LinearServo takes no load torque \(rig\.load_torque > 0\)$"
    ):
        simulate(
            LinearServo(a=-1.0, b=1.0), _Hold(), Rig(load_torque=0.1), np.zeros(2), 0.01, 0.1, rngs
        )
    # an electrical time constant whose bound (1.3237 ms) and 3-substep step (1.7649 ms) each
    # have a third digit that a 0.1 % error in the message's scaling would round the other way
    m3 = dataclasses.replace(MotorArm3.from_params(P), mu=0.00066185)
    ts = 4 * m3.max_step  # RK4 steps of exactly max_step at 4 substeps: allowed
    simulate(m3, _Hold(), Rig(), np.zeros(3), ts, ts, rngs, substeps=4)
    with pytest.raises(SpecError) as exc:
        simulate(m3, _Hold(), Rig(), np.zeros(3), ts, ts, rngs, substeps=3)
    assert str(exc.value) == (
        "substeps = 3 gives RK4 steps of 1.76 ms, above the 1.32 ms that keep RK4 stable on "
        "MotorArm3; it needs substeps >= 4"
    )


def test_the_simulator_takes_ten_substeps_by_default_and_a_whole_number_start():
    from servo_cli.sim.simulate import simulate

    m2 = MotorArm2.from_params(P)
    runs = [
        simulate(m2, _Hold(), Rig(), x0, 0.01, 0.5, [np.random.default_rng(0)], **kw).x
        for x0, kw in ((np.array([0, 1]), {}), (np.array([0.0, 1.0]), {"substeps": 10}))
    ]
    assert np.array_equal(runs[0], runs[1])
