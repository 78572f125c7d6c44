"""Papers as packages: the one registry in which the core looks up every kind a spec names.

A paper is a package that exports a ``Paper``: its parameter table, and its kinds of plant,
controller, analysis and figure, each named by ``"module:attribute"`` strings that are imported
only when used (so validating a spec imports no numerics and listing the experiments stays
fast). The core finds papers through the ``servo.papers`` entry-point group of the installed
distributions (``pyproject.toml``), never by name; ``register`` adds one at run time (a test, a
notebook). A spec's ``paper`` is the key of its paper here; kinds are global (a spec may run a
controller of one paper on a plant of another), so a kind name belongs to one paper only.

The contracts, by kind (``servo_cli.sim.resolve`` and ``servo_cli.record.runner`` call them):

* plant: ``build(params) -> Plant`` (``servo_cli.sim.simulate.Plant``); ``rig`` says whether the
  run sees the spec's rig effects or ideal I/O (a nominal model).
* controller: an options model (a pydantic model with ``kind``), ``build(options, ctx) ->
  Controller``, and ``metrics(options, ctx, trajectory) -> dict`` (the per-run metrics, named in
  ``metric_names`` so a spec's references are checked when it loads).
* analysis: an options model and ``analyse(options, ctx) -> Output`` (``servo_cli.kinds.context``).
* figure: ``plot(result, plot_spec) -> matplotlib Figure``.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any

from servo_cli.errors import SpecError
from servo_cli.kinds.options import KindOptions

ENTRY_POINT_GROUP = "servo.papers"


@dataclass(frozen=True)
class Param:
    """One entry of a parameter table.

    Attributes
    ----------
    value : float
        The value in SI units (angles in rad, time in s).
    unit : str
        Unit of ``value``.
    source : str
        Where the value comes from (paper, equation, table) or how it was chosen.
    """

    value: float
    unit: str
    source: str


@dataclass(frozen=True)
class PlantKind:
    """A plant a run can name (``plant = "..."``).

    Attributes
    ----------
    build : str
        ``"module:function"``, ``function(params) -> Plant``.
    rig : bool
        True if the run sees the spec's ``[rig]`` effects; False for a nominal model with ideal
        measurements (only the saturation bound applies).
    description : str
        One line for ``servo show`` and errors.
    """

    build: str
    rig: bool = True
    description: str = ""


@dataclass(frozen=True)
class ControllerKind:
    """A controller a run can name (``[runs.controller] kind = "..."``).

    Attributes
    ----------
    options : str
        ``"module:Model"``, the pydantic model of the controller table (with a ``kind`` field).
    build : str
        ``"module:function"``, ``function(options, ctx) -> Controller``.
    metrics : str
        ``"module:function"``, ``function(options, ctx, trajectory) -> dict[str, float]``.
    metric_names : str
        ``"module:function"``, ``function(options) -> tuple[str, ...]``: the names ``metrics``
        returns (light: called when a spec loads).
    settings : Mapping of str to float or None
        The ``[metrics]`` settings ``metrics`` reads, with their defaults.
    """

    options: str
    build: str
    metrics: str
    metric_names: str
    settings: Mapping[str, float | None] = field(default_factory=dict)


@dataclass(frozen=True)
class AnalysisKind:
    """An analysis a spec can name (``[[analyses]] kind = "..."``).

    Attributes
    ----------
    options : str
        ``"module:Model"``, the pydantic model of the analysis table (with a ``kind`` field).
    analyse : str
        ``"module:function"``, ``function(options, ctx) -> servo_cli.kinds.context.Output``.
    metric_names : str, optional
        ``"module:function"``, ``function(options) -> tuple[str, ...]``: the names of the
        metrics ``analyse`` returns, ``fnmatch`` patterns allowed (``"rls.*"``); light, called
        when a spec loads, so a misspelled metric in ``[reported]`` is refused before any run.
        Without it the spec's references to the analysis are checked only after the run.
    """

    options: str
    analyse: str
    metric_names: str | None = None


@dataclass(frozen=True)
class Paper:
    """Everything a paper contributes.

    Attributes
    ----------
    key : str
        The value of ``paper`` in its specs (``"A"``).
    title : str
        Authors and title, for the report.
    params : Mapping of str to Param
        The paper's parameter table (a spec's ``[params]`` overrides it).
    u_unit : str
        Unit of the control in trajectory tables (``-`` for a scaled control, ``V``).
    plants, controllers, analyses : Mapping
        Kinds by name.
    figures : Mapping of str to str
        Figure kinds: ``"module:function"``.
    metric_units : Mapping of str to str
        Units of the per-run metrics of its controllers (``metrics.csv``, sweep axes).
    """

    key: str
    title: str
    params: Mapping[str, Param]
    u_unit: str = "-"
    plants: Mapping[str, PlantKind] = field(default_factory=dict)
    controllers: Mapping[str, ControllerKind] = field(default_factory=dict)
    analyses: Mapping[str, AnalysisKind] = field(default_factory=dict)
    figures: Mapping[str, str] = field(default_factory=dict)
    metric_units: Mapping[str, str] = field(default_factory=dict)


_PAPERS: dict[str, Paper] = {}
_DISCOVERED = False


def resolve(target: str) -> Any:
    """Import ``"module:attribute"`` and return the attribute."""
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def register(paper: Paper) -> None:
    """Add a paper; refuse a key or a kind name another paper already has.

    Raises
    ------
    SpecError
        The key or a kind is taken.
    """
    current = papers()
    if paper.key in current and current[paper.key] is not paper:
        raise SpecError(f"paper {paper.key!r} is registered twice")
    for group in ("plants", "controllers", "analyses", "figures"):
        for name in getattr(paper, group):
            for other in current.values():
                if other is not paper and name in getattr(other, group):
                    raise SpecError(
                        f"paper {paper.key!r}: {group[:-1]} kind {name!r} belongs to paper "
                        f"{other.key!r} already"
                    )
    _PAPERS[paper.key] = paper


def unregister(key: str) -> None:
    """Remove paper ``key`` (a test's own paper, once the test is done)."""
    _PAPERS.pop(key, None)


def papers() -> Mapping[str, Paper]:
    """Return the registered papers by key, discovering the installed ones on first use."""
    global _DISCOVERED
    if not _DISCOVERED:
        _DISCOVERED = True
        for ep in entry_points(group=ENTRY_POINT_GROUP):
            paper = ep.load()
            if not isinstance(paper, Paper):
                raise SpecError(f"entry point {ep.name} = {ep.value!r} is not a servo Paper")
            register(paper)
    return _PAPERS


def paper(key: str) -> Paper:
    """Return paper ``key`` or raise ``SpecError`` naming the known ones."""
    known = papers()
    if key not in known:
        raise SpecError(f"unknown paper {key!r}; known: {', '.join(sorted(known))}")
    return known[key]


def _kinds(group: str) -> dict[str, tuple[Paper, Any]]:
    return {name: (p, k) for p in papers().values() for name, k in getattr(p, group).items()}


def kind(group: str, name: str) -> tuple[Paper, Any]:
    """Return (owning paper, kind) of a plant, controller, analysis or figure kind.

    Raises
    ------
    ValueError
        No paper has it (with the nearest names); a ``ValueError`` so that pydantic reports it at
        the spec key that names it.
    """
    table = _kinds(group)
    if name not in table:
        near = difflib.get_close_matches(name, table, n=3, cutoff=0.5)
        hint = f" (nearest: {', '.join(near)})" if near else ""
        label = {"plants": "plant", "controllers": "controller", "analyses": "analysis",
                 "figures": "plot"}[group]  # fmt: skip
        raise ValueError(f"unknown {label} kind {name!r}{hint}; known: {', '.join(sorted(table))}")
    return table[name]


def options_model(group: str, name: str) -> type[KindOptions]:
    """Return the options model of a controller or analysis kind (a ``KindOptions``)."""
    model = resolve(kind(group, name)[1].options)
    if not (isinstance(model, type) and issubclass(model, KindOptions)):
        raise ValueError(
            f"{name}: its options {model!r} are no KindOptions (servo_cli.kinds.options)"
        )
    return model


def metric_unit(name: str) -> str:
    """Return the unit of per-run metric ``name`` from any paper, ``""`` if none has it."""
    for p in papers().values():
        if name in p.metric_units:
            return p.metric_units[name]
    return ""
