"""The tables the ``servo`` command shows: paper against reproduced, and what moved.

Display only: rows come from ``servo_cli.record.comparison.compare`` and
``servo_cli.verify.drift.drift``; user text is escaped (a ``[/x]`` in a title is no markup) and
claims read as words.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from rich.markup import escape

if TYPE_CHECKING:
    import pandas as pd
    from rich.table import Table

    from servo_cli.spec.schema import ExperimentSpec

STATUS_STYLE = {
    "reproduced": "green",
    "calibrated": "cyan",
    "by_construction": "cyan",
    "deviation": "yellow",
    "fail": "bold red",
}


def _fmt(value: float) -> str:
    return "nan" if not math.isfinite(value) else f"{value:.5g}"


def _pct(rel: float) -> str:
    if not math.isfinite(rel):
        return ""
    pct = 100 * rel
    return f" ({pct:+.0f} %)" if abs(pct) >= 100 else f" ({pct:+.1f} %)"


class _ComparisonRow(Protocol):
    """The fields ``_cells`` reads of a row of ``servo_cli.record.comparison.compare``
    (``itertuples``)."""

    @property
    def unit(self) -> str: ...
    @property
    def paper(self) -> float: ...
    @property
    def reproduced(self) -> float: ...
    @property
    def abs_dev(self) -> float: ...
    @property
    def rel_dev(self) -> float: ...


def _cells(row: _ComparisonRow) -> list[str]:
    """Return the paper, reproduced and deviation cells of a comparison row, claims as words."""
    if row.unit == "claim":
        words = {1.0: "holds", 0.0: "does not hold"}
        return [
            words.get(row.paper, _fmt(row.paper)),
            words.get(row.reproduced, _fmt(row.reproduced)),
            "",
        ]
    dev = "" if not math.isfinite(row.abs_dev) else f"{row.abs_dev:+.3g}{_pct(row.rel_dev)}"
    return [_fmt(row.paper), _fmt(row.reproduced), dev]


def comparison_table(
    spec: ExperimentSpec,
    comparison: pd.DataFrame,
    folder: Path | None,
    width: int,
    whole_notes: bool = False,
) -> Table:
    """Return paper against reproduced as a table for a console ``width`` wide.

    The quantity, unit, numbers and status are never cut; the note takes what is left, cut
    with an ellipsis on a terminal, or whole and wrapped with ``whole_notes`` (a log or a pipe,
    where nobody can widen the window).
    """
    from rich.table import Table

    table = Table(title=escape(f"{spec.id}: {spec.title}  (paper {spec.paper}, {spec.source})"))
    if folder is not None:
        table.caption = escape(f"full notes and reasons: {folder / 'comparison.csv'}")
    rows = [
        [escape(r.quantity), escape(r.unit), *_cells(r), r.status, escape(r.note)]
        for r in comparison.itertuples(index=False)
    ]
    names = ("quantity", "unit", "paper", "reproduced", "deviation", "status")
    used = 1
    for i, col in enumerate(names):  # these columns are never cut: the note takes what is left
        column = max([len(col), *(len(r[i]) for r in rows)])
        table.add_column(col, no_wrap=True, min_width=column)
        used += column + 3
    if whole_notes:
        table.add_column("note", overflow="fold", min_width=max(min(width - used - 4, 60), 20))
    else:
        table.add_column(
            "note", no_wrap=True, overflow="ellipsis", max_width=max(width - used - 4, 4)
        )
    for r in rows:
        style = STATUS_STYLE[r[5]]
        table.add_row(*r[:5], f"[{style}]{r[5]}[/{style}]", r[6])
    return table


def drift_table(moved: pd.DataFrame) -> Table:
    """Return what moved against the committed results (``servo_cli.verify.drift``) as a table."""
    from rich.table import Table

    table = Table(title="moved against the committed results")
    for col in moved.columns:
        table.add_column(col, no_wrap=col != "what")
    for row in moved.itertuples(index=False):
        table.add_row(*(escape(v if isinstance(v, str) else f"{v:.10g}") for v in row))
    return table
