"""Sweep results on disk: batch files, their collection, the summary table and its plots.

``servo_cli.record.sweeps`` computes the rows; this module persists them (each batch atomically, so
an interrupted sweep resumes at the first missing batch) and draws one plot per metric.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from numpy.typing import NDArray

from servo_cli.errors import ServoError
from servo_cli.kinds import registry
from servo_cli.record.files import atomic_write
from servo_cli.record.outputs import STYLE, _save, write_csv
from servo_cli.spec.loading import value_at
from servo_cli.spec.schema import ExperimentSpec, resolved

if TYPE_CHECKING:
    from matplotlib.typing import ColorType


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


def _short(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


FIELD_UNITS = {
    "ts": "s", "t_final": "s", "substeps": "-", "rig.dead_zone": "-", "rig.u_bound": "-",
    "rig.encoder_counts": "counts/rev", "rig.tach_noise": "of full scale",
    "rig.tach_full_scale": "rad/s", "rig.angle_noise": "rad", "controller.t1": "s",
    "controller.T": "s", "controller.M": "rad",
}  # fmt: skip
"""Units of the spec fields a sweep varies (``params.NAME`` take the parameter table's)."""


def field_unit(spec: ExperimentSpec, path: str) -> str:
    """Return the unit of spec field ``path`` for an axis label ("" if none is known)."""
    if path.startswith("params."):
        entry = _parameter_table(spec).get(path.removeprefix("params."))
        return entry.unit if entry is not None else ""
    for key, unit in FIELD_UNITS.items():
        if path == key or path.endswith("." + key):
            return unit
    return ""


def _parameter_table(spec: ExperimentSpec) -> dict:
    return dict(spec.parameter_table())


def plot_sweep(
    summary: pd.DataFrame, x: str, metric: str, title: str, spec: ExperimentSpec | None = None
) -> plt.Figure:
    """Metric against the first swept field: mean with a 5-95 % band over seeds, per run.

    A second swept field gives small multiples, one panel per value (sharing the y-axis); a
    third and further fields are named in the legend. With the spec (as committed, without the
    swept values), the axes carry units, the paper's value of a reported quantity on this
    metric is a dashed line in the run's colour, and a calibrated rig constant on the x-axis is
    marked at its calibrated value. A run the sweep leaves alone is named by its spec label; a
    run it varies by its name (its label may state the value the sweep varies), and by the
    field if the field is the run's own. The title says what is swept over which range. A point
    whose metric is not finite is a named marker at the top edge, not dropped; a verdict (only 0
    and 1) is drawn as markers on two named levels; a spread over seeds is a 5-95 % band, and a
    run whose seeds all agree says so.
    """
    others = [c for c in summary.columns[: summary.columns.get_loc("n")] if c not in (x, "run")]
    labels: dict[str, str] = {}
    if spec is not None and not spec.runs:
        labels = {spec.id: f"{spec.id}, the whole experiment at each point"}
    elif spec is not None:
        fields = (x, *others)
        every_run = any(not f.startswith("runs.") for f in fields)  # a rig or parameter field
        for r in spec.runs:
            own = [f.split(".")[-1] for f in fields if f.startswith(f"runs.{r.name}.")]
            if own:
                labels[r.name] = f"run {r.name}, its {' and '.join(own)} swept"
            elif not every_run:
                labels[r.name] = r.label  # the sweep leaves this run as its label says
    values = summary[x]
    if pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values):
        swept = f"{x} swept from {_short(values.min())} to {_short(values.max())}"
    else:
        swept = f"{x} swept over {', '.join(_short(v) for v in dict.fromkeys(values))}"
    seeds = int(summary["n"].max())
    title = f"{title}\n{swept}" + (f", {seeds} seeds per point" if seeds > 1 else "")
    means = summary[f"{metric}.mean"].to_numpy(dtype=float)
    boolean = bool(np.isin(means[np.isfinite(means)], (0.0, 1.0)).all())
    panel_field = others[0] if others else None
    panels = list(dict.fromkeys(summary[panel_field])) if panel_field else [None]
    ncols = min(len(panels), 4)
    nrows = -(-len(panels) // ncols)
    size = (7.0 if ncols == 1 else 3.6 * ncols, 4.2 + 2.6 * (nrows - 1))
    fig, axes = plt.subplots(nrows, ncols, sharey=True, squeeze=False, figsize=size,
                             layout="constrained")  # fmt: skip
    unit = registry.metric_unit(metric)
    for k, value in enumerate(panels):
        ax = axes.flat[k]
        sub = summary if panel_field is None else summary[summary[panel_field] == value]
        colours = _draw(ax, sub, x, metric, others[1:], labels, boolean)
        unit = _marks(ax, spec, sub, x, metric, colours, unit)
        if panel_field is not None:
            panel_unit = field_unit(spec, panel_field) if spec is not None else ""
            shown_unit = f" {panel_unit}" if panel_unit not in ("", "-") else ""
            ax.set_title(f"{panel_field} = {_short(value)}{shown_unit}", fontsize=8)
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    if boolean:  # a verdict (holds, settled): two levels, named
        axes[0, 0].set_yticks([0.0, 1.0], ["no (0)", "yes (1)"])
        axes[0, 0].set_ylim(-0.25, 1.25)
        unit = ""
    x_unit = field_unit(spec, x) if spec is not None else ""
    for ax in axes[-1]:
        ax.set_xlabel(f"{x} [{x_unit}]" if x_unit else x)
    for ax in axes[:, 0]:
        ax.set_ylabel(f"{metric} [{unit}]" if unit else metric)
    # below the plots: a legend inside one covers points wherever the curves go
    handles, names = axes.flat[len(panels) - 1].get_legend_handles_labels()
    ncol = 1 if max(map(len, names), default=0) > 45 * ncols else 2  # long entries: one column
    fig.legend(handles, names, loc="outside lower center", ncol=ncol, fontsize=7, frameon=False)
    if panel_field is None:
        axes[0, 0].set_title(title)
    else:
        fig.suptitle(title)
    return fig


def _draw(ax: Axes, summary: pd.DataFrame, x: str, metric: str, others: list[str],
          labels: dict[str, str], boolean: bool) -> dict[str, ColorType]:  # fmt: skip
    """Draw one line (and band) per run and value of ``others``; return each run's colour."""
    colours: dict[str, ColorType] = {}
    for key, grp in summary.groupby(["run", *others], sort=False):
        key = key if isinstance(key, tuple) else (key,)
        pairs = zip(others, key[1:], strict=True)
        run = labels.get(str(key[0]), str(key[0]))
        label = ", ".join([run, *(f"{o} = {_short(v)}" for o, v in pairs)])
        grp = grp.sort_values(x)
        mean = grp[f"{metric}.mean"]
        style: dict[str, Any] = (
            {"ls": "none", "marker": "s", "ms": 6} if boolean else {"marker": "o", "ms": 3}
        )
        n = int(grp["n"].max())
        spread = grp[f"{metric}.std"].to_numpy(dtype=float)
        if n > 1 and not boolean and not np.any(np.nan_to_num(spread) > 0.0):
            label += f" (all {n} seeds the same: no spread)"
        line = ax.plot(grp[x], mean, label=label, **style)[0]
        colours.setdefault(str(key[0]), line.get_color())
        missing = grp[x][~np.isfinite(mean.to_numpy(dtype=float))]
        if len(missing):  # at the top edge of the axes, named, not at a value it does not have
            edge = ax.get_xaxis_transform()
            ax.plot(missing, np.full(len(missing), 0.97), "^", color=line.get_color(), ms=7,
                    transform=edge, clip_on=False,
                    label=f"{run}: not finite (inf: never settled), at the top edge")  # fmt: skip
        flat = int(np.sum(np.nan_to_num(spread) == 0.0))
        if n > 1 and not boolean and flat < len(spread):
            note = f", no spread at {flat} of {len(spread)} points" if flat else ""
            ax.fill_between(grp[x], grp[f"{metric}.q05"], grp[f"{metric}.q95"],
                            color=line.get_color(), alpha=0.2,
                            label=f"{run}: 5-95 % of {n} seeds{note}")  # fmt: skip
    return colours


def _marks(ax: Axes, spec: ExperimentSpec | None, summary: pd.DataFrame, x: str, metric: str,
           colours: dict[str, ColorType], unit: str) -> str:  # fmt: skip
    """Draw the paper's values and a calibrated constant; return the metric's unit."""
    if spec is None:
        return unit
    runs_shown = set(summary["run"])
    for name, rep in spec.reported.items():
        run_name, _, metric_name = rep.metric.partition(".")
        whole = not spec.runs and rep.metric == metric  # a spec without runs: full names
        if whole or (metric_name == metric and run_name in runs_shown):
            colour = colours.get(spec.id if whole else run_name, "k")
            ax.axhline(rep.paper, color=colour, ls="--", lw=1.0,
                       label=f"paper: {name} = {rep.paper:g} {rep.unit}")  # fmt: skip
            unit = unit or ("" if rep.unit == "claim" else rep.unit)
    constant = x.removeprefix("rig.")
    if x.startswith("rig.") and constant in spec.rig.calibrated:
        ax.axvline(getattr(spec.rig, constant), color="0.3", ls=":", lw=1.2,
                   label=f"calibrated {x} = {getattr(spec.rig, constant):g}")  # fmt: skip
        return unit
    value = value_at(resolved(spec), x)  # where the experiment itself stands
    if isinstance(value, int | float) and not isinstance(value, bool):
        ax.axvline(value, color="0.3", ls="-.", lw=1.0,
                   label=f"{spec.id} as committed: {x} = {value:g}")  # fmt: skip
    return unit


def write_sweep(out: Path, rows: pd.DataFrame, summary: pd.DataFrame, x: str,
                metrics: list[str], title: str,
                spec: ExperimentSpec | None = None) -> list[Path]:  # fmt: skip
    """Write a sweep's run table, summary and plots into ``out``; return the paths.

    Plots of metrics this sweep does not draw (left by an earlier definition of the same
    sweep, and listed in its ``sweep.json``) are removed, so the folder shows this sweep only;
    ``sweep.json`` then lists the files written.
    """
    fields = list(summary.columns[: summary.columns.get_loc("n")])
    fields.remove("run")
    grid = len(fields) == 2 and all(  # two numeric fields of three or more values each
        summary[f].nunique() >= 3 and pd.api.types.is_numeric_dtype(summary[f])
        and not pd.api.types.is_bool_dtype(summary[f])
        for f in fields
    )  # fmt: skip
    wanted = {f"{metric}{kind}.png" for metric in metrics for kind in ("", ".heatmap")[: 1 + grid]}
    record = _marker(out) or {}
    for name in record.get("files", []):
        if name.endswith(".png") and name not in wanted:
            (out / name).unlink(missing_ok=True)
    paths = [out / "runs.csv", out / "summary.csv"]
    write_csv(rows, paths[0])
    write_csv(summary, paths[1])
    with plt.rc_context(STYLE):
        for metric in metrics:
            path = out / f"{metric}.png"
            _save(plot_sweep(summary, x, metric, f"{title}: {metric}", spec), path)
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


def plot_heatmap(
    summary: pd.DataFrame, x: str, y: str, metric: str, title: str,
    spec: ExperimentSpec | None = None,
) -> plt.Figure:  # fmt: skip
    """The mean of ``metric`` over the grid of two swept fields, one panel per run.

    Cells are the grid points (not interpolated; unevenly spaced values get a labelled cell
    each); a metric that is not finite is a grey hatched cell, named; a verdict (0 and 1) two
    named colours; the committed spec's values of both fields, where numbers, a white cross.
    """
    runs = list(dict.fromkeys(summary["run"]))
    labels = {r.name: r.label for r in spec.runs} if spec is not None and spec.runs else {}
    ncols = min(len(runs), 3)
    nrows = -(-len(runs) // ncols)
    fig, axes = plt.subplots(nrows, ncols, squeeze=False,
                             figsize=(4.4 * ncols + 1.0, 3.6 * nrows + 0.4))  # fmt: skip
    for ax in axes.flat[len(runs) :]:
        ax.set_visible(False)
    means = summary[f"{metric}.mean"].to_numpy(dtype=float)
    finite = means[np.isfinite(means)]
    boolean = finite.size > 0 and bool(np.isin(finite, (0.0, 1.0)).all())
    lo, hi = (
        (0.0, 1.0) if boolean or not finite.size else (float(finite.min()), float(finite.max()))
    )
    unit = registry.metric_unit(metric)
    for ax, run in zip(axes.flat, runs, strict=False):
        ax.grid(False)
        sub = summary[summary["run"] == run]
        xs, ys = sorted(sub[x].unique()), sorted(sub[y].unique())
        table = sub.pivot_table(index=y, columns=x, values=f"{metric}.mean", dropna=False)
        table = table.reindex(index=ys, columns=xs)
        values = np.ma.masked_invalid(table.to_numpy(dtype=float))
        (cx, rx), (cy, ry) = _cells(xs), _cells(ys)
        cmap = plt.get_cmap("RdYlGn" if boolean else "viridis", 2 if boolean else None)
        cmap = cmap.with_extremes(bad="0.85")
        ax.set_facecolor("0.85")
        ex, ey = _edges(cx), _edges(cy)
        image = ax.pcolormesh(ex, ey, values, cmap=cmap, vmin=lo, vmax=hi, shading="flat")
        for ranked, c, v, axis in ((rx, cx, xs, ax.xaxis), (ry, cy, ys, ax.yaxis)):
            if ranked:
                axis.set_ticks(c, labels=[_short(u) for u in v])
        missing = np.argwhere(values.mask) if np.ma.is_masked(values) else np.zeros((0, 2), int)
        for i, j in missing:
            ax.add_patch(plt.Rectangle((ex[j], ey[i]), ex[j + 1] - ex[j], ey[i + 1] - ey[i],
                                       fill=False, hatch="//", lw=0, color="0.5"))  # fmt: skip
        if len(missing):
            ax.plot([], [], "s", color="0.85", mec="0.5", label="not finite (no value)")
        if spec is not None:
            at = [float(c[v.index(a)]) if r and a in v else a  # a ranked field: its cell
                  for a, c, v, r in zip([value_at(resolved(spec), f) for f in (x, y)],
                                        (cx, cy), (xs, ys), (rx, ry), strict=True)]  # fmt: skip
            if all(isinstance(v, int | float) and not isinstance(v, bool) for v in at):
                ax.plot(*at, "wX", ms=10, mec="k", label=f"{spec.id} as committed")
        ax.set_title(labels.get(run, run), fontsize=8)
        ax.set_xlabel(_axis_label(spec, x))
        ax.set_ylabel(_axis_label(spec, y))
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper right", fontsize=7)
    bar = fig.colorbar(image, ax=axes.flat[len(runs) - 1])  # one scale for every panel
    if boolean:
        bar.set_ticks([0.25, 0.75], labels=["no (0)", "yes (1)"])
    bar.set_label(f"{metric} [{unit}]" if unit and not boolean else metric)
    fig.suptitle(title)
    return fig


def _cells(values: list[Any]) -> tuple[NDArray[np.float64], bool]:
    """Cell centres of a grid: its values if evenly spaced, else their ranks, and which."""
    v = np.asarray(values, dtype=float)
    if v.size < 3 or np.diff(v).max() <= 1.5 * np.diff(v).min():
        return v, False
    return np.arange(v.size, dtype=float), True  # 0, 2000, 8000, 20000 counts: equal cells


def _edges(values: Any) -> NDArray[np.float64]:
    """Cell edges around grid values: midpoints between them, half a step beyond the ends."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate(([v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]))


def _axis_label(spec: ExperimentSpec | None, field: str) -> str:
    unit = field_unit(spec, field) if spec is not None else ""
    return f"{field} [{unit}]" if unit else field
