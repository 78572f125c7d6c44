"""Paper B's experiments exp6-exp9 through the runner: specs, options, key numbers, claims."""

from datetime import UTC, datetime

import numpy as np
import pytest
from conftest import experiment, fresh_run

from servo_cli.errors import SpecError
from servo_cli.kinds import registry
from servo_cli.kinds.context import AnalysisContext, context
from servo_cli.papers.mirsalim.analyses.claims import CLAIMS, CONDITIONS, per_seed_table
from servo_cli.papers.mirsalim.analyses.model_checks import better_from
from servo_cli.papers.mirsalim.analyses.tracking import tracking_metrics
from servo_cli.papers.mirsalim.controllers.rls import parameters_of
from servo_cli.papers.mirsalim.metrics import pulse_metrics
from servo_cli.papers.mirsalim.params import design_coefficients, nominal
from servo_cli.record import outputs, runner
from servo_cli.spec.loading import load, spec_path

P = nominal()
D = design_coefficients(P)
EXPERIMENTS = ("exp6", "exp7", "exp8", "exp9")
ENCODER = 2 * np.pi / 2048  # the specs' 2048-count encoder


@pytest.mark.parametrize("exp_id", EXPERIMENTS)
def test_spec_loads_with_registered_analyses_and_plots(exp_id):
    spec = load(spec_path(exp_id))
    assert spec.paper == "B" and spec.reported
    paper = registry.paper("B")
    assert all(a.kind in paper.analyses for a in spec.analyses)
    assert all(p.kind in paper.figures for p in spec.plots)
    assert all(r.controller.kind in paper.controllers for r in spec.runs)
    # the specs write the chosen values they rely on explicitly
    assert spec.params["Delta"] == spec.ts == P["Delta"]


def _write(path, exp_id, old, new):
    text = spec_path(exp_id).read_text()
    assert old in text
    path.write_text(text.replace(old, new))
    return path


def test_misspelled_option_is_one_line_naming_it(tmp_path):
    bad = _write(tmp_path / "typo.toml", "exp8", "transient_overshoot =", "transient_overshot =")
    with pytest.raises(SpecError) as exc:
        load(bad)
    message = str(exc.value)
    assert "\n" not in message
    assert "transient_overshot" in message and "unknown key" in message


@pytest.mark.parametrize(
    ("exp_id", "old", "new", "key"),
    [
        ("exp8", "band = 0.02", "bandwidth = 0.02", "nearest: band"),
        ("exp8", 'law = "mv", prior = "motor_only"', 'law = "lqr", prior = "motor_only"', "law"),
        ("exp8", 'prior = "motor_only"', 'prior = "none"', "prior"),
        ("exp9", "replicates = 200", "replicates = 0", "replicates"),
        ("exp6", "Deltas = [0.005, 0.01,", "Deltas = [0.01, 0.005,", "Deltas must increase"),
    ],
)
def test_impossible_option_is_rejected(tmp_path, exp_id, old, new, key):
    with pytest.raises(SpecError, match=key):
        load(_write(tmp_path / "bad.toml", exp_id, old, new))


def test_sampling_period_and_substeps_are_checked_before_simulating():
    # one sampling period: ts must be params.Delta
    with pytest.raises(SpecError, match=r"params\.Delta"):
        runner.run(load(spec_path("exp8"), ["ts=0.02"]))
    # RK4 on the current of Eq. (3) needs steps <= 2 mu = 0.18 ms: 55 substeps at Delta = 10 ms
    with pytest.raises(SpecError, match="substeps >= 55"):
        runner.run(load(spec_path("exp8"), ["substeps=20"]))


@pytest.mark.reproduction
def test_comparison_statuses():
    expected = {
        "exp6": {
            "eq22_more_accurate",
            "eq26_as_printed",
            "switching_degrades",
            "datasheet_consistent",
        },
        "exp7": {"converge_ideal", "converge_rig", "gravity_coefficient_rig"},
        "exp8": {"transient_is_uncompensated_gravity"},
        "exp9": {
            "less_sensitive_noise_response",
            "less_sensitive_load_steady",
            "less_sensitive_load_response",
            "more_rapid_noise",
            "more_rapid_load",
            "high_frequency_noise",
            "high_frequency_load",
        },
    }
    for exp_id, deviations in expected.items():
        c = experiment(exp_id).comparison
        assert "fail" not in set(c.status), exp_id
        assert set(c.quantity[c.status == "deviation"]) == deviations, exp_id
        assert not c.note.str.contains("{", regex=False).any(), exp_id  # every template filled


@pytest.mark.reproduction
def test_exp6_discrete_models_and_time_scales():
    m = experiment("exp6").metrics
    # tests/test_paper_b_discrete.py: Eqs. (23), (24) are the ZOH model to round-off; Eqs. (18),
    # (22) lack n1 (coefficient error 1, and 1 + |alpha| Delta for Eq. 18, largest at 0.2 s)
    assert m["discrete.eq23.coef_err"] < 1e-12 and m["discrete.eq24.coef_err"] < 1e-12
    assert m["discrete.eq22.coef_err"] == pytest.approx(1.0, abs=1e-9)
    assert m["discrete.eq18.coef_err"] == pytest.approx(1 - D.alpha * 0.2, rel=0.05)
    # one-step error on a sine of f = 1 Hz: relative RMS pi f Delta for both approximations
    for name in ("eq18", "eq22"):
        assert m[f"discrete.{name}.rel_err"] == pytest.approx(np.pi * 0.01, rel=0.06)
        assert m[f"discrete.{name}.slope"] == pytest.approx(1.0, abs=0.1)
    # tests/test_paper_b_rls.py: as printed, c1 + c2 is |alpha Delta| / 6 of the correct sum
    assert m["eq26.printed_gain_ratio"] == pytest.approx(-D.alpha * 0.01 / 6, rel=0.02)
    assert m["eq26.printed_err"] == pytest.approx(2.0) and m["eq26.corrected_err"] < 1e-12
    # tests/test_paper_b_params.py: V_ud peaks at mu A 2 pi f (smooth) and 2 A (square wave)
    assert m["timescales.smooth.V_ud_max"] == pytest.approx(D.mu * 3.0 * 2 * np.pi * 2, rel=0.1)
    assert m["timescales.switching.V_ud_max"] == pytest.approx(6.0, rel=1e-3)
    assert m["timescales.switching.domega_max"] == pytest.approx(D.mu * D.beta * 3.0, rel=0.1)
    assert m["timescales.V_ud_ratio"] > 30
    # the words say "times the smooth input's difference" of the absolute differences: the
    # ratio of the domega_max (issue 29: 0.0502 / 0.0202 = 2.49; 2.36 was of domega_rel)
    ratio = m["timescales.switching.domega_max"] / m["timescales.smooth.domega_max"]
    assert m["timescales.domega_ratio"] == ratio and ratio == pytest.approx(2.49, abs=0.005)
    # the numbers exp6's words cite: mu = La / Ra, mu beta A (A = 3 V, the spec's amplitude),
    # the period from which Eq. (22) predicts better (discrete_models.csv), the missing term
    assert m["timescales.mu"] == pytest.approx(P["La"] / P["Ra"], rel=1e-12)
    assert m["timescales.mu_beta_A"] == pytest.approx(D.mu * D.beta * 3.0, rel=1e-12)
    assert m["discrete.eq22_better_from"] == 0.05
    assert m["discrete.missing_input_err"] == pytest.approx(m["discrete.eq22.rel_err"], rel=0.01)


@pytest.mark.reproduction
def test_exp7_rls_in_the_loop():
    result = experiment("exp7")
    m = result.metrics
    q = parameters_of(P)
    for i, name in enumerate(("a1", "a2", "b1", "b2", "c1", "c2")):
        assert m[f"rls.true.{name}"] == q[i]
    assert m["rls.true.kappa"] == pytest.approx(D.gamma * P["m"] * P["l"] / D.beta, rel=1e-12)
    # a1 + a2 = 1 identically (Eq. 26): found to 1e-4 with ideal sensors, 1e-3 with the rig's
    assert abs(m["rls.ideal.a1_plus_a2.final_err"]) < 1e-4
    assert abs(m["rls.rig.a1_plus_a2.final_err"]) < 1e-3
    # tests/test_paper_b_control.py: kappa converges to gamma m l / beta, 0.3 % off with ideal
    # sensors; sensor noise biases least squares (here 2 mrad on top of the encoder)
    assert abs(m["rls.ideal.kappa.final_err"]) < 0.01
    assert 0.01 < abs(m["rls.rig.kappa.final_err"]) < 0.1
    # tests/test_paper_b_rls.py: the sum c1 + c2 is identified far better than c1 and c2
    assert m["rls.ideal.c1_plus_c2.rel_se"] < m["rls.ideal.c1.rel_se"] / 4
    assert m["rls.ideal.cond"] > 1e9
    table = result.tables["identifiability"].set_index("quantity")
    assert list(table.loc[["c1", "c2"], "identified, ideal"]) == ["only as c1+c2"] * 2
    history = result.tables["rls_estimates"]
    assert len(history) == 2 * len(result.trajectories["ideal"].t)
    # samples_to_within recomputed from the history: b1 + b2 on the rig leaves the 1 % band for
    # the last time at sample 1001 and ends inside it (the reason of converge_rig cites 1002)
    rig = history[history.run == "rig"]
    b = (rig["b1 [rad/V]"] + rig["b2 [rad/V]"]).to_numpy()
    outside = np.flatnonzero(np.abs(b / m["rls.true.b1_plus_b2"] - 1.0) > 0.01)
    assert outside[-1] < len(b) - 1
    assert m["rls.rig.b1_plus_b2.samples"] == outside[-1] + 1 == 1002


@pytest.mark.reproduction
def test_exp8_minimum_variance_tracking():
    m = experiment("exp8").metrics
    # tests/test_paper_b_control.py: the designed double pole at 10 rad/s settles a step to 2 %
    # in 0.58 s, ((1 + w t) exp(-w t) = 0.02); allowed 0.8 s; overshoot < 2 %, saturation < 2 %
    assert m["mv.unsettled"] == 0 and 0.4 < m["mv.settling_max"] < 0.8
    assert m["mv.overshoot_max"] < 2.0 and m["mv.saturated"] < 0.02
    assert m["mv.steady_rms"] < 3 * ENCODER
    assert abs(m["mv.kappa_err"]) < 0.05
    # the initial transient, and what causes it with the motor-only prior
    assert m["mv.first.overshoot"] > 5.0 and m["mv_gravity_known.first.overshoot"] > 5.0
    assert m["mv_linear_known.first.overshoot"] < 1.0
    assert m["claims.initial_transient"] == 1.0 and m["claims.transient_is_gravity"] == 0.0
    assert m["claims.encoder_step"] == pytest.approx(ENCODER, rel=1e-12)


@pytest.mark.reproduction
def test_the_rise_fraction_of_the_spec_reaches_every_rise_time():
    # [metrics] rise_fraction, set to 0.5, reaches the per-run metrics (exp8's mv run) and the
    # per-seed table of exp9, on the trajectories already computed
    result = experiment("exp8")
    spec = load(spec_path("exp8"), ["metrics.rise_fraction=0.5"])
    run = next(r for r in spec.runs if r.name == "mv")
    tr = result.trajectories["mv"]
    half = tracking_metrics(run.controller, context(spec, run), tr)
    again = pulse_metrics(
        tr.t, tr.x[0, :, 0], tr.signals["u_c"][0], tr.u_cmd[0], 6.0, 4.0, rise_fraction=0.5
    )
    assert half["rise_mean"] == again["rise_mean"] < result.metrics["mv.rise_mean"]
    nine = experiment("exp9")
    spec = load(spec_path("exp9"), ["metrics.rise_fraction=0.5"])
    ctx = AnalysisContext(spec, spec.param_values(), nine.trajectories, nine.metrics, "V")
    faster = per_seed_table(spec.analyses[0], ctx)
    assert (faster["rise_mean"] < nine.tables["per_seed"]["rise_mean"]).all()


@pytest.mark.reproduction
def test_exp9_clean_minimum_variance_run_is_exp8s():
    # same plant, reference, prior, encoder and no disturbance: exp9's clean run (batched with
    # the pole-placement runs and the disturbed ones) reproduces exp8's run (batched with its
    # diagnostic runs)
    a = experiment("exp9").trajectories["mv_clean"]
    b = experiment("exp8").trajectories["mv"]
    assert np.allclose(a.x[0], b.x[0], rtol=0.0, atol=1e-12)
    assert np.array_equal(a.u, b.u)


@pytest.mark.reproduction
def test_exp9_pairs_the_noise_and_recomputes_the_verdicts():
    result = experiment("exp9")
    spec = result.spec
    step = 2 * np.pi / spec.rig.encoder_counts
    noise = {}
    for kind in ("mv", "pp"):
        tr = result.trajectories[f"{kind}_noise"]
        noise[kind] = tr.y[:, :, 0] - np.floor(tr.x[:, :, 0] / step) * step
    # both self-tuners read the same angle noise, of the spec's standard deviation
    assert np.allclose(noise["mv"], noise["pp"], atol=1e-12)
    assert np.std(noise["mv"]) == pytest.approx(spec.rig.angle_noise, rel=0.1)
    per_seed, m = result.tables["per_seed"], result.metrics
    options = spec.analyses[0]
    n_seeds = next(r.replicates for r in spec.runs if r.name == "mv_noise")
    for name, claim in CLAIMS.items():
        for cond in CONDITIONS:
            sel = per_seed[(per_seed.condition == cond) & (per_seed.pulse == claim.pulse)]
            mv = sel[sel.controller == "mv"].sort_values("seed")[claim.measure].to_numpy()
            pp = sel[sel.controller == "pp"].sort_values("seed")[claim.measure].to_numpy()
            d = mv - pp
            t = d.mean() / (d.std(ddof=1) / np.sqrt(len(d)))
            assert len(d) == n_seeds == 200
            assert m[f"{name}.{cond}.t"] == pytest.approx(t, rel=1e-12)
            holds = t <= -options.z and -d.mean() / pp.mean() >= options.min_effect
            assert m[f"{name}.{cond}.holds"] == float(holds)
    assert m["maintains.noise.holds"] == 1.0


@pytest.mark.reproduction
def test_same_spec_and_seed_give_byte_identical_csv_files(tmp_path):
    # exp7 has encoder and angle noise: everything random comes from the seed
    # two independent runs (not the session's cache) of exp7 cut to 3 s
    short = ["t_final=3.0", "plots=[]"]
    for name in ("a", "b"):
        result = fresh_run(load(spec_path("exp7"), short))
        outputs.write(result, tmp_path / name, datetime.now(UTC))
    names = sorted(p.name for p in (tmp_path / "a").glob("*.csv"))
    assert "rls_estimates.csv" in names and "identifiability.csv" in names
    for name in names:
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name


def test_better_from_is_the_period_from_which_a_model_stays_better():
    Deltas = [0.01, 0.02, 0.05, 0.1]
    assert better_from(Deltas, np.array([3, 3, 1, 1]), np.full(4, 2)) == 0.05
    assert better_from(Deltas, np.array([1, 3, 1, 1]), np.full(4, 2)) == 0.05  # not from 0.01
    assert better_from(Deltas, np.ones(4), np.full(4, 2)) == 0.01
    assert np.isnan(better_from(Deltas, np.array([1, 1, 1, 3]), np.full(4, 2)))


def test_exp6_reports_the_datasheet_inconsistencies():
    # tau_m = Jm Ra / (Ka Kb) = 25.7 ms against the printed 30 ms, and P_max with friction
    # (T_stall omega_nl / 4) against the friction-free printed value: the two found by
    # tests/test_paper_b_params.py from the Appendix
    result = experiment("exp6")
    table = result.tables["datasheet"].set_index("quantity")
    assert sorted(table.index[~table.consistent]) == ["P_max (friction)", "tau_m"]
    assert result.metrics["datasheet.tau_m.rel_dev"] == pytest.approx(-0.144, abs=0.001)
    row = result.comparison.set_index("quantity").loc["datasheet_consistent"]
    assert row.status == "deviation" and "-14.4%" in row.note
    # the other checks agree within the largest of their deviations: the efficiency's 0.95 %
    agree = table.loc[table.consistent, "rel_dev [-]"].abs()
    assert result.metrics["datasheet.consistent_max_dev"] == agree.max() == agree["eta_max"]
    assert "within 0.95%" in row.note
