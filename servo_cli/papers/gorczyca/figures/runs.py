"""Paper A's figures (Figs. 3-6 and the g characteristic), drawn for ``servo_cli.record.outputs``.

Each function takes the result and its ``[[plots]]`` entry and returns a matplotlib figure;
the report applies its style and saves it. Physics comes from the spec as run (its parameter
table with overrides), never from module constants.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from servo_cli.kinds.context import Result
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS_PRINTED
from servo_cli.papers.gorczyca.phase_plane import switching_curve
from servo_cli.papers.gorczyca.plants import g_static, linear_model, nonlinear_model
from servo_cli.spec.plots import PlotSpec


def _labels(result: Result) -> dict[str, str]:
    return {r.name: r.label for r in result.spec.runs}


def state_axes(title: str, measured: bool = False) -> tuple[plt.Figure, np.ndarray]:
    """Return the papers' trajectory figure: angle, velocity and the applied u against t.

    ``measured`` labels the rows as the rig's readings y1 (encoder), y2 (tachogenerator)
    rather than the states x1, x2.
    """
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7.0, 7.2))
    labels = (
        ("y1 [rad]\n(encoder)", "y2 [rad/s]\n(tachogenerator)", "u [-]\n(applied)")
        if measured
        else ("x1 [rad]", "x2 [rad/s]", "u [-] (applied)")
    )
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
    axes[2].set_xlabel("t [s]")
    axes[0].set_title(title)
    return fig, axes


MARK_STYLES = (("k", "X"), ("C3", "P"), ("C2", "D"), ("C4", "s"))
"""Colour and marker of the paper's values on a figure, one per mark (distinct, in the legend)."""


def _final_approach(
    ax: plt.Axes, ts: list[float], angles: list[float], x1f: float, steady: bool
) -> None:
    """An inset of ``ax`` zoomed on the marks at (ts, angles) near the target x1f."""
    inset = ax.inset_axes((0.56, 0.15, 0.42, 0.5))  # its tick labels above the frame
    for line in ax.get_lines():
        inset.plot(
            *line.get_data(),
            color=line.get_color(),
            ls=line.get_linestyle(),
            marker=line.get_marker(),
            ms=6,
            lw=line.get_linewidth(),
        )
    span = max(abs(x1f - a) for a in angles) + 0.01 * x1f
    # the marks inside the inset's frame, not on its right edge (a steady error's is at the
    # end of the run)
    inset.set_xlim(min(ts) - (1.5 if steady else 0.3), max(ts) + 0.3)
    inset.set_ylim(x1f - 1.3 * span, x1f + 0.6 * span)
    inset.tick_params(labelsize=8)
    for axis in (inset.xaxis, inset.yaxis):  # few ticks: the labels must not run together
        axis.set_major_locator(MaxNLocator(4))
    inset.set_title("final approach", fontsize=8)
    ax.indicate_inset_zoom(inset, edgecolor="0.5")


def plot_states(result: Result, plot: PlotSpec) -> plt.Figure:
    """Measured angle, velocity and applied control of the chosen runs (Figs. 4, 6 of paper A).

    The paper's values are drawn distinctly and named in the legend: a reported time as a
    vertical line through all three rows, an angle error as a point at (t, x1f (1 + e / 100)),
    a steady-state error as a level x1f (1 - e / 100) at the end. Where the figure marks angles,
    an inset zooms on the final approach, where their difference is visible.
    """
    fig, axes = state_axes(plot.title, measured=True)
    labels = _labels(result)
    x1f = result.spec.param("x1f")
    ends = []
    for name in plot.runs:
        tr = result.trajectories[name]
        keep = tr.t >= plot.t_from
        axes[0].plot(tr.t[keep], tr.y[0, keep, 0], label=labels[name])
        axes[1].plot(tr.t[keep], tr.y[0, keep, 1], label=labels[name])
        axes[2].step(tr.t[keep], tr.u[0, keep], where="post", label=labels[name])
        ends.append(tr.t[-1])
    axes[0].axhline(x1f, color="k", lw=0.8, ls=":", label="target x1f = 10π/9 rad")
    points = []  # (t, angle, colour, marker, label) of the marks on the angle
    for (colour, marker), mark in zip(MARK_STYLES, plot.marks, strict=False):
        rep = result.spec.reported[mark.quantity]
        if mark.kind == "time":
            assert result.comparison is not None  # runner.run compares
            rows = result.comparison.set_index("quantity")
            now = float(rows.loc[mark.quantity, "reproduced"])
            for i, ax in enumerate(axes):
                ax.axvline(
                    rep.paper,
                    color=colour,
                    lw=1.0,
                    ls="--",
                    label=f"paper: {mark.quantity} = {rep.paper:g} s" if i == 0 else None,
                )
                if np.isfinite(now) and abs(now - rep.paper) > 1e-3:  # the reproduced one too
                    ax.axvline(
                        now,
                        color=colour,
                        lw=0.9,
                        ls="-",
                        alpha=0.6,
                        label=f"reproduced: {mark.quantity} = {now:.3g} s" if i == 0 else None,
                    )
        elif mark.kind == "angle_error":
            assert mark.t is not None  # the spec refuses an angle_error mark without t
            label = f"paper: {mark.quantity} = {rep.paper:g} % at t = {mark.t:g} s"
            points.append((mark.t, x1f * (1 + rep.paper / 100), colour, marker, label))
        else:  # steady_error: a magnitude, drawn short of the target
            t_end = mark.t if mark.t is not None else max(ends)
            label = f"paper: {mark.quantity} = {rep.paper:g} %, drawn short of x1f"
            points.append((t_end, x1f * (1 - rep.paper / 100), colour, marker, label))
    for t, angle, colour, marker, label in points:
        axes[0].plot([t], [angle], marker=marker, color=colour, ls="none", ms=8, label=label)
    if points:
        steady = any(m.kind == "steady_error" for m in plot.marks)
        _final_approach(axes[0], [p[0] for p in points], [p[1] for p in points], x1f, steady)
    # marks at the end of a run sit inside the frame, not on its edge
    start = min(result.trajectories[n].t[0] for n in plot.runs)
    axes[0].set_xlim(start, max(ends) + 0.08 * (max(ends) - start))
    # below the plots, outside the data: every row of a run has traces where a legend could go
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="outside lower center", ncol=2, frameon=False)
    fig.suptitle(axes[0].get_title())
    axes[0].set_title("")
    return fig


def plot_phase_plane(result: Result, plot: PlotSpec) -> plt.Figure:
    """Switching curve (bold) and optimal trajectories in the z-plane (Fig. 3 of paper A)."""
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    lin = linear_model(result.spec.param_values())
    x1f = result.spec.param("x1f")
    v = 0.999 * lin.b / -lin.a
    z2 = np.linspace(-v, v, 801)
    ax.plot(switching_curve(z2, lin.a, lin.b), z2, "k", lw=3.0, label="switching curve z1 = φ(z2)")
    for name in plot.runs:
        tr = result.trajectories[name]
        ax.plot(tr.x[0, :, 0] - x1f, tr.x[0, :, 1], label=_labels(result)[name])
    ax.plot([0.0], [0.0], "ko", ms=4)
    ax.set_xlabel("z1 = x1 - x1f [rad]")
    ax.set_ylabel("z2 = x2 [rad/s]")
    ax.set_ylim(-v, v)
    ax.legend(loc="lower left")
    ax.set_title(plot.title)
    return fig


def plot_errors(result: Result, plot: PlotSpec) -> plt.Figure:
    """eps1 and eps2, nominal simulation minus rig, for t >= t_from (Fig. 5 of paper A)."""
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7.0, 5.0))
    errors = result.tables["errors"]
    labels = _labels(result)
    for pair, grp in errors.groupby("pair", sort=False):
        keep = grp["t [s]"] >= plot.t_from
        rig = pair.split(" - ")[1]
        label = f"model minus {labels.get(rig, rig)}"
        axes[0].plot(grp["t [s]"][keep], grp["eps1 [rad]"][keep], label=label)
        axes[1].plot(grp["t [s]"][keep], grp["eps2 [rad/s]"][keep], label=label)
    for ax in axes:
        ax.axhline(0.0, color="k", lw=0.8)
    axes[0].set_ylabel("ε1 = x1 (model) - y1 (rig) [rad]")
    axes[1].set_ylabel("ε2 = x2 (model) - y2 (rig) [rad/s]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(loc="upper left")
    axes[0].set_title(plot.title)
    return fig


def plot_g(result: Result, plot: PlotSpec) -> plt.Figure:
    """The inverted static characteristic u = g(x2) of Eqs. (6)-(8), printed and as run.

    "As run" is Table 1 with the spec's a7+ (``params.a7p``; the sign-corrected value by
    default), so an override shows in the figure.
    """
    fig, ax = plt.subplots()
    x2 = np.linspace(-4.5, 4.5, 1801)
    x2 = x2[x2 != 0.0]
    neg, pos = x2[x2 < 0], x2[x2 > 0]
    a_plus = nonlinear_model(result.spec.param_values()).a_plus  # a7+ as the spec sets it
    corrected = g_static(x2, A_MINUS, a_plus)
    corrected_sign = a_plus[6] == -A_PLUS_PRINTED[6]
    label = f"g(x2), Table 1 with a7+ = {a_plus[6]:.6g}" + (
        " (printed sign corrected)" if corrected_sign else " (the spec's)"
    )
    ax.plot(neg, corrected[x2 < 0], "C0", label=label)
    ax.plot(pos, corrected[x2 > 0], "C0")
    printed = g_static(pos, A_MINUS, A_PLUS_PRINTED)
    top = 1.3
    ax.plot(pos, printed, "C3--", label="g(x2), a+ column as printed")
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.axhline(-1.0, color="k", lw=0.8, ls=":", label="|u| = 1: top speed where g crosses it")
    ax.set_ylim(-top, top)
    # the printed curve leaves the frame: say where, and what it would mean
    rising = pos[printed < top]
    exit_x = float(rising.max()) if rising.size else float(pos[0])
    speed = float(pos[np.argmax(printed >= 1.0)])
    at_one = float(g_static(np.array([1.0]), A_MINUS, A_PLUS_PRINTED)[0])
    # in the empty upper left (x2 < 0, u > 0), the legend in the empty lower right: neither
    # covers a curve, and the text stays inside the frame
    ax.annotate(
        f"as printed: g = 1 at x2 = {speed:.3g} rad/s (the top speed),\n"
        f"g(1 rad/s) = {at_one:.3g}; off the scale from x2 = {exit_x:.2g} rad/s",
        xy=(exit_x, top),
        xytext=(0.03, 0.7),
        textcoords="axes fraction",
        ha="left",
        va="center",
        fontsize=8,
        color="C3",
        arrowprops={"arrowstyle": "->", "color": "C3", "lw": 0.8},
    )
    ax.set_xlabel("x2 [rad/s]")
    ax.set_ylabel("u = g(x2) [-]")
    ax.legend(loc="lower right")
    ax.set_title(plot.title)
    return fig
