"""Figures of paper B's experiments (the paper's ``figures`` in ``servo_cli.kinds.registry``), drawn
from a run's tables.

Each function takes the ``servo_cli.kinds.context.Result`` and the ``[[plots]]`` entry and returns a
matplotlib figure; ``servo_cli.record.outputs`` applies its style and saves it. They only draw what
the analyses of paper B (``model_checks``, ``rls_analysis``, ``tracking``, ``claims``) put into
``result.tables`` and ``result.metrics``.
"""

from __future__ import annotations

import textwrap

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import MaxNLocator

from servo_cli.kinds.context import Result
from servo_cli.papers.mirsalim.analyses.claims import CLAIMS, CONDITIONS
from servo_cli.papers.mirsalim.analyses.rls_estimates import combination_history
from servo_cli.papers.mirsalim.common import UNITS
from servo_cli.papers.mirsalim.controllers.rls import NAMES
from servo_cli.papers.mirsalim.kinds.analyses import RLSOptions
from servo_cli.papers.mirsalim.params import design_coefficients
from servo_cli.spec.plots import PlotSpec

VERDICT_SHORT = {
    1.0: "holds",
    0.5: "MV better, below the margin",
    0.0: "no difference",
    -0.5: "PP better, below the margin",
    -1.0: "the opposite",
}
"""A verdict code (``servo_cli.spec.placeholders.verdict``) in the few words a panel title holds."""


def discrete_errors(result: Result, plot: PlotSpec) -> plt.Figure:
    """One-step prediction and coefficient errors of Eqs. (18), (22), (23), (24) against Delta."""
    table = result.tables["discrete_models"]
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 4.0))
    for equation, grp in table.groupby("equation", sort=False):
        style = "-o" if grp["exact"].all() else "--s"
        label = f"{equation}{' (exact)' if grp['exact'].all() else ''}"
        axes[0].loglog(
            grp["Delta [s]"], grp["one-step relative error [-]"], style, ms=3, label=label
        )
        axes[1].loglog(grp["Delta [s]"], grp["max coefficient error [-]"], style, ms=3, label=label)
    axes[0].set_ylabel("one-step RMS error / RMS second difference [-]")
    axes[1].set_ylabel("max relative coefficient error [-]")
    for ax in axes:
        ax.set_xlabel("sampling period Δ [s]")
    axes[0].legend(loc="best")
    fig.suptitle(plot.title)
    return fig


def time_scales(result: Result, plot: PlotSpec) -> plt.Figure:
    """Input, velocity difference of Eq. (3) minus Eq. (12), and V_ud (Eqs. 7-8), per input."""
    table = result.tables["time_scales"]
    inputs = list(dict.fromkeys(table["input"]))
    fig, axes = plt.subplots(3, len(inputs), sharex=True, figsize=(9.0, 6.5), squeeze=False)
    for j, name in enumerate(inputs):
        grp = table[table["input"] == name]
        t_ms = 1e3 * grp["t [s]"]
        axes[0, j].plot(t_ms, grp["Va [V]"], "k")
        axes[1, j].plot(t_ms, grp["omega3 [rad/s]"] - grp["omega2 [rad/s]"], "C0")
        axes[2, j].plot(t_ms, grp["V_ud [V]"], "C3")
        axes[0, j].set_title(f"{name} input")
        axes[2, j].set_xlabel("t [ms]")
    axes[0, 0].set_ylabel("Va [V]")
    axes[1, 0].set_ylabel("ω (Eq. 3) - ω (Eq. 12) [rad/s]")
    axes[2, 0].set_ylabel("V_ud [V]")
    fig.suptitle(plot.title)
    return fig


def rls_convergence(result: Result, plot: PlotSpec) -> plt.Figure:
    """The six RLS estimates against their true values, per run (Fig. 4 of paper B)."""
    table = result.tables["rls_estimates"]
    fig, axes = plt.subplots(3, 2, sharex=True, figsize=(9.0, 7.0))
    for ax, name in zip(axes.T.ravel(), NAMES, strict=True):
        col = f"{name} [{UNITS[name]}]"
        true = result.metrics[f"rls.true.{name}"]
        shown = []
        for (run, grp), lw in zip(table.groupby("run", sort=False), (1.6, 0.9), strict=False):
            ax.plot(grp["t [s]"], grp[col], lw=lw, label=f"estimate, {run} sensors")
            shown.append(grp[col][grp["t [s]"] >= 1.0])
        ax.axhline(true, color="k", ls="--", lw=0.9, label="true (Eq. 26, corrected)")
        lo, hi = np.nanpercentile(pd.concat(shown), [1, 99])
        lo, hi = min(lo, true), max(hi, true)
        ax.set_ylim(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo))
        ax.set_ylabel(col)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best")
    fig.suptitle(plot.title)
    return fig


def rls_errors(result: Result, plot: PlotSpec) -> plt.Figure:
    """Relative errors of the sums and of what they hold, against the analysis's band ``tol``."""
    table = result.tables["rls_estimates"]
    delta = result.spec.param("Delta")
    tol = next(a.tol for a in result.spec.analyses if isinstance(a, RLSOptions))
    shown = ("a1+2a2", "b1+b2", "c1+c2", "kappa", "b1", "c1")
    runs = list(dict.fromkeys(table["run"]))
    fig, axes = plt.subplots(1, len(runs), sharey=True, figsize=(9.0, 4.2), squeeze=False)
    for ax, run in zip(axes[0], runs, strict=True):
        grp = table[table["run"] == run]
        q = grp[[f"{n} [{UNITS[n]}]" for n in NAMES]].to_numpy()
        est = combination_history(q, delta)
        for name in shown:
            true = result.metrics[f"rls.true.{name.replace('+', '_plus_')}"]
            ax.semilogy(grp["t [s]"], np.abs(est[name] / true - 1.0), label=name, lw=1.0)
        ax.axhline(tol, color="k", ls=":", lw=0.9, label=f"{100 * tol:g} %")
        ax.set_title(f"{run} sensors")
        ax.set_xlabel("t [s]")
    axes[0, 0].set_ylabel("|estimate / true - 1| [-]")
    axes[0, 0].set_ylim(1e-5, 1e2)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), frameon=False)
    fig.suptitle(f"{plot.title}\nE = exp(alpha Delta), the mechanical pole of Eq. (24)", fontsize=9)
    return fig


LAWS = {"mv": "MV (minimum variance)", "pp": "PP (pole placement)"}
CASES = {
    "clean": "no disturbance",
    "noise": "angle noise",
    "load": "load torque",
    "gravity_known": "gravity term known",
    "linear_known": "linear part known",
}


def run_label(name: str) -> str:
    """The name of a self-tuner run in a legend (``pp_noise``: ``PP, angle noise``)."""
    law, _, case = name.partition("_")
    if law not in LAWS:
        return name
    if not case:
        return LAWS[law]
    return f"{law.upper()}, {CASES.get(case, case.replace('_', ' '))}"


def _label(result: Result, name: str) -> str:
    """A run's label from its spec (``[[runs]] label``), else ``run_label`` of its name."""
    labels = {r.name: r.label for r in result.spec.runs}
    return labels.get(name, run_label(name))


def _style(k: int) -> dict[str, object]:
    """Line style of the k-th run: the first (the paper's case) wide and underneath, the others
    thin and dashed on top of it, so that a run that follows it exactly stays visible."""
    if k == 0:
        return {"color": "C0", "lw": 2.4, "alpha": 0.75, "zorder": 2}
    return {"color": f"C{k}", "lw": 1.0, "ls": ("--", "-.", ":")[(k - 1) % 3], "zorder": 3}


def _angle_and_voltage(
    axes: np.ndarray, result: Result, table: pd.DataFrame, short: bool = False
) -> None:
    """Draw the angle with its command (degrees) and the voltage of each run named in ``table``.

    The angle and the applied voltage come from the run's trajectory, the command from ``table``.
    Runs are named by their spec labels, or with ``short`` by ``run_label`` (a panel whose title
    says the condition: the legend stays small).
    """
    for k, run in enumerate(dict.fromkeys(table["run"])):
        tr = result.trajectories[run]
        style = _style(k)
        label = run_label(run) if short else _label(result, run)
        axes[0].plot(tr.t, np.degrees(tr.x[0, :, 0]), label=label, **style)
        axes[1].step(tr.t, tr.u[0], where="post", label=label, **style)
    first = table[table["run"] == table["run"].iloc[0]]
    axes[0].step(
        first["t [s]"],
        np.degrees(first["u_c [rad]"]),
        "k:",
        where="post",
        lw=1.0,
        label="reference u_c",
    )
    bound = result.spec.rig.u_bound
    for v in (bound, -bound):
        axes[1].axhline(v, color="k", ls="--", lw=0.7)
    axes[0].set_ylabel("θ [deg]")
    volts = result.u_unit == "V"
    axes[1].set_ylabel("Va [V] (applied)" if volts else "u [-] (applied, scaled)")


def tracking(result: Result, plot: PlotSpec) -> plt.Figure:
    """Output, reference and control voltage of the tracking runs (Figs. 2-3 of paper B)."""
    table = result.tables["tracking"]
    kappa = [c for c in table.columns if c.startswith("kappa")]
    rows = 3 if kappa else 2
    fig, axes = plt.subplots(rows, 1, sharex=True, figsize=(7.5, 2.4 * rows + 1.0))
    _angle_and_voltage(axes, result, table)
    if kappa:
        for k, (run, grp) in enumerate(table.groupby("run", sort=False)):
            axes[2].plot(grp["t [s]"], grp[kappa[0]], label=_label(result, run), **_style(k))
        if result.spec.paper == "B":  # the arm of paper B: the true coefficient is known
            p = result.spec.param_values()
            d = design_coefficients(p)
            true = d.gamma * p["m"] * p["l"] / d.beta
            truth = axes[2].axhline(true, color="k", ls="--", lw=0.9, label="true γ m l / β")
            axes[2].set_ylim(true - 4.0 * abs(true), true + 4.0 * abs(true))
        else:  # another paper's plant has no gravity term: the estimate should stay near 0
            truth = axes[2].axhline(0.0, color="k", ls="--", lw=0.9, label="true: 0 (no gravity)")
            late = table[table["t [s]"] >= 1.0][kappa[0]]  # past the first second's transient
            lo, hi = float(late.min()), float(late.max())
            pad = 0.2 * max(hi - lo, 1e-12)
            axes[2].set_ylim(min(lo, 0.0) - pad, max(hi, 0.0) + pad)
        axes[2].set_ylabel(f"κ (Eq. 33) {kappa[0].removeprefix('kappa ')}")  # its unit
    axes[-1].set_xlabel("t [s]")
    # one legend above the plots, outside the data (on another paper's slower servo the angle
    # fills the corners a legend used; in the kappa panel one covered the rig's curve): the
    # runs, the reference and the true kappa
    handles, names = axes[0].get_legend_handles_labels()
    if kappa:
        handles, names = [*handles, truth], [*names, str(truth.get_label())]
    ncol = 2 if max(map(len, names), default=0) <= 48 else 1  # two columns if they fit
    axes[0].legend(
        handles,
        names,
        loc="lower left",
        bbox_to_anchor=(0.0, 1.02),
        ncol=ncol,
        frameon=False,
        borderaxespad=0.0,
    )
    fig.suptitle(plot.title)
    return fig


def disturbed(result: Result, plot: PlotSpec) -> plt.Figure:
    """MV and PP under sensor noise and under load torque (first seed): angle and voltage."""
    table = result.tables["disturbed"]
    fig, axes = plt.subplots(
        2, len(CONDITIONS), sharex=True, figsize=(10.0, 6.0), layout="constrained"
    )
    for j, cond in enumerate(CONDITIONS):
        runs = table[table["run"].str.endswith(f"_{cond}")]
        _angle_and_voltage(axes[:, j], result, runs, short=True)
        axes[0, j].set_title({"noise": "sensor noise", "load": "load torque"}[cond])
        axes[1, j].set_xlabel("t [s]")
        # below each column, outside the data: each names its own runs
        handles, names = axes[0, j].get_legend_handles_labels()
        axes[1, j].legend(
            handles, names, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3, frameon=False
        )
    fig.suptitle(plot.title)
    return fig


def effect_words(effect: float) -> str:
    """The effect of a claim (-mean(MV - PP) / mean(PP)) in words that follow its sign.

    ``-0.241`` is "MV worse by 24.1%", not "MV better by -24.1%"; an effect that rounds to
    0.0 % is a tie, "MV = PP to 0.1%".
    """
    if round(abs(effect), 3) == 0.0:
        return "MV = PP to 0.1%"
    return f"MV {'better' if effect > 0 else 'worse'} by {abs(effect):.1%}"


def paired(result: Result, plot: PlotSpec) -> plt.Figure:
    """Each claim's measure, MV against PP per seed, under each condition (below y = x: MV wins).

    One row per claim, one column per condition; each title says the comparison row, the
    verdict, t, the effect in words that follow its sign (``effect_words``) and in how many
    seeds MV is better.
    """
    per_seed = result.tables["per_seed"]
    fig, axes = plt.subplots(
        len(CLAIMS),
        len(CONDITIONS),
        figsize=(9.6, 3.3 * len(CLAIMS) + 1.6),
        layout="constrained",
        squeeze=False,
    )
    rows = {rep.metric: quantity for quantity, rep in result.spec.reported.items()}
    m = result.metrics
    margin = m["claims.min_effect"]
    for i, (name, claim) in enumerate(CLAIMS.items()):
        for j, cond in enumerate(CONDITIONS):
            ax = axes[i, j]
            row = rows.get(f"{name}.{cond}.holds")  # the comparison row this panel decides
            sel = per_seed[(per_seed["condition"] == cond) & (per_seed["pulse"] == claim.pulse)]
            mv, pp = (
                sel[sel["controller"] == kind].sort_values("seed")[claim.measure].to_numpy()
                for kind in ("mv", "pp")
            )
            ax.plot(pp, mv, "o", ms=3, label="one seed")
            lo, hi = min(mv.min(), pp.min()), max(mv.max(), pp.max())
            ax.plot([lo, hi], [lo, hi], "k:", lw=0.8, label="MV = PP")
            ax.plot(
                [lo, hi],
                [(1 - margin) * lo, (1 - margin) * hi],
                "k--",
                lw=0.6,
                label=f"MV better by {margin:.0%} (this project's margin)",
            )
            code, t = m[f"{name}.{cond}.verdict"], m[f"{name}.{cond}.t"]
            effect, wins = m[f"{name}.{cond}.effect"], m[f"{name}.{cond}.wins"]
            ties, n = m[f"{name}.{cond}.ties"], m[f"{name}.{cond}.n"]
            head = f"{row}\n" if row else ""
            ax.set_title(
                f"{head}{claim.measure}, {cond}: {VERDICT_SHORT[code]}\n"
                f"t = {t:+.2f}, {effect_words(effect)}\n"
                f"MV better in {wins:.0f} of {n:.0f} seeds, {ties:.0f} tied",
                fontsize=9,
            )
            ax.set_xlabel(f"PP {claim.measure} [{claim.unit}]")
            ax.set_ylabel(f"MV {claim.measure} [{claim.unit}]")
            ax.xaxis.set_major_locator(MaxNLocator(5))  # 0.0025-wide ticks ran together
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=3, frameon=False)
    said: dict[str, list[str]] = {}
    for c in CLAIMS.values():
        said.setdefault(c.statement, []).append(c.measure)
    statements = "; ".join(f"{' and '.join(ms)}: '{text}'" for text, ms in said.items())
    fig.suptitle("\n".join([plot.title, *textwrap.wrap(statements, 110)]), fontsize=10)
    return fig
