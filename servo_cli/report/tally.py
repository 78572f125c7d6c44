"""What the papers report, counted once: the rows of every report (REPORT.md, REPORT.html, the
README's tally) and the verdict paragraph of each paper.

A paper value that an experiment reads two ways (exp3's angle error at T and at rest, exp1's
2.34 s as the closed form and as the regulator's arrival) has a row per reading; the first is
the value (``Reported.reading_of`` unset), the others are its readings and are not counted again.
Rows of cross-paper experiments (``ExperimentSpec.cross_paper``) are counted apart: neither paper
reports them. So are a paper's rows that compare what it does not print (``Reported.origin``): a
value derived from printed ones, and checks of its printed data. Reads ``EXP/comparison.csv``;
computes nothing but counts and formats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from servo_cli.kinds import registry
from servo_cli.record.comparison import STATUSES
from servo_cli.spec.schema import ExperimentSpec

CLAIM_WORDS = {1.0: "holds", 0.0: "does not hold"}
"""A claim's paper and reproduced value (1 or 0) in words."""


DERIVED_WORDS = (
    "value derived from the printed ones, not printed itself",
    "values derived from the printed ones, not printed themselves",
)
"""A row of ``Reported.origin`` ``derived`` in the verdict, one and many."""

CHECK_WORDS = (
    "check of the paper's printed data, not a claim of the paper",
    "checks of the paper's printed data, not claims of the paper",
)
"""A row of ``Reported.origin`` ``check`` in the verdict, one and many."""


def read_comparison(path: Path) -> pd.DataFrame:
    """Read a ``comparison.csv`` back (empty notes as empty strings)."""
    frame = pd.read_csv(path)
    frame["note"] = frame["note"].fillna("")
    return frame


def number(value: float) -> str:
    """Return a value as the reports show it: five significant digits, blank if not finite."""
    return "" if not math.isfinite(value) else f"{value:.5g}"


def signed(value: float) -> str:
    """Return a difference with its sign, three significant digits, as a decimal (``-12876``,
    not ``-1.29e+04``; ``+0.0059``)."""
    if abs(value) >= 1000:
        return f"{value:+.0f}"
    shown = f"{value:+.3g}"
    if "e" in shown:
        return np.format_float_positional(value, precision=3, fractional=False, sign=True, trim="-")
    return shown


@dataclass(frozen=True)
class Row:
    """One row of a report: a reported number as shown (claims in words)."""

    experiment: str
    quantity: str
    unit: str
    paper: str
    reproduced: str
    deviation: str
    """``reproduced - paper`` and, for a number, ``(reproduced - paper) / |paper|`` in percent."""
    status: str
    note: str
    band: str
    """The band the reason explains, ``[lo, hi]``, or blank."""
    reading_of: str | None
    """The row whose paper value this one reads another way (not counted again), or None."""
    origin: str = "printed"
    """``Reported.origin``: ``printed`` (counted as the paper's), ``derived`` or ``check``."""
    tolerance: str = ""
    """The tolerance as shown, ``0.01 s`` or ``1 %`` (relative); blank for a claim."""
    source: str = ""
    """Where the paper reports it (``Reported.source``)."""


def _band(lo: float, hi: float, unit: str) -> str:
    """Return the band a reason explains as shown: ``[lo, hi]``; a claim's in words (a band of
    ``[0, 0]`` is "does not hold", not a number)."""
    if pd.isna(lo):
        return ""
    if unit == "claim":
        words = sorted({CLAIM_WORDS.get(v, number(v)) for v in (lo, hi)})
        return " or ".join(words)
    return f"[{lo:g}, {hi:g}]"


def _tolerance(value: float, relative: bool, unit: str) -> str:
    if unit == "claim" or not math.isfinite(value):
        return ""
    return f"{100 * value:g} %" if relative else f"{value:g} {unit}".rstrip(" -")


def rows_of(spec: ExperimentSpec, comparison: pd.DataFrame) -> list[Row]:
    """Return an experiment's comparison as report rows, each marked with what it reads and
    placed under the value it reads."""
    out = []
    for r in comparison.itertuples(index=False):
        paper, reproduced, unit = float(r.paper), float(r.reproduced), str(r.unit)
        if unit == "claim":
            shown = [CLAIM_WORDS.get(v, number(v)) for v in (paper, reproduced)]
            deviation = ""
        else:
            shown = [number(paper), number(reproduced)]
            deviation = "" if not math.isfinite(r.abs_dev) else signed(r.abs_dev)
            if math.isfinite(r.rel_dev):
                deviation += f" ({100 * r.rel_dev:+.1f} %)"
        rep = spec.reported.get(str(r.quantity))
        out.append(
            Row(
                spec.id,
                str(r.quantity),
                unit,
                shown[0],
                shown[1],
                deviation,
                str(r.status),
                str(r.note),
                _band(r.expected_lo, r.expected_hi, unit),
                rep.reading_of if rep is not None else None,
                rep.origin if rep is not None else "printed",
                _tolerance(float(r.tolerance), bool(r.relative), unit),
                rep.source if rep is not None else "",
            )
        )
    values = [r for r in out if r.reading_of is None]
    return [x for v in values for x in (v, *(r for r in out if r.reading_of == v.quantity))]


@dataclass
class Group:
    """The rows of one paper's experiments (or of the cross-paper ones) and their counts."""

    key: str
    """The paper's key ("A"), or "cross-paper"."""
    title: str
    experiments: list[str] = field(default_factory=list)
    rows: list[Row] = field(default_factory=list)

    @property
    def values(self) -> list[Row]:
        """The rows of distinct values the paper prints (no further readings)."""
        return [r for r in self.rows if r.reading_of is None and r.origin == "printed"]

    @property
    def derived(self) -> list[Row]:
        """The rows of values derived from printed ones, not printed themselves (not counted)."""
        return [r for r in self.rows if r.reading_of is None and r.origin == "derived"]

    @property
    def checks(self) -> list[Row]:
        """The rows that check the paper's printed data: their own kind, not the paper's claims."""
        return [r for r in self.rows if r.reading_of is None and r.origin == "check"]

    @property
    def readings(self) -> int:
        """How many rows read a value another way."""
        return sum(r.reading_of is not None for r in self.rows)

    @property
    def read_again(self) -> int:
        """How many distinct values have at least one further reading."""
        return len({(r.experiment, r.reading_of) for r in self.rows if r.reading_of is not None})

    @property
    def counts(self) -> dict[str, int]:
        """Statuses of the distinct values (a value's status is that of its first reading)."""
        return {s: sum(r.status == s for r in self.values) for s in STATUSES}

    @property
    def cross_paper(self) -> bool:
        """Whether these are the project's own experiments, which neither paper has."""
        return self.key == "cross-paper"

    def verdict(self) -> str:
        """One paragraph of how the paper's values fared, every number counted from the rows."""
        if not self.rows:
            return f"{self.title}: nothing has been run yet."
        c, claims = self.counts, [r for r in self.values if r.unit == "claim"]
        held = sum(r.reproduced == "holds" for r in claims)
        only_claims = len(claims) == len(self.values)
        noun = ("claim in words", "claims in words") if only_claims else ("value", "values")
        values, experiments = _n(len(self.values), *noun), _n(len(self.experiments), "experiment")
        verb = "makes" if only_claims else "reports"
        readings = (
            f" ({self.read_again} of them also read another way, in"
            f" {_n(self.readings, 'further row')})"
            if self.readings
            else ""
        )
        if self.cross_paper:
            head = f"{values} of {experiments} that neither paper has, not counted as theirs"
        else:
            head = f"Of the {values} paper {self.key} {verb} in {experiments}{readings}"
        text = (
            f"{head}: {c['reproduced']} reproduced within their tolerance, {c['calibrated']} "
            f"fitted (calibrated), {c['by_construction']} by construction; "
            f"{_n(c['deviation'], 'deviates', 'deviate')}, each with a measured "
            f"reason and the band it explains; {_n(c['fail'], 'fails', 'fail')}."
        )
        if only_claims:
            text += " A claim is reproduced when it holds on the simulated rig."
        elif claims:
            text += (
                f" Of its {_n(len(claims), 'claim')} in words, "
                f"{_n(held, 'holds', 'hold')} on the simulated rig."
            )
        for rows, one, many in (
            (self.derived, DERIVED_WORDS[0], DERIVED_WORDS[1]),
            (self.checks, CHECK_WORDS[0], CHECK_WORDS[1]),
        ):
            if rows:
                text += f" Not counted above: {_apart(rows, one, many)}."
        return text


def _apart(rows: list[Row], one: str, many: str) -> str:
    """Return rows listed apart from the count: how many, what they are, each with its status."""
    each = ", ".join(f"{r.experiment} {r.quantity} ({r.status})" for r in rows)
    return f"{_n(len(rows), one, many)}: {each}"


def _n(count: int, one: str, many: str | None = None) -> str:
    """Return ``count`` with its word in the number it needs: "1 value", "2 values"; a verb
    gives both forms ("1 deviates", "2 deviate")."""
    return f"{count} {one if count == 1 else (many or one + 's')}"


def groups(results: Path, specs: list[ExperimentSpec]) -> list[Group]:
    """Return the rows of the experiments run into ``results``: one group per registered
    paper (its own experiments), then the cross-paper experiments if any."""
    out = [Group(key, f"Paper {key}: {paper.title}") for key, paper in registry.papers().items()]
    cross = Group("cross-paper", "This project's cross-paper experiments")
    by_key = {g.key: g for g in out}
    for spec in specs:
        group = cross if spec.cross_paper else by_key.get(spec.paper)
        if group is None:
            continue
        group.experiments.append(spec.id)
        path = results / spec.id / "comparison.csv"
        if path.is_file():
            group.rows += rows_of(spec, read_comparison(path))
    return [g for g in (*out, cross) if g.experiments]
