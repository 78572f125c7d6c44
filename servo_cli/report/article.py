"""Which figure supports which row of an experiment: the sections of the article.

A figure supports a row when it marks the row's quantity (``[[plots.marks]]``), draws the run
the row's metric is measured on (``RUN.NAME``), or shows the paper's figure, equation, section
or table the row cites (its ``Reported.source`` names "Fig. 2", the figure's title "Fig. 2:
..."; "Sec. 3.2" is part of "Sec. 3"), tried in that order. Each value row goes with the first
figure that supports it, its further readings with it; the rows no figure supports go with the
figures no row took (or, if every figure was taken, with the experiment's first figure), so every
figure of the experiment appears once, right under its rows.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from servo_cli.report.tally import Row
from servo_cli.spec.schema import ExperimentSpec, PlotSpec

_REFERENCE = re.compile(r"\b(Fig|Sec|Eq|Table)s?\.?\s*\(?(\d+(?:\.\d+)*)")
"""A paper reference in a source or a title: its kind and number ("Sec. 3.2", "Eq. (14)")."""


def references(text: str) -> set[tuple[str, str]]:
    """Return the paper references a text makes: ``{("Sec", "3.2"), ("Eq", "14")}``."""
    return {(kind, num) for kind, num in _REFERENCE.findall(text)}


def _cites(row: set[tuple[str, str]], plot: set[tuple[str, str]]) -> bool:
    return any(k == pk and (n == pn or n.startswith(pn + ".")) for k, n in row for pk, pn in plot)


def supports(plot: PlotSpec, row: Row, metric: str) -> int | None:
    """Return how strongly ``plot`` supports ``row`` (0 marks it, 1 draws its run, 2 cites
    what it cites), or None if it does not."""
    if any(m.quantity == row.quantity for m in plot.marks):
        return 0
    if metric.split(".", 1)[0] in plot.runs:
        return 1
    if _cites(references(row.source), references(plot.title)):
        return 2
    return None


@dataclass
class Section:
    """Rows of an experiment and the figures that support them (shown right under them)."""

    rows: list[Row] = field(default_factory=list)
    plots: list[PlotSpec] = field(default_factory=list)


def _figure_of(spec: ExperimentSpec, row: Row, plots: list[PlotSpec]) -> str | None:
    rep = spec.reported.get(row.quantity)
    metric = rep.metric if rep is not None else ""
    found = [
        (s, i, p.name) for i, p in enumerate(plots) if (s := supports(p, row, metric)) is not None
    ]
    return min(found)[2] if found else None


def sections(spec: ExperimentSpec, rows: list[Row], plots: list[PlotSpec]) -> list[Section]:
    """Return an experiment's rows grouped under the figures that support them (module
    docstring), in the order of each group's first row; ``plots`` are the figures drawn."""
    by_name: dict[str | None, Section] = {}
    value: str | None = None
    for row in rows:
        if row.reading_of is None:
            value = _figure_of(spec, row, plots)
        by_name.setdefault(value, Section()).rows.append(row)
    for name, section in by_name.items():
        section.plots = [p for p in plots if p.name == name]
    taken = {name for name in by_name if name is not None}
    rest = [p for p in plots if p.name not in taken]
    if rest:
        by_name.setdefault(None, Section()).plots = rest
    elif None in by_name and plots:  # every figure taken: the rest go with the first figure's
        by_name[plots[0].name].rows += by_name.pop(None).rows
    return list(by_name.values())
