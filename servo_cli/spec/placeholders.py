"""Placeholders in notes and reasons: ``{metric}`` and ``{metric:fmt}`` filled with measured values.

Kept apart from ``servo_cli.record.comparison`` (no numpy, no pandas) so that validating a spec
stays cheap.
"""

from __future__ import annotations

import difflib
import math
import re
from decimal import ROUND_HALF_EVEN, Decimal, localcontext

PLACEHOLDER = re.compile(r"\{([^{}:]+)(?::([^{}]*))?\}")
"""``{metric}`` or ``{metric:fmt}`` in a note or reason; a metric name is anything but ``{}:``."""

FORMAT_SPEC = re.compile(r"[+\- ]?#?0?\d{0,2}(\.\d{1,2})?[eEfFgG%]?|verdict")
"""The format specs a placeholder may use: sign, width and precision of at most two digits, or
``verdict`` (a verdict code in words, ``VERDICTS``)."""

VERDICTS = {
    1.0: "holds",
    0.5: "goes the claimed way, but by less than the margin",
    0.0: "shows no difference at this sample size",
    -0.5: "goes the other way, but by less than the margin",
    -1.0: "is reversed: the opposite holds",
}
"""The words of a verdict code, as they follow "the claim" (``verdict``)."""


def verdict(t: float, effect: float, z: float, margin: float) -> float:
    """Return the verdict code of a claimed advantage from its test statistic and effect size.

    ``t`` is the paired t statistic of the claimed-better minus the other (negative: the claim's
    way) and ``effect`` the relative advantage (positive: the claim's way). With the threshold
    ``z`` and the least advantage ``margin``: 1 if t <= -z and effect >= margin (holds), 0.5 if
    t <= -z but effect < margin, -1 if t >= z and effect <= -margin (the opposite), -0.5 if
    t >= z but effect > -margin, and 0 if |t| < z or t is not finite (no difference at this
    sample size). ``VERDICTS`` gives the words.
    """
    if not math.isfinite(t) or abs(t) < z:
        return 0.0
    if t <= -z:
        return 1.0 if effect >= margin else 0.5
    return -1.0 if effect <= -margin else -0.5


DECIMAL_DIGITS = 12
"""Significant digits of a float taken as the decimal it stands for (``as_decimal``): float
arithmetic leaves noise in the last digits of its 17 (exp3's encoder level -1.315 % is computed
as -1.3149999999999977), far below the 12th."""

FORMAT_PARTS = re.compile(
    r"(?P<head>[+\- ]?#?0?\d{0,2})(?:\.(?P<precision>\d{1,2}))?(?P<type>[eEfFgG%]?)"
)
"""A ``FORMAT_SPEC`` (not ``verdict``) split into what comes before its precision, the precision
and the type."""


def as_decimal(value: float) -> Decimal:
    """Return the decimal a finite float stands for: the float to ``DECIMAL_DIGITS`` significant
    digits (157/2000 is ``Decimal('0.0785')``, -1.3149999999999977 is ``Decimal('-1.315')``)."""
    return Decimal(f"{value:.{DECIMAL_DIGITS}g}")


def round_decimal(value: Decimal, places: int) -> Decimal:
    """Return ``value`` rounded half-even to ``places`` digits after the point (a negative
    ``places`` rounds to tens, hundreds, ...): ``Decimal('-1.315')`` to 2 places is -1.32."""
    with localcontext() as ctx:
        ctx.prec = 2 * DECIMAL_DIGITS + abs(places)
        return value.quantize(Decimal(1).scaleb(-places), rounding=ROUND_HALF_EVEN)


def format_decimal(value: float, fmt: str) -> str:
    """Format ``value`` with the format spec ``fmt`` (``FORMAT_SPEC``), rounding it as a decimal.

    ``format(0.0785, ".1%")`` rounds the binary float 0.07849999999999999... and
    ``format(-1.315, ".2f")`` rounds -1.31499999999999994671...: both cut a tie the wrong way,
    or cut a tie at all. Here the value is taken as the decimal it stands for (``as_decimal``),
    rounded half-even to the digits ``fmt`` shows (``round_decimal``: places for ``f`` and
    ``%``, significant digits for ``e`` and ``g``), and the rounded decimal, which the nearest
    float prints exactly, is formatted as before (sign, width, exponent as Python prints them).
    Not finite: formatted as it is.
    """
    parts = FORMAT_PARTS.fullmatch(fmt)
    kind = parts["type"].lower() if parts is not None else ""
    if parts is None or not math.isfinite(value) or value == 0.0:
        return format(value, fmt)
    if kind == "" and parts["precision"] is None:  # the float's repr: nothing is rounded
        return format(value, fmt)
    precision = int(parts["precision"]) if parts["precision"] is not None else 6
    d = as_decimal(value)
    if kind == "f":
        rounded = round_decimal(d, precision)
    elif kind == "%":
        rounded = round_decimal(d * 100, precision) / 100
    else:  # e: precision + 1 significant digits; g and none: precision (at least 1)
        digits = precision + 1 if kind == "e" else max(precision, 1)
        rounded = round_decimal(d, digits - 1 - d.adjusted())
    return format(float(rounded), fmt)


def placeholders(text: str) -> list[tuple[str, str]]:
    """Return the ``(metric, format spec)`` of every placeholder in ``text``, in order.

    Raises
    ------
    ValueError
        A brace that opens no well-formed placeholder, or a format spec outside
        ``FORMAT_SPEC`` (a width of a million characters would write a file that size).
    """
    found = [(m.group(1).strip(), m.group(2) or ".4g") for m in PLACEHOLDER.finditer(text)]
    rest = PLACEHOLDER.sub("", text)
    if "{" in rest or "}" in rest:
        raise ValueError(f"unbalanced brace in {' '.join(text.split())[:60]!r}")
    for name, fmt in found:
        if not FORMAT_SPEC.fullmatch(fmt):
            raise ValueError(f"placeholder {{{name}:{fmt}}}: format spec {fmt!r} not allowed")
    return found


REFERENCE = re.compile(
    r"\b(?:Eqs?|Secs?|Figs?|Tables?|Refs?)\.?\s*\(?\d+[a-z]?\)?"
    r"(?:(?:\s*(?:-|,|and)\s*|\.)\(?\d+[a-z]?\)?)*"  # Eqs. (15)-(16), Secs. 5 and 6, Sec. 3.3
    r"|\b(?:19|20)\d\d\b|\[\d+\]"  # years, citations [7]
    r"|(?<![\w.])1/(?=[A-Za-z])|\^-?\d+"  # units: 1/s, rad/s^2
)
"""What a number in a note may be without a placeholder: a reference to the paper's equations,
sections, figures or tables, a year, a citation, the digits of a unit."""

FORMULA = re.compile(r"`[^`]*`")
"""A formula in a note, in backticks (```1 - E = a1 + 2 a2```): its integer coefficients and
exponents are part of the algebra; a decimal in it is still a number that needs a placeholder."""

NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+(?:\.\d+)?(?:e[-+]?\d+)?|(?i:nan|inf)\b)")
"""A number in words, ``nan`` and ``inf`` included (a value typed as a word); not the digits of
a name (``x1``, ``b1_plus_b2``, ``exp8``)."""


def unplaced_numbers(text: str) -> list[str]:
    """Return every number in ``text`` that no placeholder produces, in order.

    Allowed without a placeholder: references (``REFERENCE``) and the integers of a formula in
    backticks (``FORMULA``). Any other number in a note or reason is typed text that nothing
    recomputes; it should be a placeholder of a metric or of the spec (``{spec.params.Ts}``).
    """
    rest = REFERENCE.sub(" ", PLACEHOLDER.sub(" ", text))
    rest = FORMULA.sub(lambda m: " ".join(re.findall(r"\d+\.\d+", m.group(0))) + " ", rest)
    return NUMBER.findall(rest)


def unknown_metrics(names: list[str], metrics: dict[str, float]) -> list[str]:
    """Return each name of ``names`` that is no metric, with the nearest metric names."""
    out = []
    for name in names:
        if name not in metrics:
            near = difflib.get_close_matches(name, list(metrics), n=3, cutoff=0.5)
            out.append(f"{name!r}" + (f" (nearest: {', '.join(near)})" if near else ""))
    return out


def fill(text: str, metrics: dict[str, float]) -> str:
    """Replace ``{metric}`` and ``{metric:fmt}`` in a note or reason with measured values.

    Lets a spec state the evidence of a claim in words with the numbers filled in at run time
    (``"MV {mv.rms:.3g} rad against PP {pp.rms:.3g} rad"``), so the words cannot go stale.
    Numbers are rounded as decimals (``format_decimal``: 157/2000 at ``.2%`` is 7.85 %).
    The result is one line (runs of white space, newlines included, become one space); a
    NaN value, a quantity that has no value here, reads "undefined".

    Raises
    ------
    KeyError
        A placeholder names no metric (``unknown_metrics`` says which are near).
    """

    def sub(m: re.Match[str]) -> str:
        value = metrics[m.group(1).strip()]
        if m.group(2) == "verdict":
            return VERDICTS.get(float(value), f"(no verdict {value!r})")
        if value != value:  # NaN: a quantity without a value here (an effect over a zero mean)
            return "undefined"
        return format_decimal(float(value), m.group(2) or ".4g")

    placeholders(text)  # refuses malformed braces and format specs
    return " ".join(PLACEHOLDER.sub(sub, text).split())
