"""The experiment spec: its schema (``servo_cli.spec.loading`` reads files, ``spec_forms`` writes
them).

A spec is validated when it is loaded: unknown keys, wrong types and impossible values are
rejected with the file, the key and what was expected (``SpecError``). The kinds a spec names
(plants, controllers, analyses, figures) and its parameter table come from the papers'
registry (``servo_cli.kinds.registry``); the schema here knows no paper. The resolved spec is
frozen; ``spec_forms.spec_hash`` identifies it; a reported value's schema is ``reported.Reported``.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Mapping
from typing import Annotated, Any

from pydantic import (
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)
from pydantic.functional_serializers import SerializeAsAny

from servo_cli.kinds import registry
from servo_cli.kinds.kind import AnalysisKind, ControllerKind
from servo_cli.kinds.options import KindOptions, Name, PositiveFloat
from servo_cli.kinds.registry import Paper, Param
from servo_cli.spec.base import SpecModel
from servo_cli.spec.metric_names import AnalysisMetrics
from servo_cli.spec.placeholders import placeholders
from servo_cli.spec.plots import PlotSpec
from servo_cli.spec.reported import Reported
from servo_cli.spec.validation_errors import SUBPATH, first_error, format_error


class RigSpec(SpecModel):
    """The rig's imperfections (``[rig]``); each switched off by 0 (``servo_cli.sim.effects``)."""

    u_bound: PositiveFloat = 1.0
    dead_zone: Annotated[float, Field(ge=0, lt=1)] = 0.0
    encoder_counts: Annotated[int, Field(ge=0)] = 0
    tach_noise: Annotated[float, Field(ge=0, le=0.5)] = 0.0
    tach_full_scale: PositiveFloat = 4.0
    angle_noise: Annotated[float, Field(ge=0)] = 0.0
    load_torque: Annotated[float, Field(ge=0)] = 0.0
    load_interval: PositiveFloat = 0.5
    load_offset: Annotated[float, Field(ge=0)] = 0.0
    calibrated: dict[str, str] = Field(default_factory=dict)


def _registered(
    lookup: Callable[[str], tuple[Paper, ControllerKind[KindOptions] | AnalysisKind[KindOptions]]],
    data: object,
    prefix: str = "",
) -> KindOptions:
    """Validate a ``kind = ...`` table against the options model its kind registered.

    An error names the key inside the table (``SUBPATH``), with the kind.
    """
    if isinstance(data, KindOptions):
        return data
    kind = data.get("kind") if isinstance(data, dict) else None
    if not isinstance(kind, str):
        raise ValueError(f'{SUBPATH}{prefix}kind: missing (kind = "..." names what it is)')
    try:
        model = lookup(kind)[1].options
    except ValueError as exc:
        raise ValueError(f"{SUBPATH}{prefix}kind: {exc}") from None
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        loc, msg, extra = first_error(exc, model=model)
        raise ValueError(f"{SUBPATH}{prefix}{loc}: {msg} (kind {kind!r}){extra}") from None


class RunSpec(SpecModel):
    """One simulated run (``[[runs]]``): a plant, a controller, the rig.

    ``replicates`` runs the same loop that many times in one batch, each with its own noise and
    load draws (a Monte Carlo run: its per-run metrics are the means over the replicates).
    Runs that name the same ``stream`` draw the same noise and loads (paired comparisons).
    """

    name: Name
    label: str
    plant: str
    controller: SerializeAsAny[KindOptions]
    """The controller's options, validated against the model its kind registered."""
    x0: tuple[float, ...] = ()
    """Initial state; empty for the plant's state of rest at zero."""
    t_final: PositiveFloat | None = None
    rig: dict[str, float] = Field(default_factory=dict)
    """Overrides of ``[rig]`` for this run only (a variant beside the reference runs)."""
    replicates: Annotated[int, Field(ge=1, le=10_000)] = 1
    stream: Name | None = None

    @field_validator("plant")
    @classmethod
    def _known_plant(cls, value: str) -> str:
        registry.owner("plant", value)
        return value

    @field_validator("controller", mode="before")
    @classmethod
    def _controller(cls, value: object) -> KindOptions:
        return _registered(registry.controller_kind, value)


RESERVED_IDS = frozenset({"variants", "sweeps", "tolerance"})
"""Folders servo keeps under the results root beside the experiments' own: no spec may take
their names (``results/variants`` would become one experiment's folder and be replaced)."""


class ExperimentSpec(SpecModel):
    """A whole experiment, as written in ``experiments/EXP.toml``.

    ``paper`` is the key of a registered paper (``servo_cli.kinds.registry``): ``[params]``
    overrides its parameter table. ``[metrics]`` sets the definitions behind the per-run metrics
    (each controller kind names the settings it reads and their defaults). ``cross_paper`` marks an
    experiment of this project's that neither paper has (its rows are counted apart from the
    papers' values in the report).
    """

    id: Name
    title: str
    paper: str
    source: str
    cross_paper: bool = False
    description: str = ""
    seed: Annotated[int, Field(ge=0)]
    ts: PositiveFloat = 0.01
    t_final: PositiveFloat
    substeps: Annotated[int, Field(ge=1, le=1000)] = 10
    params: dict[str, float] = Field(default_factory=dict)
    rig: RigSpec = RigSpec()
    metrics: dict[str, float] = Field(default_factory=dict)
    runs: list[RunSpec] = Field(default_factory=list)
    analyses: list[SerializeAsAny[KindOptions]] = Field(default_factory=list)
    plots: list[PlotSpec] = Field(default_factory=list)
    reported: dict[str, Reported] = Field(default_factory=dict)
    _table: Mapping[str, Param] = PrivateAttr(default_factory=dict)
    """The paper's parameter table, set once when the spec is validated."""
    _settings: dict[str, Mapping[str, float | None]] = PrivateAttr(default_factory=dict)
    """The ``[metrics]`` defaults of each controller kind of the runs, set when validated."""

    @field_validator("id")
    @classmethod
    def _not_reserved(cls, value: str) -> str:
        if value.lower() in RESERVED_IDS:
            raise ValueError(
                f"{value!r} is the name of a folder servo keeps under results/ "
                f"({', '.join(sorted(RESERVED_IDS))}); choose another id"
            )
        return value

    @field_validator("paper")
    @classmethod
    def _known_paper(cls, value: str) -> str:
        if value not in registry.papers():
            raise ValueError(f"unknown paper {value!r}; known: {', '.join(registry.papers())}")
        return value

    @field_validator("analyses", mode="before")
    @classmethod
    def _analyses(cls, value: object) -> object:
        if not isinstance(value, list):
            return value
        return [_registered(registry.analysis_kind, item, f"{i}.") for i, item in enumerate(value)]

    @model_validator(mode="after")
    def _consistent(self) -> ExperimentSpec:
        if self.ts > self.t_final:
            raise ValueError(f"ts = {self.ts} s exceeds t_final = {self.t_final} s")
        self._table = dict(registry.paper(self.paper).params)  # looked up once, when validated
        table = self.parameter_table()
        unknown = sorted(set(self.params) - set(table))
        if unknown:
            raise ValueError(f"unknown parameter {unknown[0]!r}; known: {', '.join(table)}")
        names = [r.name for r in self.runs]
        if len(set(names)) != len(names):
            raise ValueError("run names must be unique")
        for name, value in self.params.items():
            if table[name].value > 0 and not value > 0:
                raise ValueError(f"params.{name} = {value}: must be > 0 (a physical constant)")
        for r in self.runs:
            self._check_run(r)
        self._check_metric_settings()
        for a in self.analyses:
            bad = sorted(set(a.param_overrides()) - set(table))
            if bad:
                raise ValueError(f"analysis {a.kind!r}: unknown parameter {bad[0]!r}")
            for ref in a.runs_named():
                if ref not in names:
                    raise ValueError(f"analysis {a.kind!r} names unknown run {ref!r}")
        given = AnalysisMetrics.of(self.analyses)
        for name, rep in self.reported.items():
            self._check_reading(name, rep)
            texts = f"{rep.reason or ''} {rep.note or ''}"
            for metric in [rep.metric, *rep.evidence, *(m for m, _ in placeholders(texts))]:
                self._check_run_metric(f"reported.{name}", metric, given)
        for p in self.plots:
            if not p.runs and registry.figure_kind(p.kind)[1].draws_runs:
                raise ValueError(f"plot {p.name!r}: a {p.kind!r} plot draws the runs it names")
            for ref in p.runs:
                if ref not in names:
                    raise ValueError(f"plot {p.name!r} names unknown run {ref!r}")
            for mark in p.marks:
                if mark.quantity not in self.reported:
                    raise ValueError(f"plot {p.name!r} marks unknown quantity {mark.quantity!r}")
                if mark.kind == "angle_error" and mark.t is None:
                    raise ValueError(f"plot {p.name!r}: an angle_error mark needs t")
        return self

    def _check_reading(self, name: str, rep: Reported) -> None:
        """A reading names another row of the same paper value that is no reading itself."""
        if rep.reading_of is None:
            return
        first = self.reported.get(rep.reading_of)
        if first is None or rep.reading_of == name:
            raise ValueError(
                f"reported.{name}: reading_of names no other row "
                f"{rep.reading_of!r}; rows: {', '.join(self.reported)}"
            )
        if first.reading_of is not None:
            raise ValueError(
                f"reported.{name}: reading_of {rep.reading_of!r}, which is itself a "
                f"reading of {first.reading_of!r}; name that row"
            )
        if (first.paper, first.unit) != (rep.paper, rep.unit):
            raise ValueError(
                f"reported.{name}: a reading of {rep.reading_of!r} has its paper value "
                f"({first.paper} {first.unit}, not {rep.paper} {rep.unit})"
            )

    def _check_run(self, r: RunSpec) -> None:
        try:
            RigSpec.model_validate(self.rig.model_dump() | r.rig)
        except ValidationError as exc:
            raise ValueError(format_error(f"run {r.name!r}: rig", exc, model=RigSpec)) from None
        t_final = r.t_final or self.t_final
        if self.ts > t_final:
            raise ValueError(f"ts = {self.ts} s exceeds run {r.name!r}'s t_final = {t_final} s")
        T = r.controller.horizon()
        if T is not None and T > t_final:
            raise ValueError(f"run {r.name!r}: horizon T = {T} s exceeds its t_final = {t_final} s")

    def _check_metric_settings(self) -> None:
        self._settings = {
            r.controller.kind: dict(registry.controller_kind(r.controller.kind)[1].settings)
            for r in self.runs
        }  # looked up once, when validated
        known: dict[str, Any] = {}
        for settings in self._settings.values():
            known |= settings
        for key, value in self.metrics.items():
            if key not in known:
                near = difflib.get_close_matches(key, known, n=2, cutoff=0.5)
                hint = f" (nearest: {', '.join(near)})" if near else ""
                raise ValueError(
                    f"metrics.{key}: no controller of this spec reads it{hint}; "
                    f"known: {', '.join(sorted(known)) or 'none'}"
                )
            if not value >= 0:
                raise ValueError(f"metrics.{key} = {value}: must be >= 0")

    def metric_settings(self, controller_kind: str) -> dict[str, float | None]:
        """Return the metric settings a controller kind reads: its defaults, then ``[metrics]``."""
        defaults = self._settings.get(controller_kind)
        if defaults is None:  # a kind none of the spec's runs has (an analysis may ask)
            defaults = registry.controller_kind(controller_kind)[1].settings
        return {k: self.metrics.get(k, v) for k, v in defaults.items()}

    def metric_values(self) -> dict[str, float]:
        """Return every ``[metrics]`` setting the spec's controllers read, defaults filled in.

        Settings whose default is ``None`` (computed when not given) appear only if set.
        """
        out: dict[str, float] = {}
        for r in self.runs:
            out |= {
                k: v for k, v in self.metric_settings(r.controller.kind).items() if v is not None
            }
        return dict(sorted(out.items()))

    def _check_run_metric(self, where: str, metric: str, given: AnalysisMetrics) -> None:
        """Refuse a metric that no run, analysis or parameter of this spec gives.

        ``RUN.NAME`` must be a per-run metric of run RUN; ``params.NAME`` a parameter of the
        table; anything else a metric an analysis declares (``AnalysisKind.metric_names``). If
        some analysis declares no names, its metrics are known only after the run
        (``metrics.compare`` checks them then).
        """
        run_name, _, name = metric.partition(".")
        runs = {r.name: r for r in self.runs}
        if run_name == "spec":
            if metric not in spec_values(self):
                near = difflib.get_close_matches(metric, list(spec_values(self)), n=3, cutoff=0.6)
                hint = f" (nearest: {', '.join(near)})" if near else ""
                raise ValueError(f"{where}: the spec has no number {metric!r}{hint}")
            return
        if run_name == "params":
            if name not in self.parameter_table():
                raise ValueError(f"{where}: paper {self.paper}'s table has no parameter {name!r}")
            return
        if run_name not in runs:
            self._check_analysis_metric(where, metric, given)
            return
        controller = runs[run_name].controller
        known = list(registry.controller_kind(controller.kind)[1].metric_names(controller))
        if name not in known:
            near = difflib.get_close_matches(name, known, n=2, cutoff=0.5)
            hint = f" (nearest: {', '.join(f'{run_name}.{n}' for n in near)})" if near else ""
            raise ValueError(f"{where}: run {run_name!r} has no metric {name!r}{hint}")

    def _check_analysis_metric(self, where: str, metric: str, given: AnalysisMetrics) -> None:
        if given.gives(metric):
            return
        known = [*given.near(metric), *(f"{r.name}.*" for r in self.runs), "params.*"]
        near = difflib.get_close_matches(metric, known, n=3, cutoff=0.5)
        hint = f" (nearest: {', '.join(near)})" if near else ""
        raise ValueError(f"{where}: no run, analysis or parameter gives metric {metric!r}{hint}")

    def run(self, name: str) -> RunSpec:
        """Return the run named ``name`` (a spec's references to runs are validated on load)."""
        return next(r for r in self.runs if r.name == name)

    def parameter_table(self) -> Mapping[str, Param]:
        """Return the parameter table of the spec's paper (looked up when the spec was
        validated)."""
        return self._table

    def param(self, name: str) -> float:
        """Return parameter ``name`` of the paper's table, with this spec's override if any."""
        return self.params.get(name, self.parameter_table()[name].value)

    def param_values(self) -> dict[str, float]:
        """Return the paper's whole parameter table with this spec's overrides applied."""
        return {k: self.param(k) for k in self.parameter_table()}

    def params_of(self, paper_key: str) -> dict[str, float]:
        """Return the parameters a kind of paper ``paper_key`` sees.

        The spec's own paper: its table with the spec's overrides. Another paper (a kind
        borrowed across papers): that paper's table as printed, since ``[params]`` overrides only
        the spec's own table.
        """
        if paper_key == self.paper:
            return self.param_values()
        return {k: p.value for k, p in registry.paper(paper_key).params.items()}


def resolved(spec: ExperimentSpec) -> dict[str, Any]:
    """Return the spec as data with every default filled in and the whole parameter table.

    Written as TOML (``to_toml``) it is a spec file that ``servo run`` accepts back and that
    resolves to the same spec (``spec_hash``).
    """
    return spec.model_dump(mode="python", exclude_none=True) | {
        "params": spec.param_values(),
        "metrics": spec.metric_values(),
    }


def spec_values(spec: ExperimentSpec) -> dict[str, float]:
    """Return every number of the resolved spec as ``spec.PATH`` (runs and analyses by name).

    A note or reason names a setting of the experiment this way (``{spec.rig.angle_noise}``,
    ``{spec.runs.mv_noise.replicates:.0f}``) instead of restating its value, so the words follow
    the spec. Resolved as in ``resolved``: the whole parameter table and every ``[metrics]``
    setting the spec's controllers read, defaults included (``{spec.metrics.band:.0%}``).
    """
    out: dict[str, float] = {}

    def walk(prefix: str, value: Any) -> None:
        if isinstance(value, bool):
            return
        if isinstance(value, int | float):
            out[prefix] = float(value)
        elif isinstance(value, dict):
            for k, v in value.items():
                walk(f"{prefix}.{k}", v)
        elif isinstance(value, list | tuple):
            for i, v in enumerate(value):
                key = v.get("name", v.get("kind", i)) if isinstance(v, dict) else i
                walk(f"{prefix}.{key}", v)

    walk("spec", resolved(spec))
    return out
