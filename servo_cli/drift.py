"""A fresh run against the committed results: every metric and reported row that moved.

The runs are deterministic (the same spec and seed give byte-identical CSV files), so the
allowed drift is tiny: relative ``RTOL`` = 1e-9 of the larger magnitude, which covers the ten
significant digits the CSV files keep (rounding the last digit moves a value by at most 5e-10
relative) and last-bit differences of the linear algebra. Values below ``ATOL`` in magnitude
(residuals of converged solvers, 1e-13 and below, whose last bits are noise) are compared
absolutely. ``servo check`` and ``tests/test_drift.py`` both call ``drift``.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from servo_cli.files import is_complete

RTOL = 1e-9
"""Relative drift allowed on any number (see the module docstring)."""

ATOL = 1e-11
"""Absolute drift allowed: residuals and errors of converged solvers sit at 1e-13 to 1e-12."""

DRIFT_COLUMNS = ["experiment", "what", "committed", "now", "allowed"]


def _read(path: Path) -> pd.DataFrame | None:
    try:
        return pd.read_csv(path, keep_default_na=True)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None


def allowed(committed: float, now: float) -> float:
    """Return the drift allowed between a committed number and a fresh one."""
    return RTOL * max(abs(committed), abs(now)) + ATOL


def _moved(committed: float, now: float) -> bool:
    if math.isnan(committed) and math.isnan(now):
        return False
    return not abs(now - committed) <= allowed(committed, now)


def drift(exp_id: str, committed: Path, fresh: Path) -> pd.DataFrame:
    """Return every number or status of ``fresh`` that differs from ``committed``.

    Parameters
    ----------
    exp_id : str
        Experiment id, for the table.
    committed, fresh : pathlib.Path
        Results folders (``metrics.csv`` and ``comparison.csv`` are compared).

    Returns
    -------
    pandas.DataFrame
        ``DRIFT_COLUMNS``; one row per metric whose value moved beyond ``allowed``, per metric
        that appeared or vanished, per reported quantity whose value, status or note changed,
        and one row if the committed files are missing. Empty when nothing moved.
    """
    rows: list[dict[str, object]] = []

    def add(what: str, old: object, new: object, limit: object = "") -> None:
        rows.append({"experiment": exp_id, "what": what, "committed": old, "now": new,
                     "allowed": limit})  # fmt: skip

    if not is_complete(committed):
        add("manifest.json", "incomplete or missing", "", "a finished run")
    frames = {}
    for name in ("metrics", "comparison"):
        old, new = _read(committed / f"{name}.csv"), _read(fresh / f"{name}.csv")
        if old is None or new is None:
            add(f"{name}.csv", "missing" if old is None else "present",
                "missing" if new is None else "present")  # fmt: skip
        else:
            frames[name] = (old, new)
    if "metrics" in frames:
        old, new = (f.set_index("metric")["value"].astype(float) for f in frames["metrics"])
        for metric in sorted(set(old.index) | set(new.index)):
            if metric not in new.index or metric not in old.index:
                add(metric, old.get(metric, "absent"), new.get(metric, "absent"))
            elif _moved(old[metric], new[metric]):
                add(metric, old[metric], new[metric], f"{allowed(old[metric], new[metric]):.2g}")
    if "comparison" in frames:
        old, new = (f.set_index("quantity") for f in frames["comparison"])
        for q in sorted(set(old.index) | set(new.index)):
            if q not in new.index or q not in old.index:
                add(f"reported.{q}", "present" if q in old.index else "absent",
                    "present" if q in new.index else "absent")  # fmt: skip
                continue
            a, b = old.loc[q], new.loc[q]
            if _moved(float(a["reproduced"]), float(b["reproduced"])):
                limit = allowed(float(a["reproduced"]), float(b["reproduced"]))
                add(f"reported.{q}", a["reproduced"], b["reproduced"], f"{limit:.2g}")
            if a["status"] != b["status"]:
                add(f"reported.{q}.status", a["status"], b["status"], "equal")
            if str(a.get("note", "")) != str(b.get("note", "")):
                add(f"reported.{q}.note", "(committed text)", "(changed text)", "equal")
    return pd.DataFrame(rows, columns=DRIFT_COLUMNS)
