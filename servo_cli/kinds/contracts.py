"""The contract between the core and a paper: one Protocol per hook a kind registers.

A paper registers its kinds in ``servo_cli.kinds.registry`` as ``"module:attribute"`` strings,
imported when used. Each string must name an object of the type declared here;
``tests/test_contracts.py`` resolves every registered string of every installed paper and checks it
against its Protocol, so a misspelled name or a hook of the wrong shape is found without running the
kind.

By kind (``registry.PlantKind``, ``ControllerKind``, ``AnalysisKind``, ``Paper.figures``):

* plant: ``build`` is a ``BuildPlant``; the plant it returns is a ``servo_cli.sim.simulate.Plant``
  (optional: ``takes_load``, ``max_step``, ``linearised``).
* controller: ``options`` is a ``servo_cli.kinds.options.KindOptions`` subclass; ``build`` a
  ``BuildController`` (its controller a ``servo_cli.sim.simulate.Controller``, optional
  ``signals()``); ``metrics`` a ``RunMetrics``; ``metric_names`` a ``MetricNames``.
* analysis: ``options`` a ``KindOptions`` subclass; ``analyse`` an ``Analyse``; ``metric_names``
  (optional) a ``MetricNames``.
* figure: a ``DrawFigure``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from servo_cli.kinds.context import AnalysisContext, Output, RunContext
    from servo_cli.record.runner import Result
    from servo_cli.sim.simulate import Controller, Plant, Trajectory
    from servo_cli.spec.schema import PlotSpec


class BuildPlant(Protocol):
    """``build(params) -> Plant``: a plant kind's model from its paper's parameter table."""

    def __call__(self, params: Mapping[str, float], /) -> Plant: ...


class BuildController(Protocol):
    """``build(options, ctx) -> Controller``: a controller from its options and its run."""

    def __call__(self, options: Any, ctx: RunContext, /) -> Controller: ...


class RunMetrics(Protocol):
    """``metrics(options, ctx, trajectory) -> dict``: a run's per-run metrics."""

    def __call__(
        self, options: Any, ctx: RunContext, trajectory: Trajectory, /
    ) -> dict[str, float]: ...


class MetricNames(Protocol):
    """``metric_names(options) -> names``: what ``metrics`` or ``analyse`` returns (light: a spec
    is checked with it when it loads; an analysis may give ``fnmatch`` patterns)."""

    def __call__(self, options: Any, /) -> Sequence[str]: ...


class Analyse(Protocol):
    """``analyse(options, ctx) -> Output``: an analysis of the runs
    (``servo_cli.kinds.context``)."""

    def __call__(self, options: Any, ctx: AnalysisContext, /) -> Output: ...


class DrawFigure(Protocol):
    """``plot(result, plot_spec) -> Figure``: a figure kind (``servo_cli.record.outputs`` saves
    it)."""

    def __call__(self, result: Result, plot: PlotSpec, /) -> Figure: ...
