"""Whole experiments: determinism, calibration, and the paper's numbers (reproduction tier)."""

from datetime import UTC, datetime

import numpy as np
import pytest
from conftest import experiment, fresh_run

from servo_cli import report
from servo_cli.loading import load, spec_path

pytestmark = pytest.mark.reproduction

SHORT = ["t_final=2.5", "plots=[]"]
"""exp4 cut to 2.5 s without figures: two independent runs of it stay cheap."""


def _write(exp_id, out, overrides, **kw):
    result = fresh_run(load(spec_path(exp_id), overrides, **kw))  # not the session's cache
    report.write(result, out, datetime.now(UTC))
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
    # the encoder reads the calibrated -1.31 % to within one increment (0.09 % of x1f)
    assert result.metrics["nl_t162.rel_err_T"] == pytest.approx(-1.31, abs=0.09)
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
    assert sorted(zip(table.reading, table.role, strict=True)) == [
        ("at_T", "calibrated"), ("at_T", "predicted"),
        ("at_rest", "calibrated"), ("at_rest", "predicted"),
    ]  # fmt: skip
    m = result.metrics
    # each reading's own calibration hits -1.31 % to within one encoder increment (0.09 %)
    for reading in ("at_T", "at_rest"):
        assert m[f"readings.{reading}.nl_t162"] == pytest.approx(-1.31, abs=0.09)
    # reading A's calibration is the spec's dead zone (rounded to 3 digits)
    assert m["readings.at_T.dead_zone"] == pytest.approx(result.spec.rig.dead_zone, abs=5e-5)
    # reading B needs a larger dead zone and predicts -2.91 % within 0.3 points, reading A not
    assert m["readings.at_rest.dead_zone"] > m["readings.at_T.dead_zone"]
    assert (
        abs(m["readings.at_rest.lin_t162"] + 2.91) < 0.3 < abs(m["readings.at_T.lin_t162"] + 2.91)
    )
    status = result.comparison.set_index("quantity").status
    assert status["rel_err_nl"] == status["rel_err_nl_at_rest"] == "calibrated"
    assert status["rel_err_lin"] == status["rel_err_lin_at_rest"] == "deviation"


def test_the_calibration_analysis_recomputes_the_spec_constant_in_either_reading():
    # the analysis kind a user's spec can name: the same fit as exp3's readings, one at a time
    from servo_cli import runner
    from servo_cli.context import Output
    from servo_cli.loading import read, validate

    data = read(spec_path("exp3"))
    data["reported"], data["plots"] = {}, []
    data["analyses"] = [
        {"kind": "calibration", "param": "dead_zone", "run": "nl_t162", "target": -1.31,
         "bracket": [0.0, 0.1], "reading": reading}
        for reading in ("at_T", "at_rest")
    ]  # fmt: skip
    spec = validate(data, "exp3 with calibrations")
    result = Output()
    runner.analyse(spec, result)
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
        assert m[f"band.{name}.x2_entry"] == tr.y[0, k, 1]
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
    from servo_cli import runner
    from servo_cli.context import Output
    from servo_cli.errors import SpecError
    from servo_cli.loading import read, validate

    data = read(spec_path("exp4"))
    data["reported"], data["plots"] = {}, []
    data["runs"].append({"name": "sub_wide", "label": "M = 0.2 rad", "plant": "rig",
                         "controller": {"kind": "switching_curve", "M": 0.2}})  # fmt: skip
    data["analyses"] = [{"kind": "suboptimal_band", "runs": runs}]
    with pytest.raises(SpecError, match=r"must be switching_curve runs with one M"):
        runner.analyse(validate(data, "exp4 with a band of other runs"), Output())
