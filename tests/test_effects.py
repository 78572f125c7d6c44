"""Each rig effect in isolation (servo_cli.sim.effects)."""

import numpy as np
import pytest

from servo_cli.sim.effects import Rig, add_noise, dead_zone, quantise, saturate


def test_saturation_clips_at_the_bound():
    u = np.array([-3.0, -1.0, -0.2, 0.0, 0.7, 1.0, 2.0])
    np.testing.assert_array_equal(saturate(u, 1.0), [-1.0, -1.0, -0.2, 0.0, 0.7, 1.0, 1.0])


def test_dead_zone_band_and_offset():
    w = 0.05
    u = np.array([-1.0, -0.05, -0.049, 0.0, 0.03, 0.05, 0.06, 1.0])
    np.testing.assert_allclose(dead_zone(u, w), [-0.95, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.95])
    np.testing.assert_array_equal(dead_zone(u, 0.0), u)
    # a unit width takes a whole unit off (the bound itself is then dead); width 0 returns u as
    # it is, to the sign of a zero (a regulator's -sgn(0) = -0.0 stays -0.0)
    np.testing.assert_array_equal(dead_zone(np.array([1.5, -2.0, 0.5]), 1.0), [0.5, -1.0, 0.0])
    assert np.signbit(dead_zone(np.array([-0.0]), 0.0)[0])


def test_encoder_reads_whole_increments():
    counts = 2000
    step = 2 * np.pi / counts
    x = np.array([-1.5 * step, -0.1 * step, 0.0, 0.4 * step, 1.0001 * step, 3.99 * step, 10.0])
    y = quantise(x, step)
    np.testing.assert_allclose(y / step, [-2, -1, 0, 0, 1, 3, np.floor(10.0 / step)], atol=1e-9)
    assert np.all((x - y >= 0) & (x - y < step))
    np.testing.assert_array_equal(quantise(x, 0.0), x)


def test_quantisation_error_over_a_ramp_is_uniform_on_one_step():
    step = 2 * np.pi / 2000
    x = np.linspace(0.0, 1.0, 200_001)
    err = x - quantise(x, step)
    assert err.max() < step and err.min() >= 0.0
    assert err.mean() == pytest.approx(step / 2, rel=0.01)


def test_noise_statistics_for_a_seed():
    std = 0.004
    rig = Rig(tach_noise_std=std)
    n = 200_000
    e = rig.noise_draws([np.random.default_rng(7)], n)[0, :, 1]
    noisy = add_noise(np.zeros(n), std, e)
    # sample std within 1 % (4.5 standard errors of sqrt(1 / 2n)), mean within 4 standard errors
    assert noisy.std() == pytest.approx(std, rel=0.01)
    assert abs(noisy.mean()) < 4 * std / np.sqrt(n)
    # the same seed gives the same draws, and a run's draws do not depend on its batch
    again = rig.noise_draws([np.random.default_rng(7)], n)[0, :, 1]
    np.testing.assert_array_equal(e, again)
    batch = rig.noise_draws([np.random.default_rng(3), np.random.default_rng(7)], n)
    np.testing.assert_array_equal(batch[1, :, 1], e)
    # the angle and velocity streams are independent
    assert abs(np.corrcoef(batch[1, :, 0], e)[0, 1]) < 4 / np.sqrt(n)


def test_noise_off_draws_nothing():
    rig = Rig(tach_noise_std=0.0)
    rng = np.random.default_rng(1)
    state = rng.bit_generator.state
    assert not rig.noise_draws([rng], 10).any()
    assert rng.bit_generator.state == state


def test_rig_chains_saturation_then_dead_zone():
    rig = Rig(u_bound=1.0, dead_zone=0.1)
    np.testing.assert_allclose(rig.actuate(np.array([5.0, 0.05, -0.5])), [0.9, 0.0, -0.4])


def test_each_sensor_adds_its_own_draws():
    # Rig.measure: the angle reading takes column 0 of the draws, the tachogenerator column 1
    rig = Rig(tach_noise_std=0.5, angle_noise_std=0.25)
    x = np.array([[1.0, 2.0], [3.0, 4.0]])
    e = np.array([[1.0, -2.0], [0.5, 3.0]])
    y = rig.measure(x, ("encoder", "tachogenerator"), e)
    assert np.array_equal(y[:, 0], x[:, 0] + 0.25 * e[:, 0])
    assert np.array_equal(y[:, 1], x[:, 1] + 0.5 * e[:, 1])


def test_each_output_is_read_by_the_sensor_its_plant_declares():
    # the velocity first, an ideal third sensor: columns follow the declaration, not a position
    rig = Rig(tach_noise_std=0.5, angle_noise_std=0.25, encoder_step=1.0)
    x = np.array([[2.0, 1.5, 7.0], [4.0, -0.5, 8.0]])
    e = np.array([[1.0, -2.0], [0.5, 3.0]])
    y = rig.measure(x, ("tachogenerator", "encoder", "ideal"), e)
    assert np.array_equal(y[:, 0], x[:, 0] + 0.5 * e[:, 1])
    assert np.array_equal(y[:, 1], np.floor(x[:, 1]) + 0.25 * e[:, 0])
    assert np.array_equal(y[:, 2], x[:, 2])


def test_noise_and_encoder_at_unit_size_and_switched_off():
    x, e = np.array([-0.0, 0.3, -1.7]), np.array([0.5, -2.0, 1.0])
    np.testing.assert_array_equal(add_noise(x, 1.0, e), x + e)  # std 1 is noise too
    np.testing.assert_array_equal(quantise(x, 1.0), [-0.0, 0.0, -2.0])  # whole units
    assert np.signbit(add_noise(x, 0.0, e)[0])  # switched off: x as it is, -0.0 included
