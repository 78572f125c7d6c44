"""Whole experiments: determinism, calibration, and the paper's numbers (reproduction tier)."""

from datetime import UTC, datetime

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
