"""Sweep results on disk: batch files, their collection, the summary table and its plots.

``servo_cli.record.sweeps`` computes the rows; this module persists them (each batch atomically, so
an interrupted sweep resumes at the first missing batch) and writes one plot per metric
(``servo_cli.record.sweep_plots`` draws them).
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import pandas as pd

from servo_cli.errors import ServoError
from servo_cli.record.files import atomic_write
from servo_cli.record.outputs import STYLE, _save, write_csv
from servo_cli.record.sweep_heatmap import plot_heatmap
from servo_cli.record.sweep_plots import SWEEP_STYLE, plot_sweep
from servo_cli.spec.schema import ExperimentSpec

if TYPE_CHECKING:
    from servo_cli.record.sweeps import Vary


def batch_path(out: Path, batch: int) -> Path:
    """Return the file of one finished sweep batch."""
    return out / "batches" / f"batch_{batch:05d}.csv"


MARKER = "sweep.json"
"""A sweep folder's record: the sweep's key, its number of batches, and the files it wrote."""


def _marker(out: Path) -> dict[str, Any] | None:
    try:
        record = json.loads((out / MARKER).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or not isinstance(record.get("key"), str):
        return None
    return record


def check_sweep_folder(out: Path) -> None:
    """Refuse, in one line, a sweep folder that holds anything a sweep did not write.

    A sweep may write into a missing or empty folder, or into one whose ``sweep.json`` is a
    sweep's and which holds only that record, its ``batches/`` (batch files only) and the
    files the record lists (its tables and plots).

    Raises
    ------
    ServoError
        ``out`` is a symbolic link or a file, or holds the user's files (named).
    """
    if out.is_symlink():
        raise ServoError(f"{out}: is a symbolic link; name the folder it points to, or another")
    if out.exists() and not out.is_dir():
        raise ServoError(f"{out}: exists and is not a folder")
    if not out.is_dir() or not any(out.iterdir()):
        return
    record = _marker(out)
    ours = {MARKER, "batches", *(record.get("files", []) if record else [])}
    foreign = sorted(p.name for p in out.iterdir() if record is None or p.name not in ours)
    batches = out / "batches"
    if record is not None and batches.is_dir():
        batch = re.compile(r"batch_\d{5}\.csv")
        foreign += sorted(
            f"batches/{p.name}"
            for p in batches.iterdir()
            if not (p.is_file() and batch.fullmatch(p.name))
        )
    if foreign:
        raise ServoError(
            f"{out}: holds files that are not a servo sweep ({', '.join(foreign)}); name a new "
            "or empty folder, or move them away"
        )


def pending_batches(out: Path, key: str, n_batches: int) -> list[int]:
    """Return the batches a sweep still has to run, resetting ``out`` if it holds another sweep.

    ``out/sweep.json`` records the sweep's key; batches already written for the same key are
    finished (each batch file is written atomically) and are not run again. Call
    ``check_sweep_folder`` first: only a sweep's own files are removed.
    """
    record = _marker(out)
    if record is None or record.get("key") != key:
        for old in (out / "batches").glob("batch_*.csv"):
            old.unlink()
        files = record.get("files", []) if record else []  # still there, until replaced
        text = json.dumps({"key": key, "n_batches": n_batches, "files": files}, indent=2)
        atomic_write(out / MARKER, lambda p: p.write_text(text + "\n"))
    return [b for b in range(n_batches) if not batch_path(out, b).is_file()]


def collect_batches(out: Path, n_batches: int) -> pd.DataFrame:
    """Read all batch files of a finished sweep back, in batch order."""
    return pd.concat([pd.read_csv(batch_path(out, b)) for b in range(n_batches)], ignore_index=True)


def write_sweep(
    out: Path,
    rows: pd.DataFrame,
    summary: pd.DataFrame,
    x: str,
    metrics: list[str],
    title: str,
    spec: ExperimentSpec | None = None,
    varies: Sequence[Vary] = (),
) -> list[Path]:
    """Write a sweep's run table, summary and plots into ``out``; return the paths.

    ``varies`` (the sweep's fields) tell the plots the order of list values and the log ranges.

    Plots of metrics this sweep does not draw (left by an earlier definition of the same
    sweep, and listed in its ``sweep.json``) are removed, so the folder shows this sweep only;
    ``sweep.json`` then lists the files written.
    """
    fields = list(summary.columns[: summary.columns.get_loc("n")])
    fields.remove("run")
    grid = len(fields) == 2 and all(  # two numeric fields of three or more values each
        summary[f].nunique() >= 3
        and pd.api.types.is_numeric_dtype(summary[f])
        and not pd.api.types.is_bool_dtype(summary[f])
        for f in fields
    )
    wanted = {f"{metric}{kind}.png" for metric in metrics for kind in ("", ".heatmap")[: 1 + grid]}
    record = _marker(out) or {}
    for name in record.get("files", []):
        if name.endswith(".png") and name not in wanted:
            (out / name).unlink(missing_ok=True)
    paths = [out / "runs.csv", out / "summary.csv"]
    write_csv(rows, paths[0])
    write_csv(summary, paths[1])
    with plt.rc_context(STYLE | SWEEP_STYLE):
        for metric in metrics:
            path = out / f"{metric}.png"
            _save(plot_sweep(summary, x, metric, f"{title}: {metric}", spec, varies), path)
            paths.append(path)
            if grid:  # a dense grid of two fields: the whole grid at a glance, too
                path = out / f"{metric}.heatmap.png"
                y = fields[1] if fields[0] == x else fields[0]
                _save(plot_heatmap(summary, x, y, metric, f"{title}: {metric}", spec), path)
                paths.append(path)
    if record:
        text = json.dumps(record | {"files": sorted(p.name for p in paths)}, indent=2)
        atomic_write(out / MARKER, lambda p: p.write_text(text + "\n"))
    return paths
