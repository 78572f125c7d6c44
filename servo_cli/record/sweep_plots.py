"""Sweep plots: a metric against the swept fields, as lines or categories, and as a heat map.

``servo_cli.record.sweep_files`` writes them; this module only draws. A log range is drawn on a log
axis, a list of words as categories in the order given; every series has its own colour, marker
and line style (two series with equal values stay visible), and every mark is named in one
legend below the panels, in the words of the spec (run labels, units).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.axes import Axes

from servo_cli.kinds import registry
from servo_cli.record.sweeps import Vary
from servo_cli.spec.loading import value_at
from servo_cli.spec.schema import ExperimentSpec, resolved

if TYPE_CHECKING:
    from matplotlib.artist import Artist
    from matplotlib.typing import RcKeyType

SWEEP_STYLE: dict[RcKeyType, int] = {
    "figure.dpi": 130,
    "font.size": 10,
    "legend.fontsize": 9,
    "axes.titlesize": 10,
    "figure.titlesize": 11,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
}
"""Beside ``outputs.STYLE``: sweep plots about 1100-1250 px wide, no text under 9 pt (16 px)."""

FIELD_UNITS = {
    "ts": "s",
    "t_final": "s",
    "substeps": "-",
    "rig.dead_zone": "-",
    "rig.u_bound": "-",
    "rig.encoder_counts": "counts/rev",
    "rig.tach_noise": "of full scale",
    "rig.tach_full_scale": "rad/s",
    "rig.angle_noise": "rad",
    "controller.t1": "s",
    "controller.T": "s",
    "controller.M": "rad",
}
"""Units of the spec fields a sweep varies (``params.NAME`` take the parameter table's)."""

SWITCHED_OFF = {
    "rig.encoder_counts": "ideal encoder (the true angle)",
    "rig.dead_zone": "no dead zone",
    "rig.tach_noise": "no tachogenerator noise",
    "rig.angle_noise": "no angle noise",
    "rig.load_torque": "no load torque",
}
"""What 0 means for a rig effect (``RigSpec``: each is switched off by 0)."""

Key = tuple[object, ...]
"""A series of a sweep plot: its run and the values of the third and further swept fields."""

MARKERS = ("o", "s", "D", "v", "P", "X", "<", ">", "h", "*")
LINESTYLES = ("-", "--", "-.", ":")


def short(value: object) -> str:
    """A swept value in at most four significant digits."""
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def field_unit(spec: ExperimentSpec, path: str) -> str:
    """Return the unit of spec field ``path`` for an axis label ("" if none is known)."""
    if path.startswith("params."):
        entry = dict(spec.parameter_table()).get(path.removeprefix("params."))
        return entry.unit if entry is not None else ""
    for key, unit in FIELD_UNITS.items():
        if path == key or path.endswith("." + key):
            return unit
    return ""


def value_text(spec: ExperimentSpec | None, path: str, value: object) -> str:
    """A swept value as a reader reads it: with its unit, and what 0 of a rig effect means."""
    if path in SWITCHED_OFF and value == 0 and not isinstance(value, bool):
        return f"0: {SWITCHED_OFF[path]}"
    return _with_unit(spec, path, value)


def _with_unit(spec: ExperimentSpec | None, path: str, value: object) -> str:
    unit = field_unit(spec, path) if spec is not None else ""
    return short(value) + (f" {unit}" if unit not in ("", "-") else "")


def _numeric(values: pd.Series) -> bool:
    return pd.api.types.is_numeric_dtype(values) and not pd.api.types.is_bool_dtype(values)


def run_labels(spec: ExperimentSpec | None, fields: Sequence[str]) -> dict[str, str]:
    """Each run's legend name: its spec label, saying which swept field its label states.

    A run whose own field is swept (``runs.NAME.…``), or whose label names a swept field, is
    "LABEL as committed, FIELD swept", unless its label already says "swept" (a sweep's
    ``set`` may relabel a run). A spec without runs is the whole experiment at each point.
    """
    if spec is None:
        return {}
    if not spec.runs:
        return {spec.id: f"{spec.id}, the whole experiment at each point"}
    labels = {}
    for r in spec.runs:
        own = [f.split(".")[-1] for f in fields if f.startswith(f"runs.{r.name}.")]
        named = [f for f in fields if not f.startswith("runs.") and f.split(".")[-1] in r.label]
        stated = own or named
        says = "swept" in r.label or not stated
        swept = " and ".join(stated)
        labels[r.name] = r.label if says else f"{r.label} as committed, its {swept} swept"
    return labels


def _order(summary: pd.DataFrame, field: str, given: dict[str, Vary]) -> list[object]:
    """The values of a swept field in the order the sweep gave them (else as they come)."""
    present = set(summary[field])
    if field in given:
        return [v for v in given[field].values if v in present]
    return list(dict.fromkeys(summary[field]))


def _swept(summary: pd.DataFrame, x: str, vary: Vary | None, spec: ExperimentSpec | None) -> str:
    values = summary[x]
    if not _numeric(values):
        given = {x: vary} if vary is not None else {}
        return f"{x} over {', '.join(value_text(spec, x, v) for v in _order(summary, x, given))}"
    spacing = ", log-spaced" if vary is not None and vary.log else ""
    lo, hi = (_with_unit(spec, x, v) for v in (values.min(), values.max()))
    return f"{x} swept from {lo} to {hi}{spacing}"


def _series_names(
    summary: pd.DataFrame,
    others: list[str],
    labels: dict[str, str],
    metric: str,
    spec: ExperimentSpec | None,
) -> dict[Key, tuple[str, str]]:
    """Each series' legend names over the whole sweep: its line, and its 5-95 % band.

    Notes are over all panels, so one series has one name: "(all N seeds the same: no
    spread)" where no point has a spread, else the band's ", no spread at K of P points".
    """
    names = {}
    for key, grp in summary.groupby(["run", *others], sort=False):
        key = key if isinstance(key, tuple) else (key,)
        run = labels.get(str(key[0]), str(key[0]))
        pairs = zip(others, key[1:], strict=True)
        line = ", ".join([run, *(f"{o} = {value_text(spec, o, v)}" for o, v in pairs)])
        n = int(grp["n"].max())
        spread = np.nan_to_num(grp[f"{metric}.std"].to_numpy(dtype=float))
        flat = int(np.sum(spread == 0.0))
        if n > 1 and flat == len(spread):
            line += f" (all {n} seeds the same: no spread)"
        note = f", no spread at {flat} of {len(spread)} points" if flat else ""
        names[key] = (line, f"{line}: 5-95 % of {n} seeds{note}")
    return names


def plot_sweep(
    summary: pd.DataFrame,
    x: str,
    metric: str,
    title: str,
    spec: ExperimentSpec | None = None,
    varies: Sequence[Vary] = (),
) -> plt.Figure:
    """Metric against the first swept field: mean with a 5-95 % band over seeds, per run.

    ``varies`` (the sweep's fields) give the order of list values and which ranges are log
    spaced: a log range is drawn on a log axis, values that are not numbers as categories in
    their given order (points, not joined; series side by side). A second swept field gives
    small multiples, one panel per value in its given order (sharing the y-axis); a third and
    further fields are named in the legend. With the spec (as committed, without the swept
    values), the axes carry units, the paper's value of a reported quantity on this metric is a
    dashed line in the run's colour, and a calibrated rig constant on the x-axis is marked at
    its calibrated value. Runs are named by their spec labels (``run_labels``). A point whose
    metric is not finite is a named marker at the top edge, not dropped; a verdict (only 0 and
    1) is drawn as markers on two named levels; a spread over seeds is a 5-95 % band (bars for
    categories), and a run whose seeds all agree says so. One legend below names every mark.
    """
    given = {v.path: v for v in varies}
    others = [c for c in summary.columns[: summary.columns.get_loc("n")] if c not in (x, "run")]
    names = _series_names(summary, others[1:], run_labels(spec, (x, *others)), metric, spec)
    seeds = int(summary["n"].max())
    title = f"{title}\n{_swept(summary, x, given.get(x), spec)}"
    title += f", {seeds} seeds per point" if seeds > 1 else ""
    means = summary[f"{metric}.mean"].to_numpy(dtype=float)
    boolean = bool(np.isin(means[np.isfinite(means)], (0.0, 1.0)).all())
    panel_field = others[0] if others else None
    panels = _order(summary, panel_field, given) if panel_field else [None]
    ncols = min(len(panels), 2)
    nrows = -(-len(panels) // ncols)
    fig, axes = plt.subplots(nrows, ncols, sharey=True, squeeze=False, layout="constrained")
    categories = None if _numeric(summary[x]) else _order(summary, x, given)
    unit = registry.metric_unit(metric)
    for k, value in enumerate(panels):
        ax = axes.flat[k]
        sub = summary if panel_field is None else summary[summary[panel_field] == value]
        colours = _draw(ax, sub, x, metric, others[1:], names, boolean, categories)
        unit = _marks(ax, spec, sub, x, metric, colours, unit)
        if panel_field is not None:
            ax.set_title(f"{panel_field} = {value_text(spec, panel_field, value)}")
        if x in given and given[x].log:
            ax.set_xscale("log")
        if categories is not None:
            ax.set_xticks(range(len(categories)), [value_text(spec, x, c) for c in categories])
            ax.set_xlim(-0.5, len(categories) - 0.5)
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    if boolean:  # a verdict (holds, settled): two levels, named
        axes[0, 0].set_yticks([0.0, 1.0], ["no (0)", "yes (1)"])
        axes[0, 0].set_ylim(-0.25, 1.25)
        unit = ""
    x_unit = field_unit(spec, x) if spec is not None else ""
    for ax in axes.flat[max(0, len(panels) - ncols) : len(panels)]:  # no panel below
        ax.set_xlabel(f"{x} [{x_unit}]" if x_unit else x)
    for ax in axes[:, 0]:
        ax.set_ylabel(f"{metric} [{unit}]" if unit else metric)
    rows = _legend(fig, list(axes.flat[: len(panels)]), ncols)
    fig.set_size_inches(8.5 if ncols == 1 else 9.6, 1.2 + 3.6 * nrows + 0.24 * rows)
    if panel_field is None:
        axes[0, 0].set_title(title)
    else:
        fig.suptitle(title)
    return fig


def _legend(fig: plt.Figure, axes: list[Axes], ncols: int) -> int:
    """One legend below the panels naming every mark of every panel once; return its rows.

    Below the plots: a legend inside one covers points wherever the curves go.
    """
    entries: dict[str, Artist] = {}
    for ax in axes:
        for handle, name in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(name, handle)
    ncol = 1 if max(map(len, entries), default=0) > 50 * ncols else 2  # long entries: one column
    fig.legend(
        list(entries.values()), list(entries), loc="outside lower center", ncol=ncol, frameon=False
    )
    return -(-len(entries) // ncol)


def _draw(
    ax: Axes,
    summary: pd.DataFrame,
    x: str,
    metric: str,
    others: list[str],
    names: dict[Key, tuple[str, str]],
    boolean: bool,
    categories: list[object] | None,
) -> dict[str, str]:
    """Draw one series (and its band) per run and value of ``others``; return run colours.

    Series k of the sweep has colour, marker and line style k (hollow markers, so equal
    values show both); as categories, series sit side by side around each category.
    """
    colours: dict[str, str] = {}
    series = list(names)
    for key, grp in summary.groupby(["run", *others], sort=False):
        key = key if isinstance(key, tuple) else (key,)
        k = series.index(key)
        line_name, band_name = names[key]
        colour, marker = f"C{k % 10}", MARKERS[k % len(MARKERS)]
        if categories is None:
            grp = grp.sort_values(x)
            xs = grp[x].to_numpy(dtype=float)
        else:
            grp = grp.sort_values(x, key=lambda c: c.map(categories.index))
            shift = 0.5 * min(0.12, 0.6 / len(series)) * (2 * k - len(series) + 1)
            xs = grp[x].map(categories.index).to_numpy(dtype=float) + shift
        mean = grp[f"{metric}.mean"].to_numpy(dtype=float)
        joined = categories is None and not boolean
        step = -(-len(xs) // 15) if joined else 1  # a dense line: about 15 markers, staggered
        ax.plot(
            xs,
            mean,
            color=colour,
            marker=marker,
            mfc="none",
            mew=1.3,
            ms=5 if joined else 8,
            ls=LINESTYLES[k % len(LINESTYLES)] if joined else "none",
            markevery=(k * step // len(series), step),
            label=line_name,
        )
        colours.setdefault(str(key[0]), colour)
        missing = xs[~np.isfinite(mean)]
        if len(missing):  # at the top edge of the axes, named, not at a value it does not have
            ax.plot(
                missing,
                np.full(len(missing), 0.97),
                "^",
                color=colour,
                ms=8,
                transform=ax.get_xaxis_transform(),
                clip_on=False,
                label=f"{line_name}: not finite (inf: never settled), at the top edge",
            )
        spread = np.nan_to_num(grp[f"{metric}.std"].to_numpy(dtype=float))
        if int(grp["n"].max()) > 1 and not boolean and np.any(spread > 0.0):
            lo, hi = (grp[f"{metric}.{q}"].to_numpy(dtype=float) for q in ("q05", "q95"))
            if categories is None:
                ax.fill_between(xs, lo, hi, color=colour, alpha=0.2, label=band_name)
            else:
                ax.vlines(xs, lo, hi, color=colour, lw=3, alpha=0.4, label=band_name)
    return colours


def _marks(
    ax: Axes,
    spec: ExperimentSpec | None,
    summary: pd.DataFrame,
    x: str,
    metric: str,
    colours: dict[str, str],
    unit: str,
) -> str:
    """Draw the paper's values and a calibrated constant; return the metric's unit."""
    if spec is None:
        return unit
    runs_shown = set(summary["run"])
    for name, rep in spec.reported.items():
        run_name, _, metric_name = rep.metric.partition(".")
        whole = not spec.runs and rep.metric == metric  # a spec without runs: full names
        if whole or (metric_name == metric and run_name in runs_shown):
            colour = colours.get(spec.id if whole else run_name, "k")
            ax.axhline(
                rep.paper,
                color=colour,
                ls="--",
                lw=1.0,
                label=f"paper: {name} = {rep.paper:g} {rep.unit}",
            )
            unit = unit or ("" if rep.unit == "claim" else rep.unit)
    value = value_at(resolved(spec), x)  # where the experiment itself stands
    if _numeric(summary[x]) and isinstance(value, int | float) and not isinstance(value, bool):
        if x.startswith("rig.") and x.removeprefix("rig.") in spec.rig.calibrated:
            ax.axvline(value, color="0.3", ls=":", lw=1.2, label=f"calibrated {x} = {value:g}")
        else:
            ax.axvline(
                value,
                color="0.3",
                ls="-.",
                lw=1.0,
                label=f"{spec.id} as committed: {x} = {value:g}",
            )
    return unit
