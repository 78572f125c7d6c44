"""Notes and reasons say only what their numbers say: every number a placeholder (issue 19)."""

import pytest

from servo_cli.defaults import spec_files
from servo_cli.spec.loading import load
from servo_cli.spec.placeholders import fill, unplaced_numbers
from servo_cli.spec.schema import spec_values


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("see Eqs. (15)-(16), Sec. 3.3, Secs. 5 and 6, Fig. 4, Table 1, Eq. 28a, 2024 [7]", []),
        ("a = {params.a:.4f} 1/s, b in rad/s^2, in exp8 x1, b1_plus_b2 and a1", []),
        ("`1 - E = a1 + 2 a2` is exact", []),  # a formula's integers are its algebra
        ("`0.5 c (1 + g(0-)) dt^2`", ["0.5"]),  # a decimal in a formula is a typed value
        ("4 of 4 steps, T = 2.34 s, -0.7692 1/s, 1e-4 s", ["4", "4", "2.34", "-0.7692", "1e-4"]),
        # a value typed as a word: exp7 said "after {n} (nan: not at the end)" while n was 1002
        ("b1 + b2 after {n:.0f} (nan: not at the end), -inf", ["nan", "-inf"]),
        ("infinite bias, a NaNo, x_nan", []),
    ],
)
def test_a_typed_number_is_found_and_a_reference_is_not(text, expected):
    assert unplaced_numbers(text) == expected


def _typed(spec_id):
    spec = load(next(p for p in spec_files() if p.stem == spec_id))
    found = {}
    for name, rep in spec.reported.items():
        for field in ("note", "reason"):
            numbers = unplaced_numbers(getattr(rep, field) or "")
            if numbers:
                found[f"{name}.{field}"] = numbers
    return found


@pytest.mark.parametrize("spec_id", [p.stem for p in spec_files()])
def test_every_number_in_a_shipped_note_or_reason_is_a_placeholder(spec_id):
    assert _typed(spec_id) == {}


def test_a_rows_paper_value_is_a_placeholder():
    # a reason quotes the paper's number of its own or another row, not a typed copy of it
    spec = load(next(p for p in spec_files() if p.stem == "exp5"))
    values = spec_values(spec)
    text = "{spec.reported.S_lq.paper:.1f} and {spec.reported.S_opt.paper:.2f}"
    assert fill(text, values) == "13341.2 and 12465.24"
    for name, rep in spec.reported.items():
        assert values[f"spec.reported.{name}.paper"] == rep.paper


def test_an_unbalanced_brace_quotes_the_first_60_characters_of_the_text_on_one_line():
    from servo_cli.spec.placeholders import placeholders

    text = "The run\nstops at {x1_final:.3f} rad and then " + "waits " * 10 + "{ here"
    with pytest.raises(ValueError) as exc:
        placeholders(text)
    flat = " ".join(text.split())
    assert str(exc.value) == f"unbalanced brace in {flat[:60]!r}" and len(flat) > 61
