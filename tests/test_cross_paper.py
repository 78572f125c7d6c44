"""exp10: paper B's self-tuner on paper A's rig, a spec and no code (its inputs checked here)."""

import math
import tomllib

import numpy as np
import pytest
from conftest import experiment
from scipy.signal import cont2discrete, ss2tf

from servo_cli.papers.gorczyca.params import PAPER_A, linear_coefficients
from servo_cli.spec.loading import load, spec_path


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
    assert data["paper"] == "A" and {r["plant"] for r in data["runs"]} == {
        "linear",
        "nonlinear",
        "rig",
    }
    assert {r["controller"]["kind"] for r in data["runs"]} == {"self_tuner"}  # paper B's


@pytest.mark.reproduction
def test_the_encoder_not_the_dead_zone_stalls_the_self_tuner():
    m = experiment("exp10").metrics
    assert m["mv_linear.unsettled"] == m["mv_nonlinear.unsettled"] == 0.0
    assert m["mv_rig_ideal_encoder.unsettled"] == 0.0 and m["mv_rig.unsettled"] >= 1.0
    # on the linear model RLS keeps the exact gain it starts from (to 1 %)
    assert m["mv_linear.gain_final"] == pytest.approx(2.9425e-4, rel=0.01)


@pytest.mark.reproduction
def test_rls_holds_the_parameters_it_does_not_estimate_at_the_prior():
    # run mv_rig_b_only estimates b1, b2 only: a1, a2, c1, c2 keep the prior's bits, so
    # 1 - a1 - a2 is the ZOH model's (the integrator, to round-off) and kappa is 0
    r = experiment("exp10")
    q0 = next(run for run in r.spec.runs if run.name == "mv_rig_b_only").controller.prior
    q_end = r.trajectories["mv_rig_b_only"].signals["q"][0, -1]
    assert np.array_equal(q_end[[0, 1, 4, 5]], np.asarray(q0)[[0, 1, 4, 5]])
    assert r.metrics["mv_rig_b_only.B_at_1_final"] == 1.0 - q0[0] - q0[1]
    assert r.metrics["mv_rig_b_only.kappa_final"] == 0.0
    assert r.metrics["mv_rig_b_only.gain_ratio"] > 1.5  # b1 + b2 estimated, and biased


@pytest.mark.reproduction
def test_saturated_counts_the_command_at_the_bound_not_the_control_after_the_dead_zone():
    # recomputed from the trajectory: after the dead zone |u| <= 1 - dead zone never reaches the
    # bound, while the command sits at it on a share of the samples after t_from
    r = experiment("exp10")
    tr = r.trajectories["mv_rig_ideal_encoder"]
    late = tr.t >= r.spec.metrics["t_from"] - 1e-9
    assert np.max(np.abs(tr.u[0])) == pytest.approx(1.0 - r.spec.rig.dead_zone, rel=1e-12)
    share = float(np.mean(np.abs(tr.u_cmd[0, late]) >= 1.0))
    assert share > 0.05
    assert r.metrics["mv_rig_ideal_encoder.saturated"] == share


@pytest.mark.reproduction
def test_the_final_design_taken_apart():
    r = experiment("exp10")
    m = r.metrics
    # C(q) = (q - exp(-omega_c Delta))^2 of Eq. (34) at q = 1
    omega_c = r.spec.runs[0].controller.omega_c
    assert m["final.C_at_1"] == pytest.approx(
        (1.0 - math.exp(-omega_c * r.spec.ts)) ** 2, rel=1e-12
    )
    # with B(1) = 0 and c1 = c2 = 0 the rest angle is the level whatever b1, b2 (Eq. 38 at q = 1)
    assert abs(m["final.true_a_c.rest_offset"]) < 1e-12
    # true_b keeps the estimated a's and c's and takes the prior's b's
    q0 = r.spec.runs[0].controller.prior
    assert m["final.true_b.gain"] == q0[2] + q0[3]
    assert m["final.true_b.B_at_1"] == m["final.estimated.B_at_1"] == m["mv_rig.B_at_1_final"]
    # frozen: RLS estimates nothing, so the frozen run's estimate is the final one throughout
    q = r.trajectories["final_estimated"].signals["q"][0]
    assert np.array_equal(q, np.broadcast_to(r.trajectories["mv_rig"].signals["q"][0, -1], q.shape))


@pytest.mark.reproduction
def test_kappa_carries_the_unit_of_the_papers_control():
    # kappa = (c1 + c2) / (b1 + b2): b in rad per unit of control, so s^2/m for paper A's
    # dimensionless u, V s^2/m for paper B's voltage
    assert "kappa [s^2/m]" in experiment("exp10").tables["tracking"].columns
    assert "kappa [V s^2/m]" in experiment("exp8").tables["tracking"].columns
