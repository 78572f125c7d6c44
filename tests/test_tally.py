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
