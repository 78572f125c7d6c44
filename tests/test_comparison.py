"""Metrics on hand-made trajectories, and the comparison's three statuses."""

import math

import numpy as np
import pytest
from pydantic import ValidationError

from servo_cli.errors import SpecError
from servo_cli.papers.gorczyca.metrics import first_time_from_which, rest_to_rest_metrics
from servo_cli.record.comparison import COMPARISON_COLUMNS, compare
from servo_cli.spec.placeholders import fill
from servo_cli.spec.reported import Reported


def _traj():
    t = np.arange(0, 501) * 0.01
    x1f = 2.0
    y1 = np.where(t < 3.0, x1f * t / 3.0, x1f * 0.99)  # ramp, then rest 1 % short
    y2 = np.where(t < 3.0, x1f / 3.0, 0.0)
    u = np.where(t < 2.5, 1.0, np.where(t < 3.2, 0.005, 0.0))
    return t, np.column_stack((y1, y2)), u, x1f


def test_run_metrics_follow_their_definitions():
    t, y, u, x1f = _traj()
    m = rest_to_rest_metrics(t, y, u, x1f, 0.0, u_off=0.01, band_x1=0.05, band_x2=0.05, T=2.4)
    assert m["steady_err"] == pytest.approx(1.0)
    assert m["settled"] == 1.0
    assert m["control_time"] == pytest.approx(2.5)  # |u| <= 0.01 from 2.5 s on
    assert m["arrival_time"] == pytest.approx(3.0)
    assert m["x1_T"] == pytest.approx(x1f * 2.4 / 3.0)
    assert m["rel_err_T"] == pytest.approx(100 * (2.4 / 3.0 - 1.0))


def test_run_metrics_at_the_edges_of_their_bands():
    # samples 0.5 s apart from t = 5 s (a grid not from zero): the tail is the last 10 % of the
    # span, t >= 9.5 s; arrival is the first sample inside both bands (edges included) around
    # x1f = 2, x2f = 0.5; u is off (|u| <= 0.25, edge included) from t = 8 s
    t = 5.0 + 0.5 * np.arange(11)
    x1 = np.array([0.0, 0.5, 1.0, 1.5, 1.75, 2.5, 2.5, 2.5, 2.5, 2.5, 2.25])
    u = np.array([1.0, 1.0, 1.0, 1.0, -1.0, -1.0, 0.25, -0.25, 0.25, 0.0, 0.0])
    kick = np.array([0.0, 1.0, 1.0, 1.0, 0.625, 0.0, 0.0, 0.0, 1.0, 0.25, 0.0])
    m = rest_to_rest_metrics(
        t, np.column_stack((x1, kick)), u, 2.0, 0.5, u_off=0.25, band_x1=0.25, band_x2=0.125, T=2.0
    )
    assert m["arrival_time"] == 7.0  # |x1 - 2| = 0.25 and |x2 - 0.5| = 0.125 at t = 7 s
    assert m["control_time"] == 8.0
    assert m["settled"] == 0.0  # |x2| = 0.25 at t = 9.5 s, in the tail
    assert (m["x1_final"], m["steady_err"], m["rel_err_rest"]) == (2.25, 12.5, 12.5)
    # T = 2 s is 4 samples in: y[4]
    assert (m["x1_T"], m["x2_T"], m["rel_err_T"]) == (1.75, 0.625, -12.5)
    # the tail settled on the band's edge, a kick just before it (t = 9 s)
    edge = np.array([0.0, 1.0, 1.0, 1.0, 0.625, 0.0, 0.0, 0.0, 0.25, 0.125, -0.125])
    m = rest_to_rest_metrics(
        t, np.column_stack((x1, edge)), u, 2.0, 0.5, u_off=0.25, band_x1=0.25, band_x2=0.125
    )
    assert m["settled"] == 1.0 and "x1_T" not in m


def test_control_that_never_dies_out_has_no_control_time():
    t = np.arange(5.0)
    assert math.isnan(first_time_from_which(t, np.array([True, False, True, True, False])))
    assert first_time_from_which(t, np.array([True] * 5)) == 0.0


def _rep(**kw):
    base = dict(paper=2.0, unit="s", source="test", metric="m", tolerance=0.1)
    return Reported(**(base | kw))


def test_compare_statuses():
    reported = {
        "inside": _rep(),
        "outside_with_reason": _rep(reason="explained", expected=(2.4, 2.6)),
        "outside": _rep(),
        "relative": _rep(tolerance=0.01, relative=True, metric="r"),
        "calibrated": _rep(calibrated="rig.dead_zone fitted to it", metric="r"),
        "by_construction": _rep(by_construction="an input", metric="r"),
    }
    metrics = {"m": 2.05, "r": 2.03}
    metrics_out = {"m": 2.5, "r": 2.03}
    rows = compare(metrics, {k: reported[k] for k in ("inside", "relative")})
    assert list(rows.columns) == COMPARISON_COLUMNS
    assert rows.status.tolist() == ["reproduced", "fail"]  # 1.5 % > 1 %, no reason
    rows = compare(metrics_out, reported).set_index("quantity")
    assert rows.loc["outside_with_reason", "status"] == "deviation"
    assert rows.loc["outside_with_reason", "note"] == "explained"
    assert rows.loc["outside_with_reason", ["expected_lo", "expected_hi"]].tolist() == [2.4, 2.6]
    assert rows.loc["outside", "status"] == "fail"
    assert rows.loc["calibrated", "status"] == "calibrated"
    assert rows.loc["by_construction", "status"] == "by_construction"
    assert rows.loc["outside", "abs_dev"] == pytest.approx(0.5)
    assert rows.loc["outside", "rel_dev"] == pytest.approx(0.25)
    assert rows.loc["relative", "tolerance"] == 0.01 and rows.loc["relative", "relative"]


def test_a_relative_deviation_is_positive_where_the_reproduction_is_larger_and_none_for_claims():
    # (reproduced - paper) / |paper|: exp3's -2.91 % read as -2.62 % is 10 % larger, not -10 %
    reported = {
        "negative": Reported(paper=-2.91, unit="%", source="s", metric="n", tolerance=1.0),
        "claim": Reported(paper=1, unit="claim", source="s", metric="c", tolerance=0),
    }
    rows = compare({"n": -2.62, "c": 1.0}, reported).set_index("quantity")
    assert rows.loc["negative", "rel_dev"] == pytest.approx((-2.62 + 2.91) / 2.91)
    assert math.isnan(rows.loc["claim", "rel_dev"])


def test_a_calibrated_or_constructed_number_that_misses_fails():
    reported = {"c": _rep(calibrated="fitted"), "b": _rep(by_construction="an input")}
    rows = compare({"m": 2.5}, reported).set_index("quantity")
    assert rows.status.tolist() == ["fail", "fail"]
    assert "construction is broken" in rows.loc["c", "note"]


def test_a_deviation_is_held_to_the_band_its_reason_explains():
    rep = _rep(reason="T is {m:.3f} s", expected=(2.4, 2.6), evidence={"e": (0.0, 1.0)})
    assert compare({"m": 2.5, "e": 0.5}, {"q": rep}).status[0] == "deviation"
    # the value leaves its band: the reason no longer describes it
    row = compare({"m": 2.7, "e": 0.5}, {"q": rep}).iloc[0]
    assert row.status == "fail" and "value 2.7 left [2.4, 2.6]" in row.note
    # an evidence metric leaves its band
    row = compare({"m": 2.5, "e": 1.5}, {"q": rep}).iloc[0]
    assert row.status == "fail" and "e = 1.5 left [0, 1]" in row.note
    # back inside the paper's tolerance but outside the band: stale reason, fail as well
    assert compare({"m": 2.05, "e": 0.5}, {"q": rep}).status[0] == "fail"


def test_a_reason_without_its_band_or_with_two_ways_is_refused():
    with pytest.raises(ValidationError, match="a reason needs expected"):
        _rep(reason="explained")
    with pytest.raises(ValidationError, match="give one of"):
        _rep(reason="explained", expected=(0, 1), calibrated="fitted")
    with pytest.raises(ValidationError, match="empty"):
        _rep(reason="explained", expected=(1, 0))
    with pytest.raises(ValidationError, match="format spec"):
        _rep(note="{m:100000000}")
    with pytest.raises(ValidationError, match="unbalanced"):
        _rep(note="{m")


def test_an_unknown_metric_or_placeholder_is_a_spec_error_naming_the_nearest():
    with pytest.raises(SpecError, match=r"reported.q: no metric 'nosuch'"):
        compare({"m": 2.0}, {"q": _rep(note="{nosuch}")})
    with pytest.raises(SpecError, match=r"no metric 'fast.rel_error_T' \(nearest: fast.rel_err_T"):
        compare({"fast.rel_err_T": 2.0}, {"q": _rep(metric="fast.rel_error_T")})
    with pytest.raises(SpecError, match=r"no metric 'e'"):
        compare({"m": 2.0}, {"q": _rep(reason="x", expected=(0, 3), evidence={"e": (0, 1)})})


def test_fill_puts_measured_numbers_into_notes():
    metrics = {"mv.rms": 0.0123456, "pp.rms": 2.0, "sensitivity.a7+.T": 8.996}
    text = "MV {mv.rms:.3g} rad,\n  PP {pp.rms} rad, dT/da7+ = {sensitivity.a7+.T:.2f}"
    assert fill(text, metrics) == "MV 0.0123 rad, PP 2 rad, dT/da7+ = 9.00"
    with pytest.raises(KeyError):
        fill("{nosuch}", metrics)


@pytest.mark.parametrize(
    ("t", "effect", "code"),
    [
        (-3.0, 0.10, 1.0),  # better by more than z standard errors and by the margin: holds
        (-2.0, 0.05, 1.0),  # both thresholds are inclusive
        (-3.0, 0.01, 0.5),  # the claimed way, short of the margin
        (1.9, 0.30, 0.0),  # |t| < z: no difference at this sample size, whatever the effect
        (math.nan, 0.2, 0.0),  # no spread at all: no test
        (3.0, -0.10, -1.0),  # the other way by both thresholds: the opposite
        (3.0, -0.01, -0.5),  # the other way, short of the margin
    ],
)
def test_a_verdict_follows_from_its_statistics(t, effect, code):
    from servo_cli.spec.placeholders import VERDICTS, fill, verdict

    assert verdict(t, effect, 2.0, 0.05) == code
    assert fill("the claim {v:verdict}", {"v": code}) == f"the claim {VERDICTS[code]}"


def test_a_code_that_is_no_verdict_is_named_as_such():
    assert fill("the claim {v:verdict}", {"v": 0.25}) == "the claim (no verdict 0.25)"


def test_no_shipped_claim_states_its_verdict_in_words_of_its_own():
    # a claim of exp9 (paired_claims) has its verdict from the code's statistics, through a
    # {...verdict:verdict} placeholder; no spec writes a verdict word by hand
    import re

    from servo_cli.defaults import spec_files
    from servo_cli.spec.loading import load
    from servo_cli.spec.placeholders import PLACEHOLDER, VERDICTS

    words = re.compile(
        "|".join(
            [
                *map(re.escape, VERDICTS.values()),
                "the opposite",
                "not by a margin",
                "no advantage",
                "does not hold",
            ]
        ),
        re.IGNORECASE,
    )
    checked = 0
    for path in spec_files():
        spec = load(path)
        for name, rep in spec.reported.items():
            if rep.unit != "claim":
                continue
            text = f"{rep.reason or ''} {rep.note or ''}"
            assert not words.search(PLACEHOLDER.sub("", text)), f"{spec.id}.{name}"
            if rep.metric.endswith(".holds") and rep.metric.split(".")[0] in (
                "less_sensitive_dev",
                "less_sensitive_steady",
                "more_rapid",
                "high_frequency",
            ):
                assert f"{rep.metric[: -len('holds')]}verdict:verdict" in text, name
                checked += 1
    assert checked == 8


def test_a_relative_tolerance_bounds_the_deviation_over_the_paper_value_and_an_absolute_one_not():
    # the rule of compare: |reproduced - paper| / |paper| <= tolerance where relative, else
    # |reproduced - paper| <= tolerance; rel_dev = (reproduced - paper) / |paper|, NaN at 0
    reported = {
        "rel": _rep(paper=100.0, tolerance=0.05, relative=True),  # 1 / 100 = 1 % <= 5 %
        "abs": _rep(paper=0.5, tolerance=0.06, metric="a"),  # 0.05 <= 0.06, though 10 % of 0.5
        "zero": _rep(paper=0.0, tolerance=0.1, metric="z"),  # no relative size at all
        "one": _rep(paper=1.0, tolerance=0.5, metric="o"),
    }
    rows = compare({"m": 101.0, "a": 0.55, "z": 0.05, "o": 1.25}, reported).set_index("quantity")
    assert rows.status.tolist() == ["reproduced"] * 4
    assert rows.loc["rel", "rel_dev"] == pytest.approx(0.01)
    assert rows.loc["one", "rel_dev"] == 0.25  # (1.25 - 1) / |1|
    assert math.isnan(rows.loc["zero", "rel_dev"])


def test_a_calibrated_note_is_how_then_the_filled_note_and_how_alone_without_one():
    reported = {
        "c": _rep(calibrated="rig.dead_zone fitted to it", note="T = {m:.2f} s", metric="m"),
        "b": _rep(by_construction="an input"),
    }
    rows = compare({"m": 2.0}, reported).set_index("quantity")
    assert rows.loc["c", "note"] == "rig.dead_zone fitted to it. T = 2.00 s"
    assert rows.loc["b", "note"] == "an input"


def test_a_value_that_leaves_its_band_is_named_before_the_evidence_that_left_its_own():
    rep = _rep(reason="explained", expected=(2.4, 2.6), evidence={"e": (0.0, 1.0)})
    row = compare({"m": 2.7, "e": 1.5}, {"q": rep}).iloc[0]
    band = "value 2.7 left [2.4, 2.6], the band the reason explains"
    assert row.note == f"{band}; e = 1.5 left [0, 1]"


def test_an_unknown_placeholder_in_a_reason_is_a_spec_error_too():
    with pytest.raises(SpecError, match=r"reported.q: no metric 'nosuch'"):
        compare({"m": 2.5}, {"q": _rep(reason="{nosuch}", expected=(2.4, 2.6))})


def test_no_reported_number_is_an_empty_table_with_the_columns():
    assert list(compare({"m": 1.0}, {}).columns) == COMPARISON_COLUMNS


def test_an_unknown_metric_is_named_with_at_most_three_neighbours_of_similarity_one_half():
    # difflib's ratio 2 M / T: 'rise_mean' against 'rise_max' is 2 * 7 / 17 = 0.82, against
    # 'rms' 2 * 2 / 12 = 0.33; 'abcdefgh' against 'abcdwxyz' is 2 * 4 / 16 = 0.5 exactly (listed
    # at the cutoff 0.5, not at difflib's default 0.6); a name with no neighbour gets none
    from servo_cli.spec.placeholders import unknown_metrics

    metrics = {f"rise_ma{c}": 1.0 for c in "xyzw"} | {"rms": 1.0, "abcdwxyz": 1.0}
    (one,) = unknown_metrics(["rise_mean"], metrics)
    assert one.startswith("'rise_mean' (nearest: ") and one.count("rise_ma") == 3
    assert unknown_metrics(["abcdefgh"], metrics) == ["'abcdefgh' (nearest: abcdwxyz)"]
    assert unknown_metrics(["qqqq"], metrics) == ["'qqqq'"]
    assert unknown_metrics(["rms"], metrics) == []


def test_the_relative_deviation_is_over_the_papers_value_by_hand():
    # The paper's value is the reference: rel_dev = (reproduced - paper) / |paper|, and a
    # relative tolerance bounds |reproduced - paper| / |paper|. By hand, tolerance 22 %:
    #   paper 4, reproduced 5: (5 - 4) / 4 = +25 %  > 22 %: outside (over |5| it would be 20 %)
    #   paper 5, reproduced 4: (4 - 5) / 5 = -20 %, 20 % <= 22 %: inside (over |4|: 25 %)
    #   paper -4, reproduced -5: (-5 + 4) / 4 = -25 %: outside
    reported = {
        "up": _rep(paper=4.0, tolerance=0.22, relative=True, metric="up"),
        "down": _rep(paper=5.0, tolerance=0.22, relative=True, metric="down"),
        "negative": _rep(paper=-4.0, tolerance=0.22, relative=True, metric="negative"),
    }
    rows = compare({"up": 5.0, "down": 4.0, "negative": -5.0}, reported).set_index("quantity")
    assert rows.rel_dev.to_dict() == {"up": 0.25, "down": -0.2, "negative": -0.25}
    assert rows.status.to_dict() == {"up": "fail", "down": "reproduced", "negative": "fail"}


def test_run_metrics_say_when_a_run_leaves_the_band_and_from_when_it_stays():
    # inside the band (x1f = 1, |y1 - 1| <= 0.1, y2 = 0) at samples 1, 3, 4: first entry 1 s,
    # out again at 2 s, in for good from 3 s (issue 29: exp1's regulator enters at 2.30 s,
    # leaves at 2.33 s, stays from 2.88 s)
    t = np.arange(5.0)
    y = np.column_stack((np.array([0.5, 1.05, 1.2, 0.95, 1.0]), np.zeros(5)))
    m = rest_to_rest_metrics(t, y, np.zeros(5), 1.0, 0.0, u_off=0.01, band_x1=0.1, band_x2=0.05)
    assert (m["arrival_time"], m["leave_time"], m["stay_time"]) == (1.0, 2.0, 3.0)
    y[2, 0] = 1.0  # never leaves once in: no leave time, stays from the first entry
    m = rest_to_rest_metrics(t, y, np.zeros(5), 1.0, 0.0, u_off=0.01, band_x1=0.1, band_x2=0.05)
    assert math.isnan(m["leave_time"]) and m["stay_time"] == m["arrival_time"] == 1.0
    y[4, 0] = 2.0  # ends outside: no stay time
    m = rest_to_rest_metrics(t, y, np.zeros(5), 1.0, 0.0, u_off=0.01, band_x1=0.1, band_x2=0.05)
    assert m["leave_time"] == 4.0 and math.isnan(m["stay_time"])
