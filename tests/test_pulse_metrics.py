"""Paper B's tracking numbers (servo_cli.papers.mirsalim.metrics.pulse_metrics) on a hand-made
run whose every number follows from the module's definitions by hand.

The samples are binary fractions (0.5 s apart; angles in eighths), so each threshold the
definitions compare with (the band, the rise fraction, the bound, t_from) is met exactly by one
sample, and ">=" against ">" is decided by that sample.
"""

import math

import numpy as np
import pytest

from servo_cli.papers.mirsalim.metrics import pulse_metrics

V = 6.0  # the supply bound [V]
T_FROM = 9.0 + 1e-9  # t_from - 1e-9 is 9.0 exactly: the switch at 9 s is on the boundary


def _run():
    t = np.arange(44) / 2.0
    u_c = np.zeros(44)
    u_c[16:18], u_c[26:34] = 2.0, 2.0  # switches at 8 s (before t_from), 9, 13 and 17 s
    theta = u_c.copy()
    theta[17] = 2.5  # an error of 0.5 at 8.5 s, before t_from
    theta[18:26] = [2, 1, 0.5, -0.5, 0.25, -0.125, 0, 0.125]  # step A: 2 -> 0
    theta[26:34] = [0, 1, 1.25, 2.5, 2, 2, 1.5, 2]  # step B: 0 -> 2
    theta[34:44] = [2, 1.75, 1.5, 1.25, 1, 1, 1, 1, 1, 1]  # step C: 2 -> 0, never there
    u_cmd = np.zeros(44)
    u_cmd[5] = V  # at the bound, before t_from: not counted
    u_cmd[20] = V * (1.0 - 1e-9)  # exactly the bound's threshold: counted
    u_cmd[30] = -V
    return t, theta, u_c, u_cmd


def test_every_number_of_a_hand_made_run():
    m = pulse_metrics(*_run(), V, T_FROM, band=0.125, rise_fraction=0.75)
    # band 0.125 of |step| = 2 is 0.25. A: the last sample outside is k = 3 (|err| = 0.5); at
    # k = 4 |err| = 0.25 is on the band, inside: settled at 2.0 s. B: the last outside is the
    # second to last sample (k = 6): settled at k = 7, 3.5 s. C: outside to its end: NaN.
    assert m["steps"] == 3.0 and m["unsettled"] == 1.0
    assert m["settling_mean"] == (2.0 + 3.5) / 2 and math.isnan(m["settling_max"])
    # rise to 0.75 of the step (1.5), from the level before: A reaches theta = 0.5 exactly at
    # k = 2 (1.0 s), B 2.5 at k = 3 (1.5 s), C never (NaN)
    assert m["rise_mean"] == 1.25 and math.isnan(m["rise_max"])
    # overshoot: A 0.5 past 0, B 0.5 past 2: 25 % of the step each; C none: 0 %, not less
    assert m["overshoot_max"] == 25.0 and m["overshoot_mean"] == pytest.approx(50.0 / 3, rel=1e-15)
    # t >= 9 s: 26 samples, squared errors 5.59375 (A) + 6.0625 (B) + 16.875 (C)
    assert m["rms_error"] == pytest.approx(math.sqrt(28.53125 / 26), rel=1e-15)
    # the second half of each step: A k >= 4, B k >= 4, C k >= 5: 0.09375 + 0.25 + 5 over 13
    assert m["steady_rms"] == pytest.approx(math.sqrt(5.34375 / 13), rel=1e-15)
    assert m["saturated"] == 2 / 26  # 10 s (at the threshold) and 15 s (-V); not 2.5 s


def test_the_first_level_is_a_step_only_when_it_differs_from_the_command_before():
    t, theta = np.arange(4.0), np.array([0.0, 0.5, 0.0, 0.0])
    u_c = np.array([1.0, 0.0, 0.0, 0.0])  # 1 from the start, then 0 from t = 1 s
    assert pulse_metrics(t, theta, u_c, np.zeros(4), V, 0.0, u_c_before=0.0)["steps"] == 2.0
    assert pulse_metrics(t, theta, u_c, np.zeros(4), V, 0.0, u_c_before=1.0)["steps"] == 1.0
    assert pulse_metrics(t, theta, u_c, np.zeros(4), V, 0.0)["steps"] == 1.0
