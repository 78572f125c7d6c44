"""Paper A's figure kinds (Figs. 3-8 and the g characteristic): drawn by ``figures``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from servo_cli.kinds.kind import FigureKind

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from servo_cli.kinds.context import Result
    from servo_cli.spec.plots import PlotSpec


def _plot_phase_plane(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.gorczyca.figures.runs import plot_phase_plane

    return plot_phase_plane(result, plot)


def _plot_states(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.gorczyca.figures.runs import plot_states

    return plot_states(result, plot)


def _plot_errors(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.gorczyca.figures.runs import plot_errors

    return plot_errors(result, plot)


def _plot_g(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.gorczyca.figures.runs import plot_g

    return plot_g(result, plot)


def _switching_function(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.gorczyca.figures.optimal import switching_function

    return switching_function(result, plot)


def _time_optimal_states(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.gorczyca.figures.optimal import time_optimal_states

    return time_optimal_states(result, plot)


def _quadratic_nominal(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.gorczyca.figures.optimal import quadratic_nominal

    return quadratic_nominal(result, plot)


def _quadratic_rig(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.gorczyca.figures.optimal import quadratic_rig

    return quadratic_rig(result, plot)


PHASE_PLANE = FigureKind(_plot_phase_plane)
STATES = FigureKind(_plot_states, draws_runs=True)
ERRORS = FigureKind(_plot_errors)
G_CHARACTERISTIC = FigureKind(_plot_g)
SWITCHING_FUNCTION = FigureKind(_switching_function)
TIME_OPTIMAL_STATES = FigureKind(_time_optimal_states)
QUADRATIC_NOMINAL = FigureKind(_quadratic_nominal)
QUADRATIC_RIG = FigureKind(_quadratic_rig)
