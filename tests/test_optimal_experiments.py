"""exp2 and exp5 through the runner, against independent sources."""

import numpy as np
import pytest
from conftest import experiment
from scipy.linalg import solve_continuous_are

from servo_cli.papers.gorczyca.analyses.runs import solve_time_optimal_phase_plane
from servo_cli.spec.loading import load, spec_path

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


def test_exp5_variant_c305_is_the_spec_run_with_that_gain_and_gives_the_numbers_its_reason_cites():
    # exp5's reason quotes analysis c305 as "servo run exp5 with params.c set to it": the
    # variant's metrics are those of that run, to all digits (the solver's homotopy once failed
    # at exactly this c)
    from conftest import cached_run

    m = experiment("exp5").metrics
    variant = next(a for a in experiment("exp5").spec.analyses if a.name == "c305")
    c = variant.params["c"]
    overrides = [f"params.c={c}", "analyses.0.rig=false", "reported={}", "plots=[]"]
    run = cached_run(load(spec_path("exp5"), overrides)).metrics
    for key in (
        "lq.S",
        "opt.S",
        "ratio",
        "volts_no_half.S_lq",
        "volts_no_half.S_opt",
        "volts_no_half.ratio",
    ):
        assert m[f"c305.{key}"] == run[key], key
    # the values issue 19 lists for this reading (14512 / 13539 / 1.0718)
    assert m["c305.volts_no_half.S_lq"] == pytest.approx(14512, abs=0.5)
    assert m["c305.volts_no_half.S_opt"] == pytest.approx(13539, abs=0.5)
    assert m["c305.volts_no_half.ratio"] == pytest.approx(1.0718, abs=5e-5)
    # against the paper's 13341.2 and 12465.24 (Sec. 3.5): 8.8 % and 8.6 % above, the ratio 0.15 %
    assert m["c305.volts_no_half.S_lq_vs_paper"] == pytest.approx(
        100 * (14511.966 / 13341.2 - 1), abs=1e-4
    )
    assert m["c305.volts_no_half.S_opt_vs_paper"] == pytest.approx(
        100 * (m["c305.volts_no_half.S_opt"] / 12465.24 - 1), rel=1e-12
    )
    assert m["c305.volts_no_half.ratio_vs_paper"] == pytest.approx(
        100 * (m["c305.volts_no_half.ratio"] / (13341.2 / 12465.24) - 1), rel=1e-9
    )


def test_exp5_rig_costs_count_the_applied_control_and_the_saturated_command_on_0_to_30_s():
    # issue 19, item 7: the costs integrate u after the dead zone and stop at t_final = 30 s,
    # where the open-loop run is 0.082 rad short; with the saturated command S = 436.20 and
    # the ratio 0.992 (the reviewer's own integration)
    from servo_cli.papers.gorczyca.mse.lq import QuadraticIndex

    result = experiment("exp5")
    m, spec = result.metrics, result.spec
    index = QuadraticIndex(x1f=spec.param("x1f"), q1=50.0, q2=1.0, R=240.0)
    S = {}
    for name in ("rig_lq", "rig_opt"):
        tr = result.trajectories[name]
        assert tr.t[-1] == pytest.approx(spec.t_final)
        x1, x2, u = tr.x[0, :, 0], tr.x[0, :, 1], tr.u[0]
        command = np.clip(tr.u_cmd[0], -1.0, 1.0)
        assert np.abs(u).max() < 1.0 - spec.rig.dead_zone + 1e-12 < np.abs(command).max() + 1e-12
        h = np.diff(tr.t)
        state = 0.5 * (50.0 * (x1 - index.x1f) ** 2 + x2**2)
        for key, v in (("S", u), ("S_cmd", command)):
            S[f"{name}.{key}"] = float(
                np.sum(h * (state[1:] + state[:-1]) / 2) + np.sum(h * 120.0 * v[:-1] ** 2)
            )
            assert m[f"{name}.{key}"] == pytest.approx(S[f"{name}.{key}"], rel=1e-12)
        assert m[f"{name}.z1_end"] == x1[-1] - index.x1f
    assert m["rig_opt.z1_end"] == pytest.approx(-0.082, abs=5e-4)
    assert m["rig_opt.S_cmd"] == pytest.approx(436.20, abs=5e-3)
    assert m["rig_ratio_cmd"] == pytest.approx(0.992, abs=5e-4)
    assert m["rig_ratio"] == pytest.approx(S["rig_lq.S"] / S["rig_opt.S"], rel=1e-12)
    assert m["rig_ratio_cmd"] == pytest.approx(S["rig_lq.S_cmd"] / S["rig_opt.S_cmd"], rel=1e-12)
