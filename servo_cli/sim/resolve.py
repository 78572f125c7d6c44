"""From a validated spec to the objects of a run: plant, rig effects, controller, generators.

The only place where the names in a spec's ``[[runs]]`` become objects: ``resolve_runs`` looks
every kind up once in the papers' registry (``servo_cli.kinds.registry``) and returns one
``ResolvedRun`` per run, which the simulation and the measurement use without another lookup.
Nothing here knows a paper.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from servo_cli.errors import SpecError
from servo_cli.kinds import registry
from servo_cli.kinds.context import RunContext, context, rig_spec
from servo_cli.kinds.kind import AnalysisKind, ControllerKind, FigureKind
from servo_cli.kinds.options import KindOptions
from servo_cli.sim.effects import Rig
from servo_cli.sim.simulate import Controller, Plant, Trajectory
from servo_cli.spec.schema import ExperimentSpec, RigSpec, RunSpec


def rig_of(r: RigSpec) -> Rig:
    """Return the effects of a ``[rig]`` table (encoder counts to increments, noise in SI)."""
    return Rig(
        u_bound=r.u_bound,
        dead_zone=r.dead_zone,
        encoder_step=2.0 * math.pi / r.encoder_counts if r.encoder_counts else 0.0,
        tach_noise_std=r.tach_noise * r.tach_full_scale,
        angle_noise_std=r.angle_noise,
        load_torque=r.load_torque,
        load_interval=r.load_interval,
        load_offset=r.load_offset,
    )


def build_rig(spec: ExperimentSpec, run: RunSpec | None = None) -> Rig:
    """Return the rig effects of the spec, with a run's own overrides."""
    return rig_of(rig_spec(spec, run))


def build_plant(spec: ExperimentSpec, run: RunSpec) -> tuple[Plant, Rig]:
    """Return the plant of a run and the effects it sees: the rig, or ideal I/O.

    A nominal model (a plant kind with ``rig = False``) sees only the saturation bound.

    Raises
    ------
    SpecError
        The plant's arithmetic overflows on the spec's parameters (``params.l = 1e308``).
    """
    paper, kind = registry.plant_kind(run.plant)
    try:
        plant = kind.build(spec.params_of(paper.key))
    except OverflowError as exc:  # a parameter like 1e308 whose square is no float
        raise SpecError(
            f"{spec.id}: run {run.name!r}: the {run.plant!r} plant overflows on these "
            f"parameters ({exc}); some [params] value is far outside any physical range"
        ) from None
    rig = build_rig(spec, run) if kind.rig else Rig(u_bound=rig_spec(spec, run).u_bound)
    return plant, rig


def build_controller(spec: ExperimentSpec, run: RunSpec) -> Controller:
    """Return the controller of a run."""
    _, kind = registry.controller_kind(run.controller.kind)
    return kind.build(run.controller, context(spec, run))


@dataclass(frozen=True)
class ResolvedRun:
    """One run of a spec with every name turned into its object, once.

    Attributes
    ----------
    name : str
        The run's name in the spec.
    plant, rig, controller
        The plant, the rig's effects it sees and the controller (``servo_cli.sim.simulate``).
    x0 : numpy.ndarray
        Initial state (nx,).
    seeds : list of numpy.random.SeedSequence
        One per replicate (``seed_sequences``); ``generators`` gives fresh draws from them.
    ts, t_final : float
        Sample period and length of the run [s].
    substeps : int
        RK4 steps per sample period.
    kind : ControllerKind
        The controller's kind (its per-run metrics), with its ``options`` and ``ctx``.
    """

    name: str
    plant: Plant
    rig: Rig
    controller: Controller
    x0: NDArray[np.float64]
    seeds: list[np.random.SeedSequence]
    ts: float
    t_final: float
    substeps: int
    kind: ControllerKind[KindOptions]
    options: KindOptions
    ctx: RunContext

    @property
    def replicates(self) -> int:
        """Number of replicates (noise seeds) of the run."""
        return len(self.seeds)

    def measure(self, tr: Trajectory) -> dict[str, float]:
        """Return the per-run metrics of this run's trajectory (its kind's ``metrics``).

        A run with replicates gets the mean of each metric over its replicates (NaN ignored;
        NaN where every replicate is NaN).
        """
        lanes = [self.kind.metrics(self.options, self.ctx, tr.lane(i)) for i in range(tr.n_runs)]
        if len(lanes) == 1:
            return lanes[0]
        out = {}
        for key in lanes[0]:
            values = np.array([lane[key] for lane in lanes], dtype=float)
            finite = values[np.isfinite(values)]
            out[key] = float(np.mean(finite)) if finite.size else math.nan
        return out


def resolve_run(spec: ExperimentSpec, run: RunSpec, seed_index: int | None = None) -> ResolvedRun:
    """Return ``run`` of ``spec`` resolved into its objects (``seed_index``: a sweep's seed)."""
    plant, rig = build_plant(spec, run)
    _, kind = registry.controller_kind(run.controller.kind)
    ctx = context(spec, run)
    return ResolvedRun(
        name=run.name,
        plant=plant,
        rig=rig,
        controller=kind.build(run.controller, ctx),
        x0=initial_state(run, plant),
        seeds=seed_sequences(spec, run, seed_index),
        ts=spec.ts,
        t_final=run.t_final or spec.t_final,
        substeps=spec.substeps,
        kind=kind,
        options=run.controller,
        ctx=ctx,
    )


def resolve_runs(spec: ExperimentSpec, seed_index: int | None = None) -> list[ResolvedRun]:
    """Return every run of ``spec`` resolved (``resolve_run``), in the spec's order."""
    return [resolve_run(spec, run, seed_index) for run in spec.runs]


def stream_index(spec: ExperimentSpec, run: RunSpec) -> int:
    """Return the index of the first run sharing this run's stream (its own index if none)."""
    key = run.stream or run.name
    return next(i for i, r in enumerate(spec.runs) if (r.stream or r.name) == key)


def seed_sequences(
    spec: ExperimentSpec, run: RunSpec, seed_index: int | None = None
) -> list[np.random.SeedSequence]:
    """Return one seed sequence per replicate of a run.

    Run j (``stream_index``) draws from ``SeedSequence(seed, spawn_key=(j,))``, child j of
    ``SeedSequence(seed).spawn(len(runs))``; replicate r of a run with replicates from
    ``spawn_key=(j, r)``. A sweep's seed index s goes first: ``(s, j)`` and ``(s, j, r)``.
    """
    j = stream_index(spec, run)
    head = (j,) if seed_index is None else (seed_index, j)
    if run.replicates == 1:
        return [np.random.SeedSequence(spec.seed, spawn_key=head)]
    return [np.random.SeedSequence(spec.seed, spawn_key=(*head, r)) for r in range(run.replicates)]


def generators(seqs: list[np.random.SeedSequence]) -> list[np.random.Generator]:
    """Return a fresh generator per seed sequence (the same draws on every call)."""
    return [np.random.default_rng(s) for s in seqs]


def initial_state(run: RunSpec, plant: Plant) -> np.ndarray:
    """Return the run's x0, or the plant's state of rest at zero when the spec gives none."""
    if run.x0 and len(run.x0) != plant.nx:
        raise SpecError(
            f"run {run.name!r}: x0 has {len(run.x0)} entries, plant {run.plant!r} has "
            f"{plant.nx} states"
        )
    return np.asarray(run.x0, dtype=float) if run.x0 else np.zeros(plant.nx)


@dataclass(frozen=True)
class ResolvedAnalysis:
    """An analysis of a spec with its kind looked up: its options, its kind, its paper's table."""

    options: KindOptions
    kind: AnalysisKind[KindOptions]
    params: Mapping[str, float]


@dataclass(frozen=True)
class Resolved:
    """A whole spec resolved once: its runs, analyses and figures as objects, and the units the
    record needs (the control's, the per-run metrics'), so nothing after looks a name up."""

    runs: list[ResolvedRun]
    analyses: list[ResolvedAnalysis]
    figures: dict[str, FigureKind]
    u_unit: str
    metric_units: Mapping[str, str]


def resolve(spec: ExperimentSpec) -> Resolved:
    """Return ``spec`` resolved: every kind it names looked up once (``Resolved``)."""
    analyses = []
    for a in spec.analyses:
        paper, kind = registry.analysis_kind(a.kind)
        analyses.append(ResolvedAnalysis(a, kind, spec.params_of(paper.key)))
    return Resolved(
        runs=resolve_runs(spec),
        analyses=analyses,
        figures={plot.name: registry.figure_kind(plot.kind)[1] for plot in spec.plots},
        u_unit=registry.paper(spec.paper).u_unit,
        metric_units=registry.metric_units(),
    )
