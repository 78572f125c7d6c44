"""A spec's ``[rig]`` in the units of the simulation (``servo_cli.sim.resolve.rig_of``), and the
sample of a bang-bang horizon (``servo_cli.papers.gorczyca.metrics.rest_to_rest_metrics``)."""

import math

import numpy as np
import pytest

from servo_cli.papers.gorczyca.metrics import rest_to_rest_metrics
from servo_cli.sim.resolve import rig_of
from servo_cli.spec.schema import RigSpec


def test_encoder_counts_become_an_increment_in_radians_and_noise_a_velocity():
    # 1000 counts per revolution: 2 pi / 1000 = 6.283185e-3 rad; tachogenerator noise of 1 %
    # of its 4 rad/s full scale: 0.04 rad/s
    rig = rig_of(RigSpec(encoder_counts=1000, tach_noise=0.01, tach_full_scale=4.0))
    assert rig.encoder_step == pytest.approx(2.0 * math.pi / 1000.0, rel=1e-15)
    assert rig.tach_noise_std == pytest.approx(0.04, rel=1e-15)
    assert rig_of(RigSpec()).encoder_step == 0.0


@pytest.mark.parametrize("T", [2.27, 2.34, 1.15])
def test_the_horizon_is_the_sample_nearest_T(T):
    # 2.34 / 0.01 = 233.99999999999997 in floats: the sample of T = 2.34 s is k = 234, not 233
    ts = 0.01
    t = np.arange(301) * ts
    y = np.column_stack((t, np.zeros_like(t)))
    out = rest_to_rest_metrics(t, y, np.zeros_like(t), 3.0, 0.0, 0.01, 0.01, 0.01, T)
    assert out["x1_T"] == t[round(T / ts)] == pytest.approx(T, abs=1e-12)
