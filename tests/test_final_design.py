"""The design a self-tuner run ends with, at rest
(``servo_cli.papers.mirsalim.analyses.final_design``)."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from servo_cli.papers.mirsalim.analyses.final_design import rest_angle
from servo_cli.papers.mirsalim.controllers.selftuning import (
    MinimumVarianceSelfTuner,
    PulseReference,
    double_pole,
    mv_design,
)
from servo_cli.papers.mirsalim.kinds.analyses import FinalDesignOptions

DELTA, G, LEVEL = 0.01, 9.80665, 0.5
C = double_pole(3.0, DELTA)  # exp10's noise polynomial
# Eq. (25) for paper A's linear servo (exp10's prior): a1 + a2 = 1, the integrator; no gravity
TRUE = np.array(
    [
        1.9923372023911488,
        -0.9923372023911486,
        0.00014731433661419047,
        0.00014693709156576862,
        0.0,
        0.0,
    ]
)


def _traded(B1: float, gravity: float) -> np.ndarray:
    """TRUE with 1 - a1 - a2 = B1 and (c1 + c2) g = gravity: the integrator traded for gravity."""
    q = TRUE.copy()
    q[0] -= B1
    q[4] = q[5] = gravity / G / 2.0
    return q


def _kappa(q: np.ndarray) -> float:
    return float((q[4] + q[5]) / (q[2] + q[3]))


@pytest.mark.parametrize(("B1", "gravity"), [(-0.01, -0.0099), (-0.067, -0.0675), (0.0, 0.0)])
def test_the_rest_angle_solves_eq38_at_q_equal_1(B1, gravity):
    # at rest Va = 0 and, by Eq. (38) at q = 1 (B(1) R(1) + A(1) S(1) = C(1)) and
    # T(1) = C(1) / A(1) (Eq. 40): (C(1) - B(1) R(1)) y + R(1) (c1 + c2) g sin y = C(1) u_c,
    # an equation in R(1) alone (rest_angle uses R(1), S(1), T(1) of the design)
    q = _traded(B1, gravity)
    d = mv_design(q[None, :], C)
    y = rest_angle(d, _kappa(q), G, LEVEL)
    R1, C1 = 1.0 + d.r0[0], C.sum()
    residual = (C1 - B1 * R1) * y + R1 * gravity * math.sin(y) - C1 * LEVEL
    assert abs(residual) < 1e-13 * C1
    if B1 == gravity == 0.0:  # the integrator kept, no gravity term: the level itself
        assert y == pytest.approx(LEVEL, abs=1e-13)


@pytest.mark.parametrize(("B1", "gravity"), [(-0.01, -0.0099), (-0.067, -0.0675)])
def test_the_frozen_loop_on_an_exact_plant_comes_to_rest_at_the_rest_angle(B1, gravity):
    # an independent recomputation: the self-tuner with RLS off (P0 = 0) and the traded design,
    # closed around Eq. (25) with the true parameters (paper A's linear servo, exactly sampled),
    # simulated sample by sample for 200 s
    q = _traded(B1, gravity)
    ctrl = MinimumVarianceSelfTuner(
        reference=PulseReference(LEVEL, 1e6), q0=q, P0=0.0, V_max=1.0, g=G, C=C
    )
    ctrl.reset(1)
    a1, a2, b1, b2 = TRUE[:4]
    y, V = [0.0, 0.0], [0.0]
    for k in range(20000):
        V.append(float(ctrl(k * DELTA, np.array([[y[-1], 0.0]]))[0]))
        y.append(a1 * y[-1] + a2 * y[-2] + b1 * V[-1] + b2 * V[-2])
    y_rest = rest_angle(mv_design(q[None, :], C), _kappa(q), G, LEVEL)
    assert abs(LEVEL - y_rest) > 0.1  # the trade leaves an offset at the level
    assert y[-1] == pytest.approx(y_rest, abs=1e-9)


def test_final_design_options_refuse_the_name_of_the_estimate_itself():
    with pytest.raises(ValidationError, match="estimated"):
        FinalDesignOptions(kind="final_design", run="mv", substitute={"estimated": ["b1"]})
    with pytest.raises(ValidationError):
        FinalDesignOptions(kind="final_design", run="mv", substitute={"x": ["d1"]})
