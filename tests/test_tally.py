"""The verdict paragraph counts the rows it is given (servo_cli.report.tally.Group.verdict)."""

from servo_cli.report.tally import Group, Row


def _row(quantity, status, unit="s", reproduced="1", reading_of=None, experiment="e1"):
    return Row(experiment, quantity, unit, "1", reproduced, "", status, "", "", reading_of)


def test_values_and_their_further_readings_are_counted_once():
    rows = [
        _row("T", "deviation"),
        _row("T_reg", "deviation", reading_of="T"),
        _row("T_quad", "reproduced", reading_of="T"),  # a reading's status is not counted
        _row("t1", "reproduced"),
        _row("x", "calibrated", experiment="e2"),
        _row("y", "deviation", experiment="e2", reading_of="x"),
    ]
    text = Group("A", "Paper A", ["e1", "e2"], rows).verdict()
    assert text.startswith(
        "Of the 3 values paper A reports in 2 experiments (2 of them also read another way, in 3 "
        "further rows): 1 reproduced within their tolerance, 1 fitted (calibrated), 0 by "
        "construction; 1 deviates,"
    )
    assert text.endswith("0 fail.")  # no claim: no sentence on claims


def test_claims_are_named_as_claims():
    only = [_row("a", "reproduced", "claim", "holds"), _row("b", "deviation", "claim", "0")]
    text = Group("B", "Paper B", ["e1"], only).verdict()
    assert text.startswith("Of the 2 claims in words paper B makes in 1 experiment: 1 reproduced")
    assert text.endswith("A claim is reproduced when it holds on the simulated rig.")
    mixed = [*only, _row("T", "reproduced")]
    text = Group("B", "Paper B", ["e1"], mixed).verdict()
    assert "Of the 3 values paper B reports" in text
    assert text.endswith("Of its 2 claims in words, 1 holds on the simulated rig.")


def test_an_empty_group_says_so():
    assert Group("A", "Paper A").verdict() == "Paper A: nothing has been run yet."


def test_derived_values_and_checks_of_printed_data_are_listed_apart_not_counted():
    # exp5's ratio 1.0703 is 13341.2 / 12465.24, not printed; paper B's eq26_as_printed and
    # datasheet_consistent check its printed data: the paper reports neither
    rows = [
        _row("S_lq", "deviation"),
        Row("e1", "ratio", "-", "1.0703", "1.03", "", "deviation", "", "", None, "derived"),
        Row("e1", "eq26", "claim", "holds", "0", "", "deviation", "", "", None, "check"),
        Row("e1", "sheet", "claim", "holds", "0", "", "deviation", "", "", None, "check"),
    ]
    group = Group("A", "Paper A", ["e1"], rows)
    assert [r.quantity for r in group.values] == ["S_lq"]
    assert group.counts["deviation"] == 1 and group.readings == 0
    text = group.verdict()
    assert text.startswith("Of the 1 value paper A reports in 1 experiment: 0 reproduced")
    assert text.endswith(
        "Not counted above: 1 value derived from the printed ones, not printed itself: e1 ratio "
        "(deviation). Not counted above: 2 checks of the paper's printed data, not claims of the "
        "paper: e1 eq26 (deviation), e1 sheet (deviation)."
    )
