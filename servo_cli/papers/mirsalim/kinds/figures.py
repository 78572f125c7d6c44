"""Paper B's figure kinds (Figs. 2-4 and the model checks): drawn by ``figures``."""

from __future__ import annotations

from typing import TYPE_CHECKING

from servo_cli.kinds.kind import FigureKind

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from servo_cli.kinds.context import Result
    from servo_cli.spec.plots import PlotSpec


def _discrete_errors(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.mirsalim.figures import discrete_errors

    return discrete_errors(result, plot)


def _time_scales(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.mirsalim.figures import time_scales

    return time_scales(result, plot)


def _rls_convergence(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.mirsalim.figures import rls_convergence

    return rls_convergence(result, plot)


def _rls_errors(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.mirsalim.figures import rls_errors

    return rls_errors(result, plot)


def _tracking(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.mirsalim.figures import tracking

    return tracking(result, plot)


def _disturbed(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.mirsalim.figures import disturbed

    return disturbed(result, plot)


def _paired(result: Result, plot: PlotSpec) -> Figure:
    from servo_cli.papers.mirsalim.figures import paired

    return paired(result, plot)


DISCRETE_ERRORS = FigureKind(_discrete_errors)
TIME_SCALES = FigureKind(_time_scales)
RLS_CONVERGENCE = FigureKind(_rls_convergence)
RLS_ERRORS = FigureKind(_rls_errors)
TRACKING = FigureKind(_tracking)
DISTURBED = FigureKind(_disturbed)
PAIRED = FigureKind(_paired)
