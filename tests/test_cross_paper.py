"""exp10: paper B's self-tuner on paper A's rig, a spec and no code (its inputs checked here)."""

import tomllib

import numpy as np
import pytest
from conftest import experiment
from scipy.signal import cont2discrete, ss2tf

from servo_cli.loading import load, spec_path
from servo_cli.papers.gorczyca.params import PAPER_A, linear_coefficients


def test_the_prior_is_the_zoh_model_of_paper_as_linear_servo():
    # Eq. (25) without gravity for dx1 = x2, dx2 = a x2 + b u (Eqs. 2-3 of paper A), sampled with a
    # zero-order hold: theta_{k+2} = a1 theta_{k+1} + a2 theta_k + b1 u_{k+1} + b2 u_k
    p = {k: v.value for k, v in PAPER_A.items()}
    a, b = linear_coefficients(p["Ts"], p["n"], p["Ks"], p["vmax"])
    spec = load(spec_path("exp10"))
    A, B = np.array([[0.0, 1.0], [0.0, a]]), np.array([[0.0], [b]])
    sys_d = cont2discrete((A, B, np.array([[1.0, 0.0]]), np.zeros((1, 1))), spec.ts, "zoh")
    num, den = ss2tf(*sys_d[:4])
    expected = [-den[1], -den[2], num[0, 1], num[0, 2], 0.0, 0.0]
    for run in spec.runs:
        assert run.controller.kind == "self_tuner"
        np.testing.assert_allclose(run.controller.prior, expected, rtol=1e-12, atol=1e-18)


def test_the_spec_names_kinds_of_both_papers():
    data = tomllib.loads(spec_path("exp10").read_text())
    assert data["paper"] == "A" and {r["plant"] for r in data["runs"]} == {"linear", "nonlinear",
                                                                           "rig"}  # fmt: skip
    assert {r["controller"]["kind"] for r in data["runs"]} == {"self_tuner"}  # paper B's


@pytest.mark.reproduction
def test_the_encoder_not_the_dead_zone_stalls_the_self_tuner():
    m = experiment("exp10").metrics
    assert m["mv_linear.unsettled"] == m["mv_nonlinear.unsettled"] == 0.0
    assert m["mv_rig_ideal_encoder.unsettled"] == 0.0 and m["mv_rig.unsettled"] >= 1.0
    # on the linear model RLS keeps the exact gain it starts from (to 1 %)
    assert m["mv_linear.gain_final"] == pytest.approx(2.9425e-4, rel=0.01)


@pytest.mark.reproduction
def test_kappa_carries_the_unit_of_the_papers_control():
    # kappa = (c1 + c2) / (b1 + b2): b in rad per unit of control, so s^2/m for paper A's
    # dimensionless u, V s^2/m for paper B's voltage
    assert "kappa [s^2/m]" in experiment("exp10").tables["tracking"].columns
    assert "kappa [V s^2/m]" in experiment("exp8").tables["tracking"].columns
