"""Papers as packages: the one registry in which the core looks up every kind a spec names.

A paper is a package that exports a ``Paper``: its parameter table, and its kinds of plant,
controller, analysis and figure, one lazy reference each: ``"module:ATTRIBUTE"`` naming a kind
object of ``servo_cli.kinds.kind``, imported on first use (so validating a spec imports no
numerics and listing the experiments stays fast) and checked against its class then. The core
finds papers through the ``servo.papers`` entry-point group of the installed distributions
(``pyproject.toml``), never by name; ``register`` adds one at run time (a test, a notebook). A
spec's ``paper`` is the key of its paper here; kinds are global (a spec may run a controller of
one paper on a plant of another), so a kind name belongs to one paper only.

Each group has its typed lookup (``plant_kind``, ``controller_kind``, ``analysis_kind``,
``figure_kind``), which returns the owning paper and the kind object.
"""

from __future__ import annotations

import difflib
import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import TypeVar

from servo_cli.errors import SpecError
from servo_cli.kinds.kind import AnalysisKind, ControllerKind, FigureKind, PlantKind
from servo_cli.kinds.options import KindOptions

K = TypeVar("K", PlantKind, ControllerKind[KindOptions], AnalysisKind[KindOptions], FigureKind)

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
    plants, controllers, analyses, figures : Mapping of str to str
        Kinds by name, each a lazy reference ``"module:ATTRIBUTE"`` to a ``PlantKind``,
        ``ControllerKind``, ``AnalysisKind`` or ``FigureKind`` object.
    metric_units : Mapping of str to str
        Units of the per-run metrics of its controllers (``metrics.csv``, sweep axes).
    """

    key: str
    title: str
    params: Mapping[str, Param]
    u_unit: str = "-"
    plants: Mapping[str, str] = field(default_factory=dict)
    controllers: Mapping[str, str] = field(default_factory=dict)
    analyses: Mapping[str, str] = field(default_factory=dict)
    figures: Mapping[str, str] = field(default_factory=dict)

    def groups(self) -> dict[str, Mapping[str, str]]:
        """Return the paper's kinds by group: what a spec calls them (``plant``, ...) to refs."""
        return {
            "plant": self.plants,
            "controller": self.controllers,
            "analysis": self.analyses,
            "plot": self.figures,
        }

    metric_units: Mapping[str, str] = field(default_factory=dict)


_PAPERS: dict[str, Paper] = {}
_DISCOVERED = False


_LOADED: dict[str, object] = {}


def load(target: str, cls: type[K]) -> K:
    """Import the kind object ``"module:ATTRIBUTE"`` once and check it is a ``cls``.

    Raises
    ------
    SpecError
        The module or attribute is missing, or the object is of another class.
    """
    if target not in _LOADED:
        module, _, attr = target.partition(":")
        try:
            _LOADED[target] = vars(importlib.import_module(module))[attr]
        except (ImportError, KeyError) as exc:
            raise SpecError(f"kind {target!r} cannot be loaded: {exc!r}") from exc
    obj = _LOADED[target]
    if not isinstance(obj, cls):
        raise SpecError(f"kind {target!r} is a {type(obj).__name__}, not a {cls.__name__}")
    return obj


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
    for group, names in paper.groups().items():
        for name in names:
            for other in current.values():
                if other is not paper and name in other.groups()[group]:
                    raise SpecError(
                        f"paper {paper.key!r}: {group} kind {name!r} belongs to paper "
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


def owner(group: str, name: str) -> tuple[Paper, str]:
    """Return (owning paper, lazy reference) of kind ``name`` of ``group``, loading nothing.

    Raises
    ------
    ValueError
        No paper has it (with the nearest names); a ``ValueError`` so that pydantic reports it at
        the spec key that names it.
    """
    table = {n: (p, ref) for p in papers().values() for n, ref in p.groups()[group].items()}
    if name not in table:
        near = difflib.get_close_matches(name, table, n=3, cutoff=0.5)
        hint = f" (nearest: {', '.join(near)})" if near else ""
        raise ValueError(f"unknown {group} kind {name!r}{hint}; known: {', '.join(sorted(table))}")
    return table[name]


def _lookup(group: str, name: str, cls: type[K]) -> tuple[Paper, K]:
    """Return (owning paper, kind object) of kind ``name`` of ``group`` (``owner``, loaded)."""
    paper, ref = owner(group, name)
    return paper, load(ref, cls)


def plant_kind(name: str) -> tuple[Paper, PlantKind]:
    """Return (owning paper, kind) of plant kind ``name`` (``ValueError`` if none has it)."""
    return _lookup("plant", name, PlantKind)


def controller_kind(name: str) -> tuple[Paper, ControllerKind[KindOptions]]:
    """Return (owning paper, kind) of controller kind ``name``."""
    return _lookup("controller", name, ControllerKind)


def analysis_kind(name: str) -> tuple[Paper, AnalysisKind[KindOptions]]:
    """Return (owning paper, kind) of analysis kind ``name``."""
    return _lookup("analysis", name, AnalysisKind)


def figure_kind(name: str) -> tuple[Paper, FigureKind]:
    """Return (owning paper, kind) of figure kind ``name``."""
    return _lookup("plot", name, FigureKind)


def metric_units() -> dict[str, str]:
    """Return the units of every paper's per-run metrics by name (the first paper's unit wins)."""
    out: dict[str, str] = {}
    for p in papers().values():
        out = dict(p.metric_units) | out
    return out


def metric_unit(name: str) -> str:
    """Return the unit of per-run metric ``name`` from any paper, ``""`` if none has it."""
    for p in papers().values():
        if name in p.metric_units:
            return p.metric_units[name]
    return ""
