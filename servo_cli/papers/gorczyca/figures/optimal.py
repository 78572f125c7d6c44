"""Figures of paper A's optimal-control experiments (exp2, exp5), for
``servo_cli.record.outputs``."""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib.pyplot as plt

if TYPE_CHECKING:
    from servo_cli.kinds.context import Result
    from servo_cli.spec.plots import PlotSpec


def switching_function(result: Result, plot: PlotSpec) -> plt.Figure:
    """psi2(t) of the nonlinear time-optimal solution and u = sgn psi2 (Sec. 3.2, paper A)."""
    table = result.tables["optimal"]
    nl = table[table.solution == "nonlinear"]
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7.0, 5.0))
    ax1.plot(nl["t [s]"], nl["psi2 [-]"], label="ψ2(t), adjoint of Eq. (16)")
    ax1.axhline(0.0, color="k", lw=0.8)
    t1 = result.metrics["nonlinear.t1"]
    for ax in (ax1, ax2):
        ax.axvline(t1, color="0.4", ls="--", lw=0.9)
    rep = result.spec.reported.get("t1")
    if rep is not None:
        for ax in (ax1, ax2):
            ax.axvline(rep.paper, color="C3", ls=":", lw=1.2)
    ax1.set_ylabel("ψ2 [-]")
    ax1.legend(loc="best")
    ax2.step(nl["t [s]"], nl["u [-]"], where="post", label=f"u = sgn ψ2, switch at t1 = {t1:.4f} s")
    if rep is not None:
        ax2.plot([], [], color="C3", ls=":", label=f"paper: t1 = {rep.paper:g} s")
    ax2.set_ylabel("u [-]")
    ax2.set_xlabel("t [s]")
    ax2.legend(loc="best")
    ax1.set_title(plot.title)
    return fig


def time_optimal_states(result: Result, plot: PlotSpec) -> plt.Figure:
    """x1, x2 and u of the nonlinear and linear time-optimal solutions side by side."""
    from servo_cli.papers.gorczyca.figures.runs import state_axes

    table = result.tables["optimal"]
    fig, axes = state_axes(plot.title)
    for name, grp in table.groupby("solution", sort=False):
        T = result.metrics[f"{name}.T"]
        label = f"{name} model, T = {T:.4f} s"
        axes[0].plot(grp["t [s]"], grp["x1 [rad]"], label=label)
        axes[1].plot(grp["t [s]"], grp["x2 [rad/s]"], label=label)
        axes[2].step(grp["t [s]"], grp["u [-]"], where="post", label=label)
    for key, colour in (("T", "C3"), ("T_linear", "C2")):
        rep = result.spec.reported.get(key)
        if rep is not None:
            for ax in axes:
                ax.axvline(rep.paper, color=colour, ls=":", lw=1.2)
            axes[0].plot(
                [],
                [],
                color=colour,
                ls=":",
                lw=1.2,
                label=f"paper: {key} = {rep.paper:g} {rep.unit}",
            )
    axes[0].legend(loc="upper left")
    return fig


def _lq_opt(frames: dict, title: str) -> plt.Figure:
    from servo_cli.papers.gorczyca.figures.runs import state_axes

    fig, axes = state_axes(title)
    for label, (t, x1, x2, u, style) in frames.items():
        axes[0].plot(t, x1, style, label=label)
        axes[1].plot(t, x2, style, label=label)
        axes[2].step(t, u, style, where="post", label=label)
    axes[0].legend(loc="best")
    axes[0].set_xlim(0, 8)
    return fig


def quadratic_nominal(result: Result, plot: PlotSpec) -> plt.Figure:
    """Fig. 7 of paper A: saturated LQ (dashed) and optimal (solid) control, nominal model."""
    table = result.tables["nominal"]
    m = result.metrics
    frames = {}
    for name, style, label in (
        ("lq", "--", f"suboptimal LQ, S = {m['lq.S']:.2f}"),
        ("opt", "-", f"optimal (MSE), S = {m['opt.S']:.2f}"),
    ):
        g = table[table.solution == name]
        frames[label] = (g["t [s]"], g["x1 [rad]"], g["x2 [rad/s]"], g["u [-]"], style)
    return _lq_opt(frames, plot.title)


def quadratic_rig(result: Result, plot: PlotSpec) -> plt.Figure:
    """Fig. 8 of paper A: the same two controls on the rig (LQ sampled, optimal open loop).

    The legend gives each run's S on [0, t_final] with the applied u and with the command.
    """
    m = result.metrics
    t_final = result.spec.t_final
    frames = {}
    for name, style, what in (
        ("rig_lq", "--", "suboptimal LQ on the rig"),
        ("rig_opt", "-", "optimal, open loop on the rig"),
    ):
        label = (
            f"{what}, S(0, {t_final:g} s) = {m[f'{name}.S']:.2f} (applied u), "
            f"{m[f'{name}.S_cmd']:.2f} (command)"
        )
        tr = result.trajectories[name]
        frames[label] = (tr.t, tr.y[0, :, 0], tr.y[0, :, 1], tr.u[0], style)
    return _lq_opt(frames, plot.title)
