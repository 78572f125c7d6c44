"""From a validated spec to the objects of a run: plant, rig effects, controller, generators.

The only place where the names in a spec's ``[[runs]]`` become objects; every kind is looked up
in the papers' registry (``servo_cli.kinds.registry``), so nothing here knows a paper.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from servo_cli.errors import SpecError
from servo_cli.kinds import registry
from servo_cli.kinds.context import context, rig_spec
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


def run_metrics(spec: ExperimentSpec, run: RunSpec, tr: Trajectory) -> dict[str, float]:
    """Return the per-run metrics of a run's trajectory (its controller kind's ``metrics``).

    A run with replicates gets the mean of each metric over its replicates (NaN ignored; NaN
    where every replicate is NaN).
    """
    _, kind = registry.controller_kind(run.controller.kind)
    measure = kind.metrics
    ctx = context(spec, run)
    lanes = [measure(run.controller, ctx, tr.lane(i)) for i in range(tr.n_runs)]
    if len(lanes) == 1:
        return lanes[0]
    out = {}
    for key in lanes[0]:
        values = np.array([lane[key] for lane in lanes], dtype=float)
        out[key] = float(np.mean(values[np.isfinite(values)])) if np.isfinite(values).any() \
            else math.nan  # fmt: skip
    return out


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


def stack(objects: list[Any]) -> Any:
    """Return one dataclass whose fields hold one value per object where the objects differ.

    All objects must be of one dataclass type; fields that agree stay as they are. Differing
    numbers become an array (one per run), differing nested dataclasses are stacked in turn, and
    differing arrays are stacked along a new first axis only for the fields the class names in
    ``PER_RUN_ARRAYS`` (an array field such as a polynomial's coefficients would otherwise be
    misread). Only the ``init`` fields are stacked (controller state is rebuilt by ``reset``).

    Raises
    ------
    SpecError
        A field differs and cannot hold one value per run.
    """
    first = objects[0]
    per_run_arrays = getattr(first, "PER_RUN_ARRAYS", ())
    kwargs = {}
    for f in dataclasses.fields(first):
        if not f.init:
            continue
        values = [getattr(o, f.name) for o in objects]
        if all(_same(v, values[0]) for v in values):
            kwargs[f.name] = values[0]
        elif all(isinstance(v, int | float) for v in values):
            kwargs[f.name] = np.asarray(values, dtype=float)
        elif all(dataclasses.is_dataclass(v) and type(v) is type(values[0]) for v in values):
            kwargs[f.name] = stack(values)
        elif f.name in per_run_arrays and all(isinstance(v, np.ndarray) for v in values):
            kwargs[f.name] = np.stack(values)
        else:
            raise SpecError(
                f"{type(first).__name__}.{f.name} differs between runs of one batch and is not "
                "a number"
            )
    return type(first)(**kwargs)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(a, b))
    return bool(a == b)


@dataclass
class Stacked:
    """Controllers of different types side by side in one simulated batch.

    The first ``sizes[0]`` runs go to the first controller, the next ``sizes[1]`` to the second,
    and so on, so that one pass of the integrator serves all of them. Signals (``signals``) are
    kept only where every controller records them.
    """

    controllers: list[Controller]
    sizes: list[int]

    def reset(self, n_runs: int) -> None:
        """Reset every controller for its share of the ``n_runs`` runs."""
        if n_runs != sum(self.sizes):
            raise ValueError(f"Stacked controller of {sum(self.sizes)} runs given {n_runs}")
        for controller, n in zip(self.controllers, self.sizes, strict=True):
            controller.reset(n)

    def __call__(self, t: float, y: np.ndarray) -> np.ndarray:
        """Return every controller's command for its runs, in order."""
        edges = np.cumsum([0, *self.sizes])
        return np.concatenate(
            [c(t, y[a:b]) for c, a, b in zip(self.controllers, edges[:-1], edges[1:], strict=True)]
        )

    def signals(self) -> dict[str, np.ndarray]:
        """Return the signals all controllers record, concatenated over the runs."""
        each = [c.signals() for c in self.controllers]
        common = set(each[0]).intersection(*each[1:])
        return {k: np.concatenate([e[k] for e in each]) for k in sorted(common)}
