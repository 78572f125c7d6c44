"""Placeholders round decimal values as decimals (issue 29: 157/2000 is 7.85 %; -1.315 is not
-1.31)."""

from decimal import Decimal

import pytest

from servo_cli.spec.placeholders import as_decimal, fill, format_decimal, round_decimal


@pytest.mark.parametrize(
    ("value", "fmt", "expected"),
    [
        # exp10's saturated share: 157 of 2000 samples, exactly 0.0785 (the float prints 7.8 % at
        # .1% and 7.85 % at .2%); half-even at one place: 7.85 -> 7.8 (8 is even)
        (157 / 2000, ".2%", "7.85%"),
        (157 / 2000, ".1%", "7.8%"),
        (159 / 2000, ".1%", "8.0%"),  # 7.95 -> 8.0 (9 is odd)
        # exp3's 8000-count level, computed as -1.3149999999999977: Decimal('-1.315') rounds
        # half-even (and half-up) to -1.32; the float prints -1.31
        (-1.3149999999999977, ".2f", "-1.32"),
        (-1.315, "+.2f", "-1.32"),
        (0.125, ".2g", "0.12"),  # an exact binary tie: half-even, as the float prints it
        (2.675, ".2f", "2.68"),  # Decimal("2.675") half-even: 7 is odd, 2.68; the float, 2.67
        (9.090909091e-05, ".2g", "9.1e-05"),  # exponent and sign as Python prints them
        (1234567.0, ".4g", "1.235e+06"),
        (0.0001, "+.2e", "+1.00e-04"),
        (float("nan"), ".3g", "nan"),
        (0.1 + 0.2, "", "0.30000000000000004"),  # no precision, no type: the repr, unrounded
    ],
)
def test_a_placeholder_rounds_the_decimal_a_float_stands_for(value, fmt, expected):
    assert format_decimal(value, fmt) == expected


def test_decimal_rounding_is_half_even_at_any_place():
    assert round_decimal(Decimal("-1.315"), 2) == Decimal("-1.32")
    assert round_decimal(Decimal("-1.325"), 2) == Decimal("-1.32")
    assert round_decimal(Decimal("2.5"), 0) == 2 and round_decimal(Decimal("3.5"), 0) == 4
    assert round_decimal(Decimal("12500"), -3) == Decimal("12E3")
    assert as_decimal(-1.3149999999999977) == Decimal("-1.315")
    assert as_decimal(157 / 2000) == Decimal("0.0785")


def test_fill_rounds_as_decimals():
    assert fill("{s:.2%} and {e:.2f} %", {"s": 157 / 2000, "e": -1.3149999999999977}) == (
        "7.85% and -1.32 %"
    )
