"""The comparison of measured numbers with a paper's (``compare``) and its statuses.

Per-run metrics are defined by each controller kind (``servo_cli.kinds.registry``); this module only
compares named numbers with the values a spec's ``[reported]`` section quotes.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from servo_cli.errors import SpecError
from servo_cli.spec.placeholders import fill, placeholders, unknown_metrics

if TYPE_CHECKING:
    from servo_cli.spec.reported import Reported

Array = NDArray[np.float64]


COMPARISON_COLUMNS = [
    "quantity",
    "unit",
    "paper",
    "reproduced",
    "abs_dev",
    "rel_dev",
    "tolerance",
    "relative",
    "expected_lo",
    "expected_hi",
    "status",
    "note",
]
"""Columns of ``comparison.csv``: ``tolerance`` bounds |abs_dev| (|rel_dev| where ``relative``);
``expected_lo``, ``expected_hi`` are the band a deviation's reason explains (empty if none)."""


STATUSES = ("reproduced", "calibrated", "by_construction", "deviation", "fail")
"""How a reported number was obtained (``compare``), in the order reports count them."""


def in_band(value: float, band: tuple[float, float] | None) -> bool:
    """Whether ``value`` lies in the closed interval ``band`` (True without a band)."""
    return band is None or (math.isfinite(value) and band[0] <= value <= band[1])


def _relative(abs_dev: float, rep: Reported) -> float:
    """Return the relative deviation (reproduced - paper) / |paper|: positive where the
    reproduction is larger, for negative paper values too; NaN for a claim (a 0/1 verdict has
    no relative size) and for a paper value of zero."""
    if rep.unit == "claim" or rep.paper == 0:
        return math.nan
    return abs_dev / abs(rep.paper)


def _status(rep, value: float, metrics: dict[str, float]) -> tuple[str, str]:
    """Return the status and note of one reported number (rules in ``compare``)."""
    measure = abs(value - rep.paper) / abs(rep.paper) if rep.relative else abs(value - rep.paper)
    within = math.isfinite(measure) and measure <= rep.tolerance
    text = fill(rep.reason or rep.note or "", metrics)
    left = [
        f"{name} = {metrics[name]:.6g} left [{lo:g}, {hi:g}]"
        for name, (lo, hi) in rep.evidence.items()
        if not in_band(metrics[name], (lo, hi))
    ]
    if not math.isfinite(value):
        return "fail", "metric not finite"
    if rep.calibrated or rep.by_construction:
        what = "calibrated" if rep.calibrated else "by_construction"
        how = rep.calibrated or rep.by_construction
        if not within:
            return "fail", f"{what} ({how}) yet outside the tolerance: the construction is broken"
        return what, " ".join(f"{how}. {text}".split()) if text else how
    if rep.expected is not None and not in_band(value, rep.expected):
        lo, hi = rep.expected
        left.insert(0, f"value {value:.6g} left [{lo:g}, {hi:g}], the band the reason explains")
    if left:
        return "fail", "; ".join(left)
    if within:
        return "reproduced", text
    if rep.reason:
        return "deviation", text
    return "fail", "outside the tolerance and no reason given"


def compare(metrics: dict[str, float], reported: dict) -> pd.DataFrame:
    """Compare reproduced metrics with a paper's reported values.

    Parameters
    ----------
    metrics : dict
        Metric name to value.
    reported : dict
        Quantity name to a ``servo_cli.spec.reported.Reported`` entry.

    Returns
    -------
    pandas.DataFrame
        One row per quantity with ``COMPARISON_COLUMNS``. ``status``: a ``calibrated`` or
        ``by_construction`` row within the tolerance has that status (outside it: ``fail``);
        any other row is ``reproduced`` within the tolerance and ``deviation`` outside it when
        the spec gives a reason; it is ``fail`` when there is none, when the value is not
        finite, or when the value leaves ``expected`` or an ``evidence`` metric leaves its band
        (the reason no longer describes what was measured). ``{metric}`` fields in notes and
        reasons are filled in (``fill``).

    Raises
    ------
    SpecError
        A reported metric, an evidence metric or a placeholder names no metric.
    """
    rows = []
    for name, rep in reported.items():
        texts = f"{rep.reason or ''} {rep.note or ''}"
        names = [rep.metric, *rep.evidence, *(n for n, _ in placeholders(texts))]
        unknown = unknown_metrics(names, metrics)
        if unknown:
            raise SpecError(f"reported.{name}: no metric {unknown[0]}")
        value = float(metrics[rep.metric])
        status, note = _status(rep, value, metrics)
        abs_dev = value - rep.paper
        lo, hi = rep.expected if rep.expected is not None else (math.nan, math.nan)
        rows.append(
            {
                "quantity": name,
                "unit": rep.unit,
                "paper": rep.paper,
                "reproduced": value,
                "abs_dev": abs_dev,
                "rel_dev": _relative(abs_dev, rep),
                "tolerance": rep.tolerance,
                "relative": rep.relative,
                "expected_lo": lo,
                "expected_hi": hi,
                "status": status,
                "note": note,
            }
        )
    return pd.DataFrame(rows, columns=COMPARISON_COLUMNS)
