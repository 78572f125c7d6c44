"""A fresh run against the committed results: every metric and reported row that moved.

Two levels, chosen per experiment by ``level``:

* **The machine that wrote the results** (the fingerprint id in its ``manifest.json``,
  ``servo_cli.record.machine``). The runs are deterministic (the same spec and seed give
  byte-identical CSV files), so the allowed drift is tiny: relative ``RTOL`` = 1e-9 of the larger
  magnitude, which covers the ten significant digits the CSV files keep (rounding the last digit
  moves a value by at most 5e-10 relative). Values below ``ATOL`` in magnitude (residuals of
  converged solvers, 1e-13 and below, whose last bits are noise) are compared absolutely. Notes must
  be equal to the character.
* **Another machine.** Each number is held to its measured cross-machine tolerance
  (``servo_cli.verify.tolerance``, stored in ``results/tolerance/EXP.json``); statuses must be equal
  and notes equal in their words (numbers aside: they are held through the metrics they print).

``servo check`` and ``tests/test_drift.py`` both call ``drift``.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from servo_cli.record.files import is_complete
from servo_cli.verify.tolerance import RTOL, Tolerances, allowed, words

DRIFT_COLUMNS = ["experiment", "what", "committed", "now", "allowed"]


def _read(path: Path) -> pd.DataFrame | None:
    try:
        return pd.read_csv(path, keep_default_na=True)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None


def _moved(committed: float, now: float, limit: float) -> bool:
    """Whether ``now`` left ``committed`` by more than ``limit`` (NaN on one side alone: moved)."""
    if math.isnan(committed) and math.isnan(now):
        return False
    if committed == now:  # equal infinities too
        return False
    return not abs(now - committed) <= limit


def drift(
    exp_id: str, committed: Path, fresh: Path, tolerances: Tolerances | None = None
) -> pd.DataFrame:
    """Return every number or status of ``fresh`` that differs from ``committed``.

    Parameters
    ----------
    exp_id : str
        Experiment id, for the table.
    committed, fresh : pathlib.Path
        Results folders (``metrics.csv`` and ``comparison.csv`` are compared).
    tolerances : Tolerances, optional
        Cross-machine tolerances (another machine); None holds every number to ``allowed``
        and every note to the character (the machine that wrote ``committed``).

    Returns
    -------
    pandas.DataFrame
        ``DRIFT_COLUMNS``; one row per metric whose value moved beyond ``allowed``, per metric
        that appeared or vanished, per reported quantity whose value, status or note changed,
        and one row if the committed files are missing. Empty when nothing moved.
    """
    rows: list[dict[str, object]] = []

    def add(what: str, old: object, new: object, limit: object = "") -> None:
        rows.append(
            {"experiment": exp_id, "what": what, "committed": old, "now": new, "allowed": limit}
        )

    if not is_complete(committed):
        add("manifest.json", "incomplete or missing", "", "a finished run")
    frames = {}
    for name in ("metrics", "comparison"):
        old, new = _read(committed / f"{name}.csv"), _read(fresh / f"{name}.csv")
        if old is None or new is None:
            add(
                f"{name}.csv",
                "missing" if old is None else "present",
                "missing" if new is None else "present",
            )
        else:
            frames[name] = (old, new)
    if "metrics" in frames:
        old, new = (f.set_index("metric")["value"].astype(float) for f in frames["metrics"])
        for metric in sorted(set(old.index) | set(new.index)):
            if metric not in new.index or metric not in old.index:
                add(metric, old.get(metric, "absent"), new.get(metric, "absent"))
                continue
            limit = _limit(metric, old[metric], new[metric], tolerances)
            if _moved(old[metric], new[metric], limit):
                add(metric, old[metric], new[metric], f"{limit:.2g}")
    if "comparison" in frames:
        old, new = (f.set_index("quantity") for f in frames["comparison"])
        for q in sorted(set(old.index) | set(new.index)):
            if q not in new.index or q not in old.index:
                add(
                    f"reported.{q}",
                    "present" if q in old.index else "absent",
                    "present" if q in new.index else "absent",
                )
                continue
            a, b = old.loc[q], new.loc[q]
            va, vb = float(a["reproduced"]), float(b["reproduced"])
            limit = _limit(f"reported.{q}", va, vb, tolerances)
            if _moved(va, vb, limit):
                add(f"reported.{q}", a["reproduced"], b["reproduced"], f"{limit:.2g}")
            if a["status"] != b["status"]:
                add(f"reported.{q}.status", a["status"], b["status"], "equal")
            note_a, note_b = str(a.get("note", "")), str(b.get("note", ""))
            if tolerances is not None:
                note_a, note_b = words(note_a), words(note_b)
            if note_a != note_b:
                what = "equal" if tolerances is None else "equal words"
                add(f"reported.{q}.note", "(committed text)", "(changed text)", what)
    return pd.DataFrame(rows, columns=DRIFT_COLUMNS)


def _limit(name: str, committed: float, now: float, tolerances: Tolerances | None) -> float:
    """The drift allowed on ``name``: the same-machine bound, or its measured tolerance."""
    same_machine = allowed(committed, now) if math.isfinite(committed) else 0.0
    if tolerances is None:
        return same_machine
    return max(tolerances.allowed.get(name, same_machine), same_machine)


SAME, OTHER, UNMEASURED = "same", "other", "unmeasured"
"""The drift levels of ``level``: the machine that wrote the results; another machine, with
measured tolerances; another machine without a current tolerance table (held as ``SAME``)."""


def level(exp_id: str, committed: Path, results_root: Path) -> tuple[str, Tolerances | None, str]:
    """Choose the drift level for an experiment's committed results on this machine.

    Returns
    -------
    tuple
        The level (``SAME``, ``OTHER`` or ``UNMEASURED``), the tolerances to pass to ``drift``
        (None for ``SAME`` and ``UNMEASURED``), and the fingerprint id that wrote the results.

    Raises
    ------
    ServoError
        The current table is not as measured (``servo_cli.verify.tolerance.verified``).
    """
    from servo_cli.record.machine import fingerprint
    from servo_cli.record.outputs import read_manifest
    from servo_cli.verify.tolerance import path_of, verified

    record = read_manifest(committed) or {}
    machine = record.get("machine")
    wrote = str(machine.get("id", "?")) if isinstance(machine, dict) else "?"
    if wrote == fingerprint()["id"]:
        return SAME, None, wrote
    tol = verified(path_of(results_root, exp_id), committed)
    if tol is not None:
        return OTHER, tol, wrote
    return UNMEASURED, None, wrote


def level_line(levels: dict[str, tuple[str, str]]) -> str:
    """One line saying which drift level ``servo check`` used and why.

    ``levels`` maps each experiment to (its level, the fingerprint id that wrote it).
    """
    from servo_cli.record.machine import describe, fingerprint
    from servo_cli.verify.tolerance import FACTOR

    here = describe(fingerprint())
    same = [e for e, (lv, _) in levels.items() if lv == SAME]
    other = [e for e, (lv, _) in levels.items() if lv == OTHER]
    unmeasured = [e for e, (lv, _) in levels.items() if lv == UNMEASURED]
    wrote = sorted({w for lv, w in levels.values() if lv != SAME})
    parts = []
    if same:
        who = "all" if len(same) == len(levels) else ", ".join(same)
        parts.append(f"{who}: written on this machine, numbers held to relative {RTOL:g}")
    if other:
        parts.append(
            f"{', '.join(other)}: written on another machine ({', '.join(wrote)}), numbers held to "
            f"the tolerances measured in results/tolerance/ ({FACTOR:g} x the largest deviation "
            "under one-ulp perturbations and other arithmetic), statuses and note words exactly"
        )
    if unmeasured:
        parts.append(
            f"{', '.join(unmeasured)}: written on another machine with no current tolerance "
            f"table (servo tolerance), held to relative {RTOL:g}"
        )
    return f"drift: this machine is {here}; " + "; ".join(parts)


def _shape(frame: pd.DataFrame | None) -> str:
    return "missing" if frame is None else f"{len(frame)} x {len(frame.columns)}"


def sweep_drift(name: str, committed: Path, fresh: Path) -> pd.DataFrame:
    """Return every cell of a sweep's ``runs.csv`` and ``summary.csv`` that moved.

    The rows are matched in order (a sweep's rows are sorted by point, seed and run); numbers
    are held to the same-machine bound ``allowed``, anything else must be equal. Columns or rows
    that appeared or vanished are named too. ``DRIFT_COLUMNS``, ``experiment`` the sweep.
    """
    rows: list[dict[str, object]] = []
    for table in ("summary", "runs"):
        old, new = _read(committed / f"{table}.csv"), _read(fresh / f"{table}.csv")
        if (
            old is None
            or new is None
            or list(old.columns) != list(new.columns)
            or len(old) != len(new)
        ):
            rows.append(
                {
                    "experiment": name,
                    "what": f"{table}.csv",
                    "committed": _shape(old),
                    "now": _shape(new),
                    "allowed": "the same table",
                }
            )
            continue
        for column in old.columns:
            a, b = old[column], new[column]
            numeric = pd.api.types.is_numeric_dtype(a) and pd.api.types.is_numeric_dtype(b)
            for i in range(len(a)):
                if numeric:
                    va, vb = float(a.iloc[i]), float(b.iloc[i])
                    limit = allowed(va, vb) if math.isfinite(va) else 0.0
                    if not _moved(va, vb, limit):
                        continue
                elif str(a.iloc[i]) == str(b.iloc[i]):
                    continue
                rows.append(
                    {
                        "experiment": name,
                        "what": f"{table}.csv[{i}].{column}",
                        "committed": a.iloc[i],
                        "now": b.iloc[i],
                        "allowed": "equal" if not numeric else f"{limit:.2g}",
                    }
                )
    return pd.DataFrame(rows, columns=DRIFT_COLUMNS)
