"""The experiment spec: schema, TOML loading and ``--set`` overrides.

A spec is validated when it is loaded: unknown keys, wrong types and impossible values are
rejected with the file, the key and what was expected (``SpecError``). Overrides go through the
same validation. The resolved spec is frozen; ``spec_hash`` identifies it.
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    ValidationError,
    model_validator,
)

from servo_cli import plugins
from servo_cli.defaults import BANG_BANG_METRICS, EXPERIMENTS_DIR, METRIC_UNITS, SWEEPS_DIR
from servo_cli.errors import SpecError
from servo_cli.paper_b.params import PAPER_B
from servo_cli.params import PAPER_A, Param
from servo_cli.placeholders import placeholders

PositiveFloat = Annotated[float, Field(gt=0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class RigSpec(_Model):
    """The rig's imperfections (``[rig]``); each switched off by 0 (``servo_cli.effects``)."""

    u_bound: PositiveFloat = 1.0
    dead_zone: Annotated[float, Field(ge=0, lt=1)] = 0.0
    encoder_counts: Annotated[int, Field(ge=0)] = 0
    tach_noise: Annotated[float, Field(ge=0, le=0.5)] = 0.0
    tach_full_scale: PositiveFloat = 4.0
    angle_noise: Annotated[float, Field(ge=0)] = 0.0
    calibrated: dict[str, str] = Field(default_factory=dict)


class BangBangSpec(_Model):
    """Open-loop schedule +1 on [0, t1), -1 on [t1, T), 0 afterwards."""

    kind: Literal["bang_bang"]
    t1: PositiveFloat
    T: PositiveFloat

    @model_validator(mode="after")
    def _order(self) -> BangBangSpec:
        if self.T <= self.t1:
            raise ValueError(f"T must exceed t1 (got t1 = {self.t1}, T = {self.T})")
        return self


class SwitchingCurveSpec(_Model):
    """The regulator of Eq. (14); with ``M`` the time-suboptimal variant of Sec. 3.1."""

    kind: Literal["switching_curve"]
    M: PositiveFloat | None = None
    decay: Literal["compound", "proportional"] = "compound"


ControllerSpec = Annotated[BangBangSpec | SwitchingCurveSpec, Field(discriminator="kind")]


class RunSpec(_Model):
    """One simulated run (``[[runs]]``)."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")]
    label: str
    plant: Literal["rig", "nonlinear", "linear"]
    controller: ControllerSpec
    x0: tuple[float, float] = (0.0, 0.0)
    t_final: PositiveFloat | None = None
    rig: dict[str, float] = Field(default_factory=dict)
    """Overrides of ``[rig]`` for this run only (a variant beside the reference runs)."""


class TimeOptimalAnalysis(_Model):
    """The time-optimal t1 and T of a model: closed form (linear) or quadrature (nonlinear).

    Metrics ``NAME.t1``, ``NAME.T``, ``NAME.x2_peak``; ``NAME`` is ``name`` or the model.
    ``params`` overrides the spec's parameters for this analysis only (a variant such as
    c = 3.05 computed beside the reference, so a reason can quote it as a placeholder).
    """

    kind: Literal["time_optimal"]
    model: Literal["linear", "nonlinear"]
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")] | None = None
    params: dict[str, float] = Field(default_factory=dict)


class _Bracketed(_Model):
    @model_validator(mode="after")
    def _ordered(self) -> _Bracketed:
        lo, hi = self.bracket  # type: ignore[attr-defined]
        if not lo < hi:
            raise ValueError(f"bracket = [{lo}, {hi}] must have lo < hi")
        return self


class SwitchingTimeSearch(_Bracketed):
    """Search the switching time t1 of a bang-bang run that zeroes its angle error at T."""

    kind: Literal["switching_time_search"]
    run: str
    bracket: tuple[PositiveFloat, PositiveFloat] = (1.5, 1.75)


Reading = Literal["at_T", "at_rest"]
"""Where a bang-bang run's relative angle error is read: the encoder angle at the horizon T, or
the angle once the motor has come to rest after the control is switched off (end of the run)."""


class Calibration(_Bracketed):
    """Recompute a calibrated rig constant: the value giving a run's angle error [%]."""

    kind: Literal["calibration"]
    param: Literal["dead_zone"]
    run: str
    target: float
    bracket: tuple[float, float]
    reading: Reading = "at_T"


class Readings(_Bracketed):
    """Both readings of a bang-bang angle error (exp3): calibrate on one run, predict another.

    For each reading the rig constant ``param`` is calibrated so that run ``calibrate`` gives
    ``target`` [%]; run ``predict`` is then simulated on that rig (a prediction, not a fit).
    """

    kind: Literal["readings"]
    param: Literal["dead_zone"]
    calibrate: str
    target: float
    predict: str
    paper_prediction: float
    bracket: tuple[float, float]


class ModelError(_Model):
    """Errors eps = nominal-model simulation minus rig (Fig. 5 of paper A)."""

    kind: Literal["model_error"]
    pairs: list[tuple[str, str]]
    t_from: float = 0.0


class PluginAnalysis(_Model):
    """An analysis registered in ``servo_cli.plugins.ANALYSES``; ``options`` per its model."""

    kind: str
    options: dict[str, Any] = Field(default_factory=dict)

    @model_validator(mode="before")
    @classmethod
    def _known_kind(cls, data: Any) -> Any:
        kind = data.get("kind") if isinstance(data, dict) else None
        if not isinstance(kind, str) or kind not in plugins.ANALYSES:
            known = sorted([*BUILTIN_ANALYSES, *plugins.ANALYSES])
            raise ValueError(f"unknown analysis kind {kind!r}; known: {', '.join(known)}")
        return data

    @model_validator(mode="after")
    def _valid_options(self) -> PluginAnalysis:
        try:
            plugins.options_model(self.kind).model_validate(self.options)
        except ValidationError as exc:
            raise ValueError(_format_error(f"options of {self.kind!r}", exc)) from None
        return self

    def validated_options(self) -> BaseModel:
        """Return the options as their registered model."""
        return plugins.options_model(self.kind).model_validate(self.options)


BUILTIN_ANALYSES = (
    "time_optimal",
    "switching_time_search",
    "calibration",
    "readings",
    "model_error",
)


def _analysis_tag(value: Any) -> str:
    kind = value.get("kind") if isinstance(value, dict) else getattr(value, "kind", None)
    return kind if isinstance(kind, str) and kind in BUILTIN_ANALYSES else "plugin"


AnalysisSpec = Annotated[
    Annotated[TimeOptimalAnalysis, Tag("time_optimal")]
    | Annotated[SwitchingTimeSearch, Tag("switching_time_search")]
    | Annotated[Calibration, Tag("calibration")]
    | Annotated[Readings, Tag("readings")]
    | Annotated[ModelError, Tag("model_error")]
    | Annotated[PluginAnalysis, Tag("plugin")],
    Discriminator(_analysis_tag),
]


class MarkSpec(_Model):
    """A paper value drawn on a figure: ``time`` as a vertical line at the reported time,
    ``angle_error`` as a point at (t, x1f (1 + value / 100)) for a reported error in %,
    ``steady_error`` as a point at x1f (1 - value / 100) at the end of the run (or at ``t``)."""

    quantity: str
    kind: Literal["time", "angle_error", "steady_error"]
    t: float | None = None


class PlotSpec(_Model):
    """One figure (``[[plots]]``)."""

    kind: str
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")]
    title: str
    runs: list[str] = Field(default_factory=list)
    t_from: float = 0.0
    marks: list[MarkSpec] = Field(default_factory=list)

    @model_validator(mode="after")
    def _known(self) -> PlotSpec:
        if self.kind not in BUILTIN_PLOTS and self.kind not in plugins.PLOTS:
            known = sorted([*BUILTIN_PLOTS, *plugins.PLOTS])
            raise ValueError(f"unknown plot kind {self.kind!r}; known: {', '.join(known)}")
        return self


BUILTIN_PLOTS = ("phase_plane", "states", "errors", "g_characteristic")


class MetricsSpec(_Model):
    """Definitions behind the per-run metrics (``servo_cli.metrics``)."""

    u_off: PositiveFloat = 0.01
    band_x1: PositiveFloat = 0.01
    band_x2: PositiveFloat = 0.05


_BandEnd = Annotated[float, Field(allow_inf_nan=True)]
Band = tuple[_BandEnd, _BandEnd]
"""A closed interval ``[lo, hi]`` (``inf`` allowed, NaN not) that a measured value must stay in."""


class Reported(_Model):
    """A number the paper reports, and how it is compared (``[reported.NAME]``).

    How the reproduced value was obtained decides its status (``servo_cli.metrics.compare``):
    computed and within ``tolerance`` is ``reproduced``; ``calibrated`` names the constant that
    was fitted to this very number (agreement by construction, status ``calibrated``);
    ``by_construction`` says why the value is an input or follows from a definition (status
    ``by_construction``). A value outside the tolerance is a ``deviation`` only with a
    ``reason``, and a reason is a measured claim: ``expected`` is the band of the value it
    explains, ``evidence`` the bands of further metrics its words rest on (a t statistic, an
    effect size). A value or an evidence metric outside its band is ``fail``.
    """

    paper: float
    unit: str
    source: str
    metric: str
    tolerance: Annotated[float, Field(ge=0)]
    relative: bool = False
    reason: str | None = None
    expected: Band | None = None
    evidence: dict[str, Band] = Field(default_factory=dict)
    calibrated: str | None = None
    by_construction: str | None = None
    note: str | None = None

    @model_validator(mode="after")
    def _how_obtained(self) -> Reported:
        ways = [k for k in ("reason", "calibrated", "by_construction") if getattr(self, k)]
        if len(ways) > 1:
            raise ValueError(f"give one of reason, calibrated, by_construction (got {ways})")
        if self.reason and self.expected is None:
            raise ValueError("a reason needs expected = [lo, hi], the band of what it explains")
        for key in ("reason", "note"):
            placeholders(getattr(self, key) or "")  # ValueError: malformed brace or format spec
        for name, (lo, hi) in [("expected", self.expected or (0.0, 0.0)), *self.evidence.items()]:
            if not lo <= hi:
                raise ValueError(f"band {name} = [{lo}, {hi}] is empty (lo > hi)")
        return self


class ExperimentSpec(_Model):
    """A whole experiment, as written in ``experiments/EXP.toml``."""

    id: Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")]
    title: str
    paper: Literal["A", "B"]
    source: str
    description: str = ""
    seed: Annotated[int, Field(ge=0)]
    ts: PositiveFloat = 0.01
    t_final: PositiveFloat
    substeps: Annotated[int, Field(ge=1, le=1000)] = 10
    params: dict[str, float] = Field(default_factory=dict)
    rig: RigSpec = RigSpec()
    metrics: MetricsSpec = MetricsSpec()
    runs: list[RunSpec] = Field(default_factory=list)
    analyses: list[AnalysisSpec] = Field(default_factory=list)
    plots: list[PlotSpec] = Field(default_factory=list)
    reported: dict[str, Reported] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _consistent(self) -> ExperimentSpec:
        if self.ts > self.t_final:
            raise ValueError(f"ts = {self.ts} s exceeds t_final = {self.t_final} s")
        table = parameter_table(self.paper)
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
            try:
                RigSpec.model_validate(self.rig.model_dump() | r.rig)
            except ValidationError as exc:
                raise ValueError(_format_error(f"run {r.name!r}: rig", exc)) from None
            t_final = r.t_final or self.t_final
            if self.ts > t_final:
                raise ValueError(f"ts = {self.ts} s exceeds run {r.name!r}'s t_final = {t_final} s")
            T = getattr(r.controller, "T", None)
            if T is not None and T > t_final:
                raise ValueError(
                    f"run {r.name!r}: horizon T = {T} s exceeds its t_final = {t_final} s"
                )
        for a in self.analyses:
            bad = sorted(set(getattr(a, "params", {})) - set(table))
            if bad:
                raise ValueError(f"analysis {a.kind!r}: unknown parameter {bad[0]!r}")
        for a in self.analyses:
            refs = [getattr(a, k) for k in ("run", "calibrate", "predict") if hasattr(a, k)]
            refs += [n for p in getattr(a, "pairs", []) for n in p]
            for ref in refs:
                if ref not in names:
                    raise ValueError(f"analysis {a.kind!r} names unknown run {ref!r}")
        for name, rep in self.reported.items():
            texts = f"{rep.reason or ''} {rep.note or ''}"
            for metric in [rep.metric, *rep.evidence, *(m for m, _ in placeholders(texts))]:
                self._check_run_metric(f"reported.{name}", metric)
        for p in self.plots:
            for ref in p.runs:
                if ref not in names:
                    raise ValueError(f"plot {p.name!r} names unknown run {ref!r}")
            for mark in p.marks:
                if mark.quantity not in self.reported:
                    raise ValueError(f"plot {p.name!r} marks unknown quantity {mark.quantity!r}")
                if mark.kind == "angle_error" and mark.t is None:
                    raise ValueError(f"plot {p.name!r}: an angle_error mark needs t")
        return self

    def _check_run_metric(self, where: str, metric: str) -> None:
        """Refuse ``RUN.NAME`` where RUN is a run of this spec and NAME no per-run metric of it.

        Metrics of analyses are known only once they have run (``metrics.compare`` checks them).
        """
        run_name, _, name = metric.partition(".")
        runs = {r.name: r for r in self.runs}
        if run_name not in runs:
            return
        bang_bang = isinstance(runs[run_name].controller, BangBangSpec)
        known = [m for m in METRIC_UNITS if bang_bang or m not in BANG_BANG_METRICS]
        if name not in known:
            near = difflib.get_close_matches(name, known, n=2, cutoff=0.5)
            hint = f" (nearest: {', '.join(f'{run_name}.{n}' for n in near)})" if near else ""
            raise ValueError(f"{where}: run {run_name!r} has no metric {name!r}{hint}")

    def param(self, name: str) -> float:
        """Return parameter ``name`` of the paper's table, with this spec's override if any."""
        return self.params.get(name, parameter_table(self.paper)[name].value)

    def param_values(self) -> dict[str, float]:
        """Return the paper's whole parameter table with this spec's overrides applied."""
        return {k: self.param(k) for k in parameter_table(self.paper)}


def parameter_table(paper: str) -> Mapping[str, Param]:
    """Return the parameter table of paper ``A`` or ``B``."""
    return PAPER_A if paper == "A" else PAPER_B


class SweepSpec(_Model):
    """A built-in sweep (``experiments/sweeps/NAME.toml``): options of ``servo sweep``."""

    experiment: str
    title: str
    description: str = ""
    vary: Annotated[list[str], Field(min_length=1)]
    seeds: Annotated[int, Field(ge=1)] = 1
    set: list[str] = Field(default_factory=list)
    runs: list[str] = Field(default_factory=list)
    metrics: list[str] = Field(default_factory=list)


def load_sweep(name: str) -> SweepSpec:
    """Load and validate the built-in sweep ``name`` or raise ``SpecError``."""
    path = SWEEPS_DIR / f"{name}.toml"
    try:
        return SweepSpec.model_validate(read(path))
    except ValidationError as exc:
        raise SpecError(_format_error(str(path), exc)) from None


def _key(part: object) -> str:
    """A key of an error location as the user wrote it, quoted if it is not plain text."""
    text = str(part)
    plain = text and text.isprintable() and text.strip() == text and "." not in text
    return text if plain else repr(text)


def _format_error(source: str, err: ValidationError) -> str:
    # a typo'd key also makes its correct spelling "missing": name the typo first
    errors = sorted(err.errors(), key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    loc = ".".join(_key(p) for p in first["loc"] if p != "plugin") or "(top level)"
    msg = " ".join(first["msg"].removeprefix("Value error, ").split())
    if first["type"] == "extra_forbidden":
        msg = "unknown key (a typo?)"
    extra = f" (and {err.error_count() - 1} more)" if err.error_count() > 1 else ""
    return f"{source}: {loc}: {msg}{extra}"


def parse_override(item: str) -> tuple[list[str], Any]:
    """Split ``key.path=value`` into its path and a TOML-typed value (string as fallback)."""
    if "=" not in item:
        raise SpecError(f"--set {item!r}: expected key.path=value")
    key, raw = item.split("=", 1)
    if "\n" in raw or "\r" in raw:
        raise SpecError(f"--set {item!r}: one value per --set (no line breaks)")
    if key.strip() == "id":
        raise SpecError("--set id=...: a variant keeps its experiment's id; write a spec file")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key.strip().split("."), value


def _apply(data: dict[str, Any], path: list[str], value: Any, item: str) -> None:
    node: Any = data
    for i, part in enumerate(path[:-1]):
        if isinstance(node, list):
            matches = [r for r in node if isinstance(r, dict) and r.get("name") == part]
            if not matches:  # entries without names by kind (if unique): analyses.datasheet
                matches = [r for r in node if isinstance(r, dict) and r.get("kind") == part]
                if len(matches) > 1:
                    raise SpecError(f"--set {item}: {len(matches)} entries of kind {part!r}; "
                                    "use the index")  # fmt: skip
            if not matches and part.isdigit() and int(part) < len(node):
                matches = [node[int(part)]]  # or by index: analyses.0
            if not matches:
                raise SpecError(f"--set {item}: no entry named {part!r} in {'.'.join(path[:i])}")
            node = matches[0]
        else:
            node = node.setdefault(part, {})
            if not isinstance(node, dict | list):
                raise SpecError(f"--set {item}: {'.'.join(path[: i + 1])} is not a section")
    if not isinstance(node, dict):
        where = ".".join(path[:-1])
        raise SpecError(f"--set {item}: {where} is a list; name an entry ({where}.NAME.key=value)")
    node[path[-1]] = value


def spec_path(exp_id: str, directory: Path = EXPERIMENTS_DIR) -> Path:
    """Return the spec file of experiment ``exp_id`` (or a path to a .toml file) or raise."""
    if exp_id.endswith(".toml"):
        path = Path(exp_id)
        if path.exists() and not path.is_file():
            raise SpecError(f"{exp_id!r} is not a regular file")
        if not path.is_file():
            raise SpecError(f"no spec file {exp_id!r}")
        return path
    path = directory / f"{exp_id}.toml"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in directory.glob("*.toml")))
        raise SpecError(f"unknown experiment {exp_id!r} (known: {known})")
    return path


def read(path: Path) -> dict[str, Any]:
    """Return the raw TOML data of a spec file (not yet validated).

    Raises
    ------
    SpecError
        The file cannot be read, is not UTF-8 text, is not TOML, or nests too deeply.
    """
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise SpecError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(
            f"{path}: not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})"
        ) from None
    if "\x00" in text:
        raise SpecError(f"{path}: not a text file (it holds NUL bytes)")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise SpecError(f"{path}: not valid TOML: arrays or tables nested too deeply") from None


def validate(
    data: dict[str, Any],
    source: str,
    overrides: list[str] | None = None,
    seed: int | None = None,
) -> ExperimentSpec:
    """Apply ``key.path=value`` overrides and a seed to raw spec data, then validate it.

    Parameters
    ----------
    data : dict
        Raw spec data (``read``); it is not modified.
    source : str
        Where the data came from, for error messages.
    overrides : list of str
        ``key.path=value`` items; a run is addressed by name (``runs.opt.controller.t1=1.6``),
        an unnamed list entry by its kind if unique (``analyses.datasheet.options.rel_tol=0.05``)
        or by index (``analyses.0.options.rel_tol=0.05``).
    seed : int, optional
        Replaces the spec's seed.
    """
    try:
        data = copy.deepcopy(data)
        for item in overrides or []:
            key_path, value = parse_override(item)
            _apply(data, key_path, value, item)
        if seed is not None:
            data["seed"] = seed
        return ExperimentSpec.model_validate(data)
    except ValidationError as exc:
        raise SpecError(_format_error(source, exc)) from None
    except RecursionError:
        raise SpecError(f"{source}: values nested too deeply") from None


def load(path: Path, overrides: list[str] | None = None, seed: int | None = None) -> ExperimentSpec:
    """Load, override and validate a spec file (``read`` then ``validate``)."""
    return validate(read(path), str(path), overrides, seed)


def resolved(spec: ExperimentSpec) -> dict[str, Any]:
    """Return the spec as data with every default filled in and the whole parameter table.

    Written as TOML (``to_toml``) it is a spec file that ``servo run`` accepts back and that
    resolves to the same spec (``spec_hash``).
    """
    return spec.model_dump(mode="python", exclude_none=True) | {"params": spec.param_values()}


def to_toml(spec: ExperimentSpec) -> str:
    """Return the resolved spec (``resolved``) as a TOML document."""
    import tomli_w

    return tomli_w.dumps(resolved(spec), multiline_strings=True)


def spec_hash(spec: ExperimentSpec) -> str:
    """Return the SHA-256 of the resolved spec's canonical JSON.

    The parameters enter as the paper's whole table with the spec's overrides applied, so an
    override that restates a table value (``--set params.c=2.99``) leaves the hash as it is.
    """
    data = spec.model_dump(mode="json") | {"params": spec.param_values()}
    canon = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canon.encode()).hexdigest()
