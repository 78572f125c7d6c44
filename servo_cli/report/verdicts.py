"""The words of the article (``REPORT.html``): a one-line verdict per row and a conclusion per
paper, every number in them read from the row (``servo_cli.report.tally.Row``), none typed in.

A row's verdict follows from its status (``servo_cli.record.comparison``) and its numbers; its
reasoning is the row's note, folded under the verdict. A paper's conclusion is its tally
(``Group.verdict``), then which values reproduce, then which deviate, each with the first
sentence of its measured reason.
"""

from __future__ import annotations

import re

from servo_cli.report.tally import Group, Row

_SENTENCE_END = re.compile(r"(\w+)\)?[.;:] (?=[A-Z(])")
"""Where a note's first sentence may end: a full stop, colon or semicolon before a capital."""

ABBREVIATIONS = frozenset({"Eq", "Eqs", "Sec", "Secs", "Fig", "Figs", "Table", "cf", "vs"})
"""Words whose full stop ends no sentence ("Eq. (10) as printed")."""


def anchor(row: Row) -> str:
    """Return the id of a row in the page (``EXP-QUANTITY``)."""
    return f"{row.experiment}-{row.quantity}"


def _value(text: str, unit: str) -> str:
    return text if unit in ("", "-") else f"{text} {unit}"


def verdict_line(row: Row) -> str:
    """Return a row's verdict in one line, from its status and its numbers."""
    paper, ours = _value(row.paper, row.unit), _value(row.reproduced, row.unit)
    claim = row.unit == "claim"
    if claim and row.origin == "check":  # the paper's printed data tested, not a claim of it
        said = f"the check of the paper's printed data: it {row.reproduced}"
        if row.status == "reproduced":
            return f"Reproduced: {said}."
        if row.status == "deviation":
            return f"Deviates: {said}; the measured reason expects that it {row.band}."
    if row.status == "reproduced":
        if claim:
            return (
                f"Reproduced: the claim {row.reproduced} on the simulated rig, as the paper says."
            )
        return f"Reproduced: {ours} against the paper's {paper}, within {row.tolerance}."
    if row.status == "calibrated":
        return (
            f"Calibrated: a constant is fitted to this very value, so {ours} against the "
            f"paper's {paper} agrees by construction, not as a prediction."
        )
    if row.status == "by_construction":
        return (
            f"By construction: {ours} against the paper's {paper}; the value is an input or "
            f"follows from a definition."
        )
    if row.status == "deviation":
        if claim:
            return (
                f"Deviates: the claim {row.reproduced} on the simulated rig (the paper: it "
                f"{row.paper}); the measured reason expects that it {row.band}."
            )
        return (
            f"Deviates by {row.deviation}: {ours} against the paper's {paper}, outside "
            f"{row.tolerance}; the measured reason explains {_value(row.band, row.unit)}."
        )
    return (
        f"Fails: {ours} against the paper's {paper}, outside its tolerance and outside any "
        f"band a measured reason explains."
    )


def first_sentence(note: str) -> str:
    """Return the first sentence of a note (its reason in short), with its full stop."""
    text = note.strip()
    for m in _SENTENCE_END.finditer(text):
        if m.group(1) not in ABBREVIATIONS:
            text = text[: m.end() - 1]
            break
    head = text.rstrip(".;: ")
    return f"{head}." if head else ""


def shown(row: Row) -> str:
    """Return a row's result in a few words: ``(2.3028 s against 2.34 s; -0.0372 (-1.6 %))``."""
    if row.unit == "claim":
        return f"({row.reproduced}; the paper: {row.paper})"
    detail = f"; {row.deviation}" if row.status == "deviation" else ""
    ours, paper = _value(row.reproduced, row.unit), _value(row.paper, row.unit)
    return f"({ours} against {paper}{detail})"


CONCLUSION_WORDS = {
    "reproduced": "Reproduced",
    "calibrated": "Fitted to the paper's value",
    "by_construction": "By construction",
    "deviation": "Deviating",
    "fail": "Failing",
}
"""How a paper's conclusion introduces the rows of each status."""


def conclusion(group: Group) -> tuple[list[tuple[str, list[Row]]], list[tuple[Row, str]]]:
    """Return the parts of a paper's conclusion after its tally (``Group.verdict``): for each
    status its words and rows (values, then derived values and checks), and for each deviating
    or failing row the first sentence of its measured reason."""
    rows = group.values + group.derived + group.checks
    parts = [(words, [r for r in rows if r.status == s]) for s, words in CONCLUSION_WORDS.items()]
    why = [(r, first_sentence(r.note)) for r in rows if r.status in ("deviation", "fail")]
    return [(w, these) for w, these in parts if these], why
