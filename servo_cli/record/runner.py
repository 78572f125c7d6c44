"""From a validated spec to results: simulate the runs, measure them, analyse, compare.

``run(spec)`` simulates every run (``servo_cli.sim.resolve`` turns its names into objects), computes
each run's metrics, runs the spec's analyses (``servo_cli.kinds.context``: each returns its output,
merged here with name collisions refused) and compares the metrics with the paper. It does no
I/O (``servo_cli.record.outputs`` writes the files).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from types import MappingProxyType

import numpy as np

from servo_cli.defaults import MAX_SAMPLES
from servo_cli.errors import SolverError, SpecError
from servo_cli.kinds import registry
from servo_cli.kinds.context import AnalysisContext, Output, Result
from servo_cli.record.budget import check_size
from servo_cli.record.comparison import compare
from servo_cli.sim.resolve import (
    Stacked,
    build_controller,
    build_plant,
    generators,
    initial_state,
    run_metrics,
    seed_sequences,
    stack,
)
from servo_cli.sim.simulate import Trajectory, simulate
from servo_cli.spec.schema import ExperimentSpec, RunSpec, spec_values


def simulate_run(
    spec: ExperimentSpec,
    run: RunSpec,
    rngs: list[np.random.Generator] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Simulate one run of the spec (all its replicates in one batch); ``progress`` is told
    the samples done (``servo_cli.sim.simulate.simulate``)."""
    plant, rig = build_plant(spec, run)
    rngs = rngs if rngs is not None else generators(seed_sequences(spec, run))
    return simulate(plant, build_controller(spec, run), rig, initial_state(run, plant), spec.ts,
                    run.t_final or spec.t_final, rngs, spec.substeps, progress)  # fmt: skip


def simulate_runs(
    spec: ExperimentSpec, on_step: Callable[[str], None] | None = None
) -> dict[str, Trajectory]:
    """Simulate every run of the spec, batching the runs that can share one simulation.

    Runs with the same length and the same types of plant and rig advance together: their
    plants and rigs are stacked (``servo_cli.sim.resolve.stack`` puts their differences into per-run
    arrays), their controllers too where they are of one type, and controllers of different
    types side by side (``servo_cli.sim.resolve.Stacked``). Each run keeps its own generators
    (``seed_sequences``), so its trajectory is the one it has alone. Runs that cannot be stacked
    are simulated on their own. ``on_step`` is told the share of the samples done
    ("simulating 5 runs: 40 %"), a hundred times per simulation.
    """
    built = {}
    groups: dict[tuple[float, type, type], list[RunSpec]] = {}
    for run in spec.runs:
        plant, rig = build_plant(spec, run)
        controller = build_controller(spec, run)
        built[run.name] = (plant, rig, controller)
        key = (run.t_final or spec.t_final, type(plant), type(rig))
        groups.setdefault(key, []).append(run)
    out: dict[str, Trajectory] = {}
    total, done = sum(round(k[0] / spec.ts) * len(m) for k, m in groups.items()), 0

    def progress(k: int, n: int, width: int = 1) -> None:
        if on_step is not None:
            share = 100 * (done + k * width) / max(total, 1)
            on_step(f"simulating {len(spec.runs)} runs: {share:.0f} %")

    for (t_final, *_), members in groups.items():
        # runs of one controller type next to each other: one stacked controller per type
        kinds = list(dict.fromkeys(type(built[r.name][2]) for r in members))
        runs = [r for k in kinds for r in members if type(built[r.name][2]) is k]
        lanes = [r for r in runs for _ in range(r.replicates)]
        try:
            plant, rig = (stack([built[r.name][i] for r in lanes]) for i in range(2))
            parts = [[r for r in lanes if type(built[r.name][2]) is k] for k in kinds]
            controllers = [stack([built[r.name][2] for r in part]) for part in parts]
        except SpecError:
            for r in runs:
                out[r.name] = simulate_run(spec, r, progress=progress)
                done += round(t_final / spec.ts)
            continue
        controller = (
            controllers[0] if len(controllers) == 1
            else Stacked(controllers, [len(part) for part in parts])
        )  # fmt: skip
        x0 = np.stack([initial_state(r, built[r.name][0]) for r in lanes])
        rngs = [g for r in runs for g in generators(seed_sequences(spec, r))]
        tr = simulate(plant, controller, rig, x0, spec.ts, t_final, rngs, spec.substeps,
                      functools.partial(progress, width=len(runs)))  # fmt: skip
        done += round(t_final / spec.ts) * len(runs)
        start = 0
        for r in runs:
            out[r.name] = tr.lanes(start, r.replicates)
            start += r.replicates
    return {r.name: out[r.name] for r in spec.runs}


def _quiet(step: str) -> None:
    """The default ``on_step``: tell nobody."""


def analyse(spec: ExperimentSpec, output: Output, on_step: Callable[[str], None] = _quiet) -> None:
    """Run the spec's analyses in order, merging each one's output into ``output``; name each
    to ``on_step`` as it starts."""
    for a in spec.analyses:
        on_step(f"analysis {a.kind}")
        paper, kind = registry.analysis_kind(a.kind)
        ctx = AnalysisContext(
            spec=spec,
            params=MappingProxyType(spec.params_of(paper.key)),
            trajectories=MappingProxyType(dict(output.trajectories)),
            metrics=MappingProxyType(dict(output.metrics)),
        )
        output.merge(kind.analyse(a, ctx), f"{spec.id}: analysis {a.kind!r}")


def run(
    spec: ExperimentSpec, max_samples: int = MAX_SAMPLES, on_step: Callable[[str], None] = _quiet
) -> Result:
    """Execute an experiment: simulate its runs, compute metrics and analyses, compare.

    The spec's size is checked first (``check_size``). ``on_step`` is told each step as it
    starts ("simulating 3 runs", "analysis quadratic_optimal"): the CLI's progress line.

    Raises
    ------
    SolverError
        A run diverged (its state is not finite), an analysis' solver failed, or the arithmetic
        overflowed (a setting far outside what the models hold: ``params.l = 1e308``).
    """
    check_size(spec, max_samples)
    try:
        return _execute(spec, on_step)
    except (OverflowError, FloatingPointError) as exc:
        raise SolverError(
            f"{spec.id}: the arithmetic overflowed ({exc}): some setting is far outside the "
            f"range the models hold"
        ) from None


def _execute(spec: ExperimentSpec, on_step: Callable[[str], None]) -> Result:
    """``run`` once the size is checked."""
    output = Output()
    if spec.runs:
        on_step(f"simulating {len(spec.runs)} run{'s' if len(spec.runs) > 1 else ''}")
    for run_spec, tr in zip(spec.runs, simulate_runs(spec, on_step).values(), strict=True):
        bad = ~np.isfinite(tr.x).all(axis=(0, 2))
        if bad.any():  # a diverged simulation is never a result: no metric, no figure
            raise SolverError(
                f"{spec.id}: run {run_spec.name!r}: the simulation diverged (state not finite "
                f"from t = {tr.t[np.argmax(bad)]:.4g} s); a smaller ts or more substeps may help"
            )
        metrics = {f"{run_spec.name}.{k}": v for k, v in run_metrics(spec, run_spec, tr).items()}
        output.merge(Output(metrics=metrics, trajectories={run_spec.name: tr}),
                     f"{spec.id}: run {run_spec.name!r}")  # fmt: skip
    analyse(spec, output, on_step)
    params = {f"params.{k}": v for k, v in spec.param_values().items()}
    result = Result(spec=spec, trajectories=output.trajectories, metrics=output.metrics,
                    tables=output.tables)  # fmt: skip
    result.comparison = compare(result.metrics | params | spec_values(spec), spec.reported)
    return result
