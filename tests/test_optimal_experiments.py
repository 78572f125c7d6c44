"""exp2 and exp5 through the runner, against independent sources."""

import numpy as np
import pytest
from conftest import experiment
from scipy.linalg import solve_continuous_are

from servo_cli.loading import load, spec_path
from servo_cli.papers.gorczyca.analyses import solve_time_optimal_phase_plane

pytestmark = pytest.mark.reproduction


def test_exp2_structural_solution_agrees_with_quadrature_and_closed_form():
    m = experiment("exp2").metrics
    # the phase-plane quadrature (servo_cli.papers.gorczyca.phase_plane) is an independent method
    assert m["nonlinear.T"] == pytest.approx(m["quadrature.T"], abs=1e-6)
    assert m["nonlinear.t1"] == pytest.approx(m["quadrature.t1"], abs=1e-6)
    assert m["linear.T"] == pytest.approx(m["closed_form.T"], abs=1e-6)
    assert m["linear.t1"] == pytest.approx(m["closed_form.t1"], abs=1e-6)
    assert m["nonlinear.n_switches"] == 1
    assert m["nonlinear.residual.max_condition"] < 1e-8
    assert m["nonlinear.residual.terminal"] < 1e-8


def test_exp2_sensitivity_to_c_matches_finite_differences_of_the_quadrature():
    m = experiment("exp2").metrics
    h = 1e-3
    up = solve_time_optimal_phase_plane(
        load(spec_path("exp2"), [f"params.c={2.99 + h}"]).param_values(), "nonlinear"
    )
    down = solve_time_optimal_phase_plane(
        load(spec_path("exp2"), [f"params.c={2.99 - h}"]).param_values(), "nonlinear"
    )
    assert m["sensitivity.c.T"] == pytest.approx((up.T - down.T) / (2 * h), rel=1e-4)
    assert m["sensitivity.c.t1"] == pytest.approx((up.t1 - down.t1) / (2 * h), rel=1e-4)


def test_exp5_lq_gain_cost_ordering_and_rig():
    m = experiment("exp5").metrics
    # K = R^-1 B' P from the Riccati equation of the linear model, u = -K (x - xf)
    a, b = -1 / 1.3, 8 * 30 * 0.016 / 1.3
    A, B = np.array([[0, 1], [0, a]]), np.array([[0], [b]])
    P = solve_continuous_are(A, B, np.diag([50.0, 1.0]), np.array([[240.0]]))
    K = (B.T @ P / 240.0).ravel()
    assert [m["lq.K1"], m["lq.K2"]] == pytest.approx(K.tolist(), rel=1e-10)
    # the optimum of Eq. (10) cannot cost more than the saturated LQ law on the same model
    assert m["opt.S"] < m["lq.S"]
    assert 1.0 < m["ratio"] < 1.0703  # below the paper's ratio (exp5 reason)
    assert np.isfinite(m["rig_lq.S"]) and np.isfinite(m["rig_opt.S"])
    readings = experiment("exp5").tables["readings"].set_index("reading")
    assert readings.loc["Eq. (10) as printed", "S_lq"] == pytest.approx(m["lq.S"])


@pytest.mark.reproduction
def test_exp5_with_the_gain_that_reproduces_exp2s_horizon_gives_the_numbers_its_reason_cites():
    # exp5's reason: "With c = 3.05 ... (servo run exp5 --set params.c=3.05), that reading gives
    # 14512 and 13539, ratio 1.0718" (the solver's homotopy once failed at exactly this c)
    from conftest import cached_run

    m = cached_run(load(spec_path("exp5"), ["params.c=3.05", "analyses.0.rig=false"])).metrics
    assert m["volts_no_half.S_lq"] == pytest.approx(14512, abs=0.5)
    assert m["volts_no_half.S_opt"] == pytest.approx(13539, abs=0.5)
    assert m["volts_no_half.ratio"] == pytest.approx(1.0718, abs=5e-5)
