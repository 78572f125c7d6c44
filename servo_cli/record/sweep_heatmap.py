"""A sweep over a dense grid of two numeric fields as heat maps, one panel per run.

``servo_cli.record.sweep_files`` writes them beside the small multiples of
``servo_cli.record.sweep_plots``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.collections import QuadMesh
from matplotlib.colors import Colormap
from numpy.typing import NDArray

from servo_cli.kinds import registry
from servo_cli.record.sweep_plots import SWITCHED_OFF, field_unit, run_labels, short
from servo_cli.spec.loading import value_at
from servo_cli.spec.schema import ExperimentSpec, resolved


def plot_heatmap(
    summary: pd.DataFrame,
    x: str,
    y: str,
    metric: str,
    title: str,
    spec: ExperimentSpec | None = None,
) -> plt.Figure:
    """The mean of ``metric`` over the grid of two swept fields, one panel per run.

    Cells are the grid points (not interpolated; unevenly spaced values, such as a log range,
    get a labelled cell each); a metric that is not finite is a grey hatched cell, named; a
    verdict (0 and 1) two named colours; the committed spec's values of both fields, where
    numbers, a white cross. Panels are titled with the runs' labels (``run_labels``).
    """
    runs = list(dict.fromkeys(summary["run"]))
    labels = run_labels(spec, (x, y))
    ncols = min(len(runs), 2)
    nrows = -(-len(runs) // ncols)
    fig, axes = plt.subplots(
        nrows,
        ncols,
        squeeze=False,
        layout="constrained",
        figsize=(4.3 * ncols + 1.0, 3.8 * nrows + 0.6),
    )
    for ax in axes.flat[len(runs) :]:
        ax.set_visible(False)
    means = summary[f"{metric}.mean"].to_numpy(dtype=float)
    finite = means[np.isfinite(means)]
    boolean = finite.size > 0 and bool(np.isin(finite, (0.0, 1.0)).all())
    lo, hi = (
        (0.0, 1.0) if boolean or not finite.size else (float(finite.min()), float(finite.max()))
    )
    cmap = plt.get_cmap("RdYlGn" if boolean else "viridis", 2 if boolean else None)
    cmap = cmap.with_extremes(bad="0.85")
    for ax, run in zip(axes.flat, runs, strict=False):
        image = _heat_panel(ax, summary[summary["run"] == run], x, y, metric, spec, cmap, lo, hi)
        ax.set_title(labels.get(run, run))
    bar = fig.colorbar(image, ax=axes.flat[len(runs) - 1])  # one scale for every panel
    if boolean:
        bar.set_ticks([0.25, 0.75], labels=["no (0)", "yes (1)"])
    unit = registry.metric_unit(metric)
    bar.set_label(f"{metric} [{unit}]" if unit and not boolean else metric)
    fig.suptitle(title)
    return fig


def _heat_panel(
    ax: Axes,
    sub: pd.DataFrame,
    x: str,
    y: str,
    metric: str,
    spec: ExperimentSpec | None,
    cmap: Colormap,
    lo: float,
    hi: float,
) -> QuadMesh:
    """Draw one run's grid of cells; return its mesh (for the colour bar)."""
    ax.grid(False)
    xs, ys = sorted(sub[x].unique()), sorted(sub[y].unique())
    table = sub.pivot_table(index=y, columns=x, values=f"{metric}.mean", dropna=False)
    values = np.ma.masked_invalid(table.reindex(index=ys, columns=xs).to_numpy(dtype=float))
    (cx, rx), (cy, ry) = _cells(xs), _cells(ys)
    ax.set_facecolor("0.85")
    ex, ey = _edges(cx), _edges(cy)
    image = ax.pcolormesh(ex, ey, values, cmap=cmap, vmin=lo, vmax=hi, shading="flat")
    for ranked, c, v, axis, f in ((rx, cx, xs, ax.xaxis, x), (ry, cy, ys, ax.yaxis, y)):
        if ranked:
            axis.set_ticks(c, labels=[_tick(f, u) for u in v])
    missing = np.argwhere(values.mask) if np.ma.is_masked(values) else np.zeros((0, 2), int)
    for i, j in missing:
        ax.add_patch(
            plt.Rectangle(
                (ex[j], ey[i]),
                ex[j + 1] - ex[j],
                ey[i + 1] - ey[i],
                fill=False,
                hatch="//",
                lw=0,
                color="0.5",
            )
        )
    if len(missing):
        ax.plot([], [], "s", color="0.85", mec="0.5", label="not finite (no value)")
    if spec is not None:
        at = [
            float(c[v.index(a)]) if r and a in v else a  # a ranked field: its cell
            for a, c, v, r in zip(
                [value_at(resolved(spec), f) for f in (x, y)],
                (cx, cy),
                (xs, ys),
                (rx, ry),
                strict=True,
            )
        ]
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in at):
            ax.plot(*at, "wX", ms=10, mec="k", label=f"{spec.id} as committed")
    ax.set_xlabel(_axis_label(spec, x))
    ax.set_ylabel(_axis_label(spec, y))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper right")
    return image


def _tick(field: str, value: object) -> str:
    """A ranked cell's tick: the value, and what 0 of a rig effect means."""
    if field in SWITCHED_OFF and value == 0:
        return f"0 ({SWITCHED_OFF[field].split(' (')[0]})"
    return short(value)


def _cells(values: list[object]) -> tuple[NDArray[np.float64], bool]:
    """Cell centres of a grid: its values if evenly spaced, else their ranks, and which."""
    v = np.asarray(values, dtype=float)
    if v.size < 3 or np.diff(v).max() <= 1.5 * np.diff(v).min():
        return v, False
    return np.arange(v.size, dtype=float), True  # 0, 2000, 8000, 20000 counts: equal cells


def _edges(values: NDArray[np.float64]) -> NDArray[np.float64]:
    """Cell edges around grid values: midpoints between them, half a step beyond the ends."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = 0.5 * (v[1:] + v[:-1])
    return np.concatenate(([v[0] - (mid[0] - v[0])], mid, [v[-1] + (v[-1] - mid[-1])]))


def _axis_label(spec: ExperimentSpec | None, field: str) -> str:
    unit = field_unit(spec, field) if spec is not None else ""
    return f"{field} [{unit}]" if unit else field
