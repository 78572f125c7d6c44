"""From a validated spec to results: simulate the runs, measure them, analyse, compare.

``run(spec)`` simulates every run (``servo_cli.sim.resolve`` turns its names into objects), computes
each run's metrics, runs the spec's analyses (``servo_cli.kinds.context``: each returns its output,
merged here with name collisions refused) and compares the metrics with the paper. It does no
I/O (``servo_cli.record.outputs`` writes the files).
"""

from __future__ import annotations

from collections.abc import Callable
from types import MappingProxyType

import numpy as np

from servo_cli.defaults import MAX_SAMPLES
from servo_cli.errors import SolverError
from servo_cli.kinds.context import AnalysisContext, Output, Result
from servo_cli.record.budget import check_size
from servo_cli.record.comparison import compare
from servo_cli.sim.batch import simulate_batch
from servo_cli.sim.resolve import Resolved, generators, resolve, resolve_run
from servo_cli.sim.simulate import Trajectory, simulate
from servo_cli.spec.schema import ExperimentSpec, RunSpec, spec_values


def simulate_run(
    spec: ExperimentSpec,
    run: RunSpec,
    rngs: list[np.random.Generator] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Simulate one run of the spec (all its replicates in one batch); ``rngs`` replace its
    generators (an analysis' own draws)."""
    r = resolve_run(spec, run)
    rngs = rngs if rngs is not None else generators(r.seeds)
    return simulate(r.plant, r.controller, r.rig, r.x0, r.ts, r.t_final, rngs, r.substeps)


def _quiet(step: str) -> None:
    """The default ``on_step``: tell nobody."""


def analyse(
    spec: ExperimentSpec,
    resolved: Resolved,
    output: Output,
    on_step: Callable[[str], None] = _quiet,
) -> None:
    """Run the spec's analyses in order, merging each one's output into ``output``; name each
    to ``on_step`` as it starts."""
    for a in resolved.analyses:
        on_step(f"analysis {a.options.kind}")
        ctx = AnalysisContext(
            spec=spec,
            params=MappingProxyType(dict(a.params)),
            trajectories=MappingProxyType(dict(output.trajectories)),
            metrics=MappingProxyType(dict(output.metrics)),
            u_unit=resolved.u_unit,
        )
        output.merge(a.kind.analyse(a.options, ctx), f"{spec.id}: analysis {a.options.kind!r}")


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
    resolved = resolve(spec)

    def shares(done: float) -> None:
        on_step(f"simulating {len(spec.runs)} runs: {100 * done:.0f} %")

    for run, tr in zip(resolved.runs, simulate_batch(resolved.runs, shares), strict=True):
        bad = ~np.isfinite(tr.x).all(axis=(0, 2))
        if bad.any():  # a diverged simulation is never a result: no metric, no figure
            raise SolverError(
                f"{spec.id}: run {run.name!r}: the simulation diverged (state not finite "
                f"from t = {tr.t[np.argmax(bad)]:.4g} s); a smaller ts or more substeps may help"
            )
        metrics = {f"{run.name}.{k}": v for k, v in run.measure(tr).items()}
        output.merge(
            Output(metrics=metrics, trajectories={run.name: tr}), f"{spec.id}: run {run.name!r}"
        )
    analyse(spec, resolved, output, on_step)
    params = {f"params.{k}": v for k, v in spec.param_values().items()}
    result = Result(
        spec=spec,
        trajectories=output.trajectories,
        metrics=output.metrics,
        tables=output.tables,
        figures=resolved.figures,
        u_unit=resolved.u_unit,
        metric_units=resolved.metric_units,
    )
    result.comparison = compare(result.metrics | params | spec_values(spec), spec.reported)
    return result
