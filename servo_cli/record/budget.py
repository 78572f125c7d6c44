"""What an experiment will cost before it runs: the samples it holds, the time it takes.

An experiment holds every run's trajectories (all replicates) until its files are written, and
an analysis that simulates a grid (a switching-time search, a calibration) holds that grid's
trajectories beside them. ``check_size`` refuses, before anything is allocated, an experiment
whose runs and largest analysis grid together exceed the sample limit (samples counted per
trajectory: runs x replicates x samples); ``estimate_seconds`` is the time those simulations
take on one core, which the CLI prints before a long run. Nothing here simulates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from servo_cli.defaults import MAX_SAMPLES
from servo_cli.errors import SpecError
from servo_cli.spec.schema import ExperimentSpec

PER_SAMPLE_S = 2e-4
"""Seconds per sample of a simulation, whatever its width: the controller, the rig and numpy's
overhead (measured on exp4 with t_final = 400 s: 16.6 s for two simulations of 40,001 samples
at 10 substeps, on the 2-core machine shared with other jobs)."""

PER_SUBSTEP_S = 2.2e-6
"""Seconds per RK4 step of a simulation, whatever its width (the compiled loop's overhead;
exp4 at substeps = 1000, t_final = 40 s: 23.3 s for two simulations of 4,001 samples)."""

LANE_STEPS_PER_S = 5e6
"""RK4 steps per second and trajectory of a wide batch on one core (exp9: 1,604 trajectories of
1,200 samples at 60 substeps in 23 s; the sweeps' estimate uses it too)."""

SLOW_S = 5.0
"""An experiment estimated to take longer says so before it starts (``servo run``)."""

VALUES_PER_SAMPLE = 6
"""Floats a trajectory holds per sample of a two-state plant: x (2), y (2), u_cmd, u (the
estimate of the bytes in a refusal; a third state adds one)."""


CAP = 1e18
"""Samples counted at most per trajectory, and trajectories per grid (beyond any limit; keeps
the counts integers a float can hold)."""


@dataclass(frozen=True)
class Batch:
    """Trajectories held together: ``lanes`` of them, ``size`` samples in all, for ``what``."""

    what: str
    lanes: int
    size: int


def samples_of(spec: ExperimentSpec, t_final: float | None = None) -> int:
    """Samples of one trajectory of length ``t_final`` (the spec's by default): t_final/ts + 1
    (at most ``CAP``: a ratio of 1e308 to 1e-308 is no count of samples, only too many)."""
    return math.floor(min((t_final or spec.t_final) / spec.ts, CAP)) + 1


def batches(spec: ExperimentSpec) -> list[Batch]:
    """The runs' trajectories (all replicates, held to the end), then each analysis' grid.

    An analysis' grid has ``KindOptions.simulated_lanes`` trajectories of the length of the
    first run it names (the spec's ``t_final`` if it names none).
    """
    lanes = sum(r.replicates for r in spec.runs)
    held = sum(r.replicates * samples_of(spec, r.t_final) for r in spec.runs)
    out = [Batch(f"{len(spec.runs)} run(s) x their replicates", lanes, held)]
    for a in spec.analyses:
        n = min(a.simulated_lanes(spec.ts), int(CAP))
        if n:
            named = a.runs_named()
            t_final = spec.run(named[0]).t_final if named else None
            out.append(Batch(f"analysis {a.kind!r}", n, n * samples_of(spec, t_final)))
    return out


def held_samples(spec: ExperimentSpec) -> int:
    """Samples the experiment holds at its peak: every run's, plus its largest analysis grid."""
    runs, *grids = batches(spec)
    return runs.size + max((g.size for g in grids), default=0)


def check_size(spec: ExperimentSpec, max_samples: int = MAX_SAMPLES) -> None:
    """Refuse, before anything is allocated, a spec whose trajectories would not fit.

    Raises
    ------
    SpecError
        The runs (runs x replicates x samples) and the largest analysis grid together hold more
        than ``max_samples`` samples; the message names the larger part, in samples and bytes.
    """
    total = held_samples(spec)
    if total <= max_samples:
        return
    biggest = max(batches(spec), key=lambda b: b.size)
    gib = total * VALUES_PER_SAMPLE * 8 / 2**30
    raise SpecError(
        f"{spec.id}: {biggest.what}: {_count(biggest.lanes)} trajectories, "
        f"{_count(biggest.size)} samples; {_count(total)} samples held in all (about "
        f"{gib:.3g} GiB of arrays): over the limit of {_count(max_samples)} samples "
        f"(--max-samples)"
    )


def _count(n: int) -> str:
    """A count with its digits grouped (``10,004``); past a trillion in three digits."""
    return f"{n:,}" if n < 10**12 else f"{float(n):.3g}"


def estimate_seconds(spec: ExperimentSpec) -> float:
    """Estimated time of the experiment's simulations on one core [s].

    Runs of one length and plant advance as one simulation (``sim.batch.simulate_batch``),
    each analysis grid as another: ``PER_SAMPLE_S`` per sample and ``PER_SUBSTEP_S`` per RK4 step of
    each, plus ``LANE_STEPS_PER_S`` per trajectory and RK4 step. Measured on a shared 2-core
    machine: a guide to within a factor of a few, not a promise. An analysis that solves
    without simulating counts nothing.
    """
    groups: dict[tuple[float, str], list[int]] = {}
    for r in spec.runs:
        groups.setdefault((r.t_final or spec.t_final, r.plant), []).append(r.replicates)
    parts = [(sum(n), samples_of(spec, t)) for (t, _), n in groups.items()]
    parts += [(g.lanes, g.size // g.lanes) for g in batches(spec)[1:]]
    steps = [(lanes, samples, samples * spec.substeps) for lanes, samples in parts]
    return sum(
        samples * PER_SAMPLE_S + n * PER_SUBSTEP_S + lanes * n / LANE_STEPS_PER_S
        for lanes, samples, n in steps
    )


def slow_note(spec: ExperimentSpec, last_s: float = 0.0) -> str:
    """The line a run estimated to take more than ``SLOW_S`` prints before it starts, else "".

    ``last_s`` is the wall time of the experiment's last run here (0 if unknown): the estimate
    of what ``estimate_seconds`` does not model (analyses that solve without simulating, such
    as exp2's and exp5's optimal controls) when it is the longer.
    """
    seconds = estimate_seconds(spec)
    if max(seconds, last_s) <= SLOW_S:
        return ""
    if last_s > seconds:
        return f"{spec.id}: estimated {last_s:.0f} s (its last run here)"
    return (
        f"{spec.id}: estimated {seconds:.0f} s of simulation on one core "
        f"({_count(held_samples(spec))} samples x {spec.substeps} substeps)"
    )
