"""Whole experiments: determinism, calibration, and the paper's numbers (reproduction tier)."""

from datetime import UTC, datetime
from fractions import Fraction

import numpy as np
import pytest
from conftest import experiment, fresh_run

from servo_cli.record import outputs
from servo_cli.sim.resolve import resolve
from servo_cli.spec.loading import load, spec_path

pytestmark = pytest.mark.reproduction

SHORT = ["t_final=2.5", "plots=[]"]
"""exp4 cut to 2.5 s without figures: two independent runs of it stay cheap."""


def _write(exp_id, out, overrides, **kw):
    result = fresh_run(load(spec_path(exp_id), overrides, **kw))  # not the session's cache
    outputs.write(result, out, datetime.now(UTC))
    return result


def test_same_spec_and_seed_give_byte_identical_csv_files(tmp_path):
    # exp4 has tachogenerator noise and an encoder: everything random comes from the seed
    for i in (1, 2):
        _write("exp4", tmp_path / str(i), SHORT)
    names = sorted(p.name for p in (tmp_path / "1").glob("*.csv"))
    assert names == ["comparison.csv", "metrics.csv", "trajectories.csv"]
    for name in names:
        assert (tmp_path / "1" / name).read_bytes() == (tmp_path / "2" / name).read_bytes(), name


def test_another_seed_changes_the_noise(tmp_path):
    _write("exp4", tmp_path / "a", SHORT)
    _write("exp4", tmp_path / "b", SHORT, seed=99)
    a = (tmp_path / "a" / "trajectories.csv").read_bytes()
    assert a != (tmp_path / "b" / "trajectories.csv").read_bytes()


def test_exp3_calibration_reproduces_the_spec_value_and_the_paper():
    result = experiment("exp3")
    spec_value = result.spec.rig.dead_zone
    # the dead zone in the spec is the calibration's result rounded to 3 significant digits
    assert result.metrics["readings.at_T.dead_zone"] == pytest.approx(spec_value, abs=5e-5)
    assert "dead_zone" in result.spec.rig.calibrated
    # the rig's encoder reads the true -1.31 % of the spec's rig to within one increment
    # (0.09 % of x1f), always below it (it counts whole increments)
    assert -1.31 - 0.09 < result.metrics["nl_t162.rel_err_T"] < -1.31
    # t1 = 1.60 s is too short on the rig (Sec. 3.3): the angle falls short at both horizons
    assert result.metrics["nl_t160.rel_err_T"] < result.metrics["nl_t162.rel_err_T"] < 0
    # the search moves the switch later, onto the grid, and brings the error within 0.5 %
    t1 = result.metrics["search.nl_t162.t1"]
    assert 1.62 < t1 <= 1.65 and round(t1 / 0.01) * 0.01 == pytest.approx(t1)
    assert abs(result.metrics["search.nl_t162.rel_err_T"]) < 0.5
    assert set(result.tables["errors"]["pair"]) == {
        "sim_lin_t162 - lin_t162",
        "sim_nl_t162 - nl_t162",
    }


def test_exp4_optimal_beats_suboptimal_as_the_paper_says():
    result = experiment("exp4")
    m = result.metrics
    # the control time of the schedule is its horizon, typed in from the paper: not a result
    status = result.comparison.set_index("quantity").status
    assert status["control_time_optimal"] == "by_construction"
    assert m["optimal.settled"] == 1.0
    assert m["optimal.steady_err"] < m["suboptimal.steady_err"]


def test_exp3_reports_both_readings_each_calibrated_then_predicted():
    result = experiment("exp3")
    table = result.tables["readings"]
    true = table[table["encoder [counts/rev]"] == 0]
    assert sorted(zip(true.reading, true.role, strict=True)) == [
        ("at_T", "calibrated"),
        ("at_T", "predicted"),
        ("at_rest", "calibrated"),
        ("at_rest", "predicted"),
    ]
    m = result.metrics
    # on the true angle each reading's own calibration hits -1.31 % (the root to 1e-9)
    for reading in ("at_T", "at_rest"):
        assert m[f"readings.{reading}.nl_t162"] == pytest.approx(-1.31, abs=1e-6)
    # reading A's calibration is the spec's dead zone (rounded to 3 digits)
    assert m["readings.at_T.dead_zone"] == pytest.approx(result.spec.rig.dead_zone, abs=5e-5)
    # reading B needs a larger dead zone and predicts -2.91 % within 0.4 points, reading A not
    assert m["readings.at_rest.dead_zone"] > m["readings.at_T.dead_zone"]
    assert (
        abs(m["readings.at_rest.lin_t162"] + 2.91) < 0.4 < abs(m["readings.at_T.lin_t162"] + 2.91)
    )
    status = result.comparison.set_index("quantity").status
    assert status["rel_err_nl"] == status["rel_err_nl_at_rest"] == "calibrated"
    assert status["rel_err_lin"] == status["rel_err_lin_at_rest"] == "deviation"
    for quantity in ("rel_err_lin_quadrature", "rel_err_lin_at_rest_quadrature"):
        assert status[quantity] == "deviation"


def _true_errors(spec, dead_zone, run, reading):
    """The relative angle error [%] of ``run`` on the rig with ``dead_zone`` and no encoder."""
    from servo_cli.papers.gorczyca.analyses.rig import ideal_sensors, rel_errors, with_rig

    run_spec = next(r for r in spec.runs if r.name == run)
    return rel_errors([(with_rig(ideal_sensors(spec), dead_zone=dead_zone), run_spec, reading)])[0]


def test_exp3_true_angle_predictions_are_the_true_angle_of_the_calibrated_rig():
    # one sensor per reading: the comparison's predictions are the true angle of a run on the
    # rig calibrated on the true angle, recomputed here on a rig without an encoder (the old
    # analysis read the prediction through the 2000-count encoder: -2.62 % for a true -2.551 %)
    result = experiment("exp3")
    m = result.metrics
    for reading in ("at_T", "at_rest"):
        dz = m[f"readings.{reading}.dead_zone"]
        assert m[f"readings.{reading}.lin_t162"] == pytest.approx(
            _true_errors(result.spec, dz, "lin_t162", reading), abs=1e-9
        )
    # reading A's rig at rest (exp4's time-optimal run): the calibrated run's other reading
    assert m["readings.at_T.nl_t162.at_rest"] == pytest.approx(
        _true_errors(result.spec, m["readings.at_T.dead_zone"], "nl_t162", "at_rest"), abs=1e-9
    )


def _levels_exact(counts, value):
    """The encoder levels [%] around ``value`` in exact arithmetic: with x1f = 10 pi / 9 and an
    increment 2 pi / counts, level k is 100 (k 2 pi / counts) / x1f - 100 = 180 k / counts - 100;
    returns the nearest level and its distance from ``value`` (a decimal string)."""
    p = Fraction(value)
    k = round((p + 100) * counts / 180)
    nearest = min(
        (Fraction(180 * j, counts) - 100 for j in (k - 1, k, k + 1)), key=lambda lv: abs(lv - p)
    )
    return nearest, abs(nearest - p)


def test_encoder_levels_and_what_prints_as_the_paper_match_exact_arithmetic():
    # every encoder from 100 to 20000 counts: the nearest level (reading_cell) and whether it
    # prints as the paper's value (prints_as), against exact rational arithmetic
    import math

    from servo_cli.papers.gorczyca.analyses.sensor_readings import prints_as, reading_cell

    x1f = 10 * math.pi / 9
    for n in range(100, 20001):
        for paper in ("-1.31", "-2.91"):
            level = reading_cell(x1f, 2 * math.pi / n, float(paper))[0]
            exact, distance = _levels_exact(n, paper)
            # a nearest level (two at a tie, 9000 counts: -1.30 and -1.32 %)
            assert abs(level - float(paper)) == pytest.approx(float(distance), abs=1e-9)
            assert float(exact) == pytest.approx(level, abs=1e-9) or distance > Fraction(1, 200)
            # prints as the paper's value: the exact level rounds half-even to it at 0.01 %
            # (round on a Fraction is exact and half-even; -1.315 rounds to -1.32)
            assert prints_as(level, float(paper), 0.01) == (round(exact, 2) == Fraction(paper)), n


def test_exp3_encoder_levels_and_readability_match_exact_arithmetic():
    result = experiment("exp3")
    m = result.metrics
    counts = result.spec.analyses[0].encoder_counts
    assert len(counts) == 12
    both = []
    for n in counts:
        # the quantisation step of every prediction: 100 q / x1f = 180 / N % (closed form)
        assert m[f"encoder.{n}.step"] == pytest.approx(180.0 / n, rel=1e-12)
        readable = []
        for run, paper in (("nl_t162", "-1.31"), ("lin_t162", "-2.91")):
            level, _ = _levels_exact(n, paper)
            assert m[f"encoder.{n}.level.{run}"] == pytest.approx(float(level), abs=1e-9)
            # readable: the exact level rounds half-even to the paper's value at 0.01 %; 8000
            # counts' -1.315 % rounds to -1.32 % (half-up too)
            readable.append(round(level, 2) == Fraction(paper))
            assert m[f"encoder.{n}.readable.{run}"] == float(readable[-1]), (n, run)
        if all(readable):
            both.append(n)
    # the reading of the 2000-count encoder: levels -1.36 / -1.27 and -2.98 / -2.89 %
    assert m["encoder.2000.level.nl_t162"] == pytest.approx(-1.27)
    assert m["encoder.2000.level.lin_t162"] == pytest.approx(-2.89)
    assert m["encoder.8000.readable.nl_t162"] == 0.0  # -1.315 %: a tie, rounded to -1.32 %
    assert both == [10000, 20000]
    assert m["encoder.both_readable"] == len(both) and m["encoder.coarsest_both"] == both[0]


def test_exp3_each_encoder_calibrates_and_predicts_on_its_own_levels():
    # calibrated on the encoder's reading: the calibrated run reads the level nearest -1.31 %
    # (on 2000 counts -1.27 %, where the true-angle fit reads -1.36 %); the dead-zone interval
    # is the level's cell, whose edges put the true error on that level and the next; the
    # prediction is the floor-quantised true angle (Rig.measure), recomputed here without encoder
    import math

    result = experiment("exp3")
    m, spec = result.metrics, result.spec
    x1f = spec.param("x1f")
    for n in (500, 2000, 8000):
        q = 2 * math.pi / n
        step = 100 * q / x1f
        for reading in ("at_T", "at_rest"):
            head = f"encoder.{n}.{reading}"
            level = m[f"encoder.{n}.level.nl_t162"]
            assert m[f"{head}.nl_t162"] == pytest.approx(level, abs=1e-9)
            lo, mid, hi = (m[f"{head}.dead_zone{end}"] for end in (".lo", "", ".hi"))
            assert lo < mid < hi
            true_edges = [_true_errors(spec, dz, "nl_t162", reading) for dz in (hi, mid, lo)]
            assert true_edges == pytest.approx([level, level + step / 2, level + step], abs=1e-6)
            true = _true_errors(spec, mid, "lin_t162", reading)
            read = 100 * (math.floor(x1f * (1 + true / 100) / q) * q - x1f) / x1f
            assert m[f"{head}.lin_t162"] == pytest.approx(read, abs=1e-9)
            assert m[f"{head}.lin_t162.lo"] <= m[f"{head}.lin_t162"] <= m[f"{head}.lin_t162.hi"]
    # no listed encoder predicts -2.91 % in reading B anywhere in its calibrated interval
    assert m["encoder.at_rest.lin_t162.lowest"] > -2.91 + 0.1


def test_exp3_braking_bound_is_eq16_with_friction_opposing_the_backward_motion():
    # the arithmetic of rel_err_lin's reason (issue 19, item 4): from v >= 0, u = -1 for
    # tau = 2.34 - 2.27 s lowers the angle at most as much as from rest; moving backwards the
    # friction of Eq. (16) opposes the motion, so the deceleration is c (1 + g(0-)) with
    # g(0-) = a2- + a8- < 0 (Eq. 6 at 0-: the exponentials are 1): 0.0068 rad, not the 0.008
    # of c (1 - g(0-)) the old text printed
    from scipy.integrate import solve_ivp

    from servo_cli.papers.gorczyca.params import A_MINUS
    from servo_cli.papers.gorczyca.plants import nonlinear_model

    result = experiment("exp3")
    m = result.metrics
    p = result.spec.param_values()
    g_0m = A_MINUS[1] + A_MINUS[7]
    assert m["braking.g_0m"] == pytest.approx(g_0m, abs=1e-12) and g_0m < 0
    tau = 2.34 - 2.27
    assert m["braking.tau"] == pytest.approx(tau, abs=1e-12)
    assert m["braking.decel"] == pytest.approx(p["c"] * (1 + g_0m), rel=1e-12)
    assert m["braking.drop_closed_form"] == pytest.approx(0.5 * p["c"] * (1 + g_0m) * tau**2)
    assert m["braking.drop_closed_form"] == pytest.approx(0.0068, abs=5e-5)
    nl = nonlinear_model(p)

    def drop_from(v0):
        sol = solve_ivp(
            lambda t, z: nl.rhs(z[None, :], -1.0)[0],
            (0.0, tau),
            [0.0, v0],
            method="LSODA",
            rtol=1e-11,
            atol=1e-13,
        )
        return -sol.y[0, -1]

    # the simulated bound is Eq. (16) from rest (an independent integrator) ...
    assert m["braking.drop"] == pytest.approx(drop_from(0.0), abs=1e-7)
    # ... the most of any v0 >= 0, within the arctan band's 2 % of the closed form, and well
    # below the value with the friction's sign flipped
    assert all(drop_from(v0) < m["braking.drop"] for v0 in (0.01, 0.1))
    assert m["braking.drop_closed_form"] < m["braking.drop"] < 1.02 * m["braking.drop_closed_form"]
    assert m["braking.drop"] < 0.5 * p["c"] * (1 - g_0m) * tau**2 * 0.95
    assert m["braking.drop_pct"] == pytest.approx(100 * m["braking.drop"] / p["x1f"])
    # the velocities the reason quotes are the true states, not the noisy tachogenerator
    for run, T in (("nl_t162", 2.27), ("lin_t162", 2.34)):
        x = result.trajectories[run].x[0, round(T / 0.01)]
        assert m[f"braking.x2_true.{run}"] == x[1]
        assert abs(m[f"braking.x2_true.{run}"] - m[f"{run}.x2_T"]) > 1e-3  # the tach's is noisy
    # needed from the rig the row describes, calibrated on -1.31 % (issue 29): there the
    # earlier run's true angle at 2.27 s is x1f (1 - 0.0131) (readings.at_T.nl_t162), so
    # -2.91 % needs 1.60 % of x1f = 0.05585 rad; the spec's rounded dead zone 0.0229 gave 0.0557
    assert m["readings.at_T.nl_t162"] == pytest.approx(-1.31, abs=1e-9)
    assert m["braking.needed"] == pytest.approx(p["x1f"] * 0.016, rel=1e-12)
    assert m["braking.needed"] == pytest.approx(0.05585, abs=5e-6)
    v = result.trajectories["lin_t162"].x[0, :, 1]
    k = int(m["braking.t_stop"] / 0.01)
    assert v[k] > 0 >= v[k + 1] and 2.27 < m["braking.t_stop"] < 2.34


def test_the_calibration_analysis_recomputes_the_spec_constant_in_either_reading():
    # the analysis kind a user's spec can name: the same fit as exp3's readings, one at a time
    from servo_cli.kinds.context import Output
    from servo_cli.record import runner
    from servo_cli.spec.loading import read, validate

    data = read(spec_path("exp3"))
    data["reported"], data["plots"] = {}, []
    data["analyses"] = [
        {
            "kind": "calibration",
            "param": "dead_zone",
            "run": "nl_t162",
            "target": -1.31,
            "bracket": [0.0, 0.1],
            "reading": reading,
        }
        for reading in ("at_T", "at_rest")
    ]
    spec = validate(data, "exp3 with calibrations")
    result = Output()
    runner.analyse(spec, resolve(spec), result)
    readings = experiment("exp3").metrics
    # the spec's 0.0229 is reading A's fit rounded to 3 digits; reading B needs more (0.0274)
    assert result.metrics["calibration.dead_zone"] == pytest.approx(spec.rig.dead_zone, abs=5e-5)
    assert result.metrics["calibration.dead_zone.at_rest"] == pytest.approx(
        readings["readings.at_rest.dead_zone"], rel=1e-12
    )


def test_exp1_quotes_the_inverse_and_the_rounded_coefficients_from_the_closed_form():
    from servo_cli.papers.gorczyca.phase_plane import linear_time_optimal

    result = experiment("exp1")
    m, spec = result.metrics, result.spec
    # the inverse is asked for the paper's own (t1, T) of rows t1 and T
    inverse = next(a for a in spec.analyses if a.kind == "time_optimal_inverse")
    assert (inverse.t1, inverse.T) == (spec.reported["t1"].paper, spec.reported["T"].paper)
    x1f = spec.param("x1f")
    forward = linear_time_optimal(m["inverse.a"], m["inverse.b"], x1f)
    assert [forward.t1, forward.T] == pytest.approx([inverse.t1, inverse.T], abs=1e-9)
    assert m["inverse.Ts"] == pytest.approx(-1 / m["inverse.a"], rel=1e-15)
    assert m["inverse.v_inf"] == pytest.approx(-m["inverse.b"] / m["inverse.a"], rel=1e-15)
    # Sec. 2.1 prints a = -0.7692, b = 2.954: the closed form on those, 8e-5 s below linear.T
    rounded = linear_time_optimal(-0.7692, 2.954, x1f)
    assert m["printed_ab.T"] == rounded.T and m["printed_ab.t1"] == rounded.t1
    assert 0 < m["linear.T"] - m["printed_ab.T"] < 1e-4


def test_exp4_band_metrics_are_the_runs_and_the_models_own():
    result = experiment("exp4")
    m, x1f = result.metrics, result.spec.param("x1f")
    M = next(r for r in result.spec.runs if r.name == "suboptimal").controller.M
    assert m["band.M_rel"] == pytest.approx(100 * M / x1f, rel=1e-15)
    for name in ("suboptimal", "suboptimal_prop"):
        tr = result.trajectories[name]
        k = int(np.flatnonzero(np.abs(tr.y[0, :, 0] - x1f) < M)[0])
        assert abs(tr.y[0, k - 1, 0] - x1f) >= M  # the sample before is outside the band
        # the true speed at entry, not the tachogenerator's reading (issue 29: 0.8968 and
        # 0.8979 rad/s read, 0.89890 rad/s true for both, trajectories.csv)
        assert m[f"band.{name}.x2_entry"] == tr.x[0, k, 1] != tr.y[0, k, 1]
        assert m[f"band.{name}.x2_entry"] == pytest.approx(0.89890, abs=5e-6)
        assert m[f"band.{name}.u_cmd_final"] == abs(tr.u_cmd[0, -1])
        assert m[f"band.{name}.u_final"] == abs(tr.u[0, -1])
    # the other reading holds a command beyond the dead zone whose applied part exceeds u_off:
    # the control time of Sec. 3.4 never comes (control_time_suboptimal's reason)
    dz, u_off = result.spec.rig.dead_zone, result.spec.metrics["u_off"]
    assert m["band.suboptimal_prop.u_final"] == pytest.approx(
        m["band.suboptimal_prop.u_cmd_final"] - dz, abs=1e-12
    )
    assert m["band.suboptimal_prop.u_final"] > u_off and np.isnan(m["suboptimal_prop.control_time"])
    # the curve enters the band below the speed the sampled run has on its first sample inside
    assert m["band.x2_curve"] < m["band.suboptimal.x2_entry"]


@pytest.mark.parametrize("runs", [["optimal"], ["suboptimal", "sub_wide"]])
def test_the_band_refuses_runs_without_one_suboptimal_bound(runs):
    # a bang-bang run has no band; two runs with different M have no one band
    from servo_cli.errors import SpecError
    from servo_cli.kinds.context import Output
    from servo_cli.record import runner
    from servo_cli.spec.loading import read, validate

    data = read(spec_path("exp4"))
    data["reported"], data["plots"] = {}, []
    data["runs"].append(
        {
            "name": "sub_wide",
            "label": "M = 0.2 rad",
            "plant": "rig",
            "controller": {"kind": "switching_curve", "M": 0.2},
        }
    )
    data["analyses"] = [{"kind": "suboptimal_band", "runs": runs}]
    with pytest.raises(SpecError, match=r"must be switching_curve runs with one M"):
        spec = validate(data, "exp4 with a band of other runs")
        runner.analyse(spec, resolve(spec), Output())
