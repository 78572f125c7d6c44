"""What a kind offers, declared once and typed: plant, controller, analysis and figure kinds.

A paper offers its kinds as objects of these classes (after Hydra's typed plugins). A
controller or analysis kind is generic in its options model ``OptionsT``: ``options`` is the
model a spec's table is validated with, and every function of the kind takes an ``OptionsT``,
so mypy pairs the two; a kind whose functions take another model than its ``options`` is a
type error where it is written.
Capabilities are fields, never discovered by attribute lookups.

The types named in the fields (the plant, controller and trajectory of ``servo_cli.sim``, the
contexts of ``servo_cli.kinds.context``, the spec's ``PlotSpec``, the run's ``Result``) are the
two sides of the contract; they are imported for type checking only, so this module stays light
(validating a spec imports no numerics).

Examples
--------
>>> from typing import Literal
>>> from servo_cli.kinds.options import KindOptions
>>> class Hold(KindOptions):
...     kind: Literal["hold"]
...     u0: float = 0.5
>>> from servo_cli.kinds.context import Output
>>> def analyse(options: Hold, ctx: object) -> Output:
...     return Output(metrics={"hold.u0": options.u0})
>>> def names(options: Hold) -> tuple[str, ...]:
...     return ("hold.u0",)
>>> HOLD = AnalysisKind(options=Hold, analyse=analyse, metric_names=names)
>>> options = HOLD.options.model_validate({"kind": "hold"})  # what a spec's table becomes
>>> HOLD.analyse(options, None).metrics
{'hold.u0': 0.5}
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Generic, TypeVar

from servo_cli.kinds.options import KindOptions

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from servo_cli.kinds.context import AnalysisContext, Output, Result, RunContext
    from servo_cli.sim.simulate import Controller, Plant, Trajectory
    from servo_cli.spec.plots import PlotSpec

OptionsT = TypeVar("OptionsT", bound=KindOptions)


@dataclass(frozen=True)
class PlantKind:
    """A plant a run can name (``plant = "..."``).

    Attributes
    ----------
    build : callable
        ``build(params) -> Plant``: the model from its paper's parameter table.
    rig : bool
        True if the run sees the spec's ``[rig]`` effects; False for a nominal model with ideal
        measurements (only the saturation bound applies).
    description : str
        One line for ``servo show`` and errors.
    """

    build: Callable[[Mapping[str, float]], Plant]
    rig: bool = True
    description: str = ""


@dataclass(frozen=True)
class ControllerKind(Generic[OptionsT]):
    """A controller a run can name (``[runs.controller] kind = "..."``).

    Attributes
    ----------
    options : type
        The options model of the controller table (a ``KindOptions`` with its ``kind``).
    build : callable
        ``build(options, ctx) -> Controller``.
    metrics : callable
        ``metrics(options, ctx, trajectory) -> dict``: the per-run metrics of one run.
    metric_names : callable
        ``metric_names(options) -> names``: what ``metrics`` returns (light: called when a spec
        loads, so a misspelled metric is refused before any run).
    settings : Mapping of str to float or None
        The ``[metrics]`` settings ``metrics`` reads, with their defaults.
    """

    options: type[OptionsT]
    build: Callable[[OptionsT, RunContext], Controller]
    metrics: Callable[[OptionsT, RunContext, Trajectory], dict[str, float]]
    metric_names: Callable[[OptionsT], Sequence[str]]
    settings: Mapping[str, float | None] = field(default_factory=dict)


@dataclass(frozen=True)
class AnalysisKind(Generic[OptionsT]):
    """An analysis a spec can name (``[[analyses]] kind = "..."``).

    Attributes
    ----------
    options : type
        The options model of the analysis table.
    analyse : callable
        ``analyse(options, ctx) -> Output``: new metrics, tables and trajectories.
    metric_names : callable
        ``metric_names(options) -> names`` of the metrics ``analyse`` returns, ``fnmatch``
        patterns allowed (``"rls.*"``); light, called when a spec loads.
    """

    options: type[OptionsT]
    analyse: Callable[[OptionsT, AnalysisContext], Output]
    metric_names: Callable[[OptionsT], Sequence[str]]


@dataclass(frozen=True)
class FigureKind:
    """A figure a spec can name (``[[plots]] kind = "..."``).

    Attributes
    ----------
    draw : callable
        ``draw(result, plot) -> Figure`` (``servo_cli.record.outputs`` saves it).
    draws_runs : bool
        The figure draws the runs a plot names (``[[plots]] runs``): a plot of this kind must
        name at least one, or the spec is refused when it loads.
    """

    draw: Callable[[Result, PlotSpec], Figure]
    draws_runs: bool = False


def no_metrics(options: KindOptions) -> tuple[str, ...]:
    """The ``metric_names`` of a kind that adds no metric (only tables or trajectories)."""
    return ()
