"""Runs side by side: the one batching function of runs, sweeps and analyses.

``simulate_batch`` advances resolved runs (``servo_cli.sim.resolve.ResolvedRun``) that share
the sampling grid and the types of their plant, rig and controller in one simulation: their
plants and rigs are stacked (``stack`` puts their differences into per-run arrays), their
controllers too where they are of one type, and controllers of different types side by side
(``Stacked``). Each run keeps its own generators, so its trajectory is the one it has alone.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from servo_cli.errors import SpecError
from servo_cli.sim.resolve import ResolvedRun, generators
from servo_cli.sim.simulate import Controller, Trajectory, simulate

T = TypeVar("T")


def simulate_batch(
    runs: Sequence[ResolvedRun], progress: Callable[[float], None] | None = None
) -> list[Trajectory]:
    """Simulate resolved runs, batching those that can share one simulation.

    Runs of one sampling grid (ts, t_final, substeps) and one type of plant and of rig advance
    together, the runs of each controller type next to each other; a group whose objects cannot
    be stacked (``stack`` refuses) is simulated run by run. Returns one trajectory per run (all
    its replicates), in the order given. ``progress`` is told the share of the runs' samples
    done (0 to 1), a hundred times per simulation.
    """
    groups: dict[tuple[object, ...], list[int]] = {}
    for i, r in enumerate(runs):
        key = (r.ts, r.t_final, r.substeps, type(r.plant), type(r.rig))
        groups.setdefault(key, []).append(i)
    out: dict[int, Trajectory] = {}
    samples = [round(r.t_final / r.ts) for r in runs]
    total, done = max(sum(samples), 1), 0

    def told(width: int, k: int, n: int) -> None:
        if progress is not None:
            progress((done + k * width) / total)

    for members in groups.values():
        kinds = list(dict.fromkeys(type(runs[i].controller) for i in members))
        ordered = [i for k in kinds for i in members if type(runs[i].controller) is k]
        try:
            tr = _simulate_together(
                [runs[i] for i in ordered], kinds, functools.partial(told, len(ordered))
            )
        except SpecError:
            for i in ordered:
                out[i] = _simulate_together(
                    [runs[i]], [type(runs[i].controller)], functools.partial(told, 1)
                )
                done += samples[i]
            continue
        done += sum(samples[i] for i in ordered)
        start = 0
        for i in ordered:
            out[i] = tr.lanes(start, runs[i].replicates)
            start += runs[i].replicates
    return [out[i] for i in range(len(runs))]


def _simulate_together(
    runs: list[ResolvedRun], kinds: list[type], progress: Callable[[int, int], None]
) -> Trajectory:
    """One simulation of ``runs`` (grouped by controller type, in ``kinds`` order)."""
    lanes = [r for r in runs for _ in range(r.replicates)]
    plant = stack([r.plant for r in lanes])
    rig = stack([r.rig for r in lanes])
    parts = [[r for r in lanes if type(r.controller) is k] for k in kinds]
    controllers = [stack([r.controller for r in part]) for part in parts]
    controller = (
        controllers[0]
        if len(controllers) == 1
        else Stacked(controllers, [len(part) for part in parts])
    )
    x0 = np.stack([r.x0 for r in lanes])
    rngs = [g for r in runs for g in generators(r.seeds)]
    first = runs[0]
    return simulate(
        plant, controller, rig, x0, first.ts, first.t_final, rngs, first.substeps, progress
    )


def stack(objects: Sequence[T]) -> T:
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
    if not dataclasses.is_dataclass(first) or isinstance(first, type):
        raise SpecError(f"{type(first).__name__} is no dataclass: its runs cannot share a batch")
    # a class that holds arrays of one value per run names them; the fields are read by name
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


def _same(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b)))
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
