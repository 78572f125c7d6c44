"""Parameter and Monte Carlo sweeps: a grid of spec overrides times a number of noise seeds.

A sweep point is one set of grid values and one seed index. Points are simulated in batches: for
each run of the spec, all points of a batch (and all replicates of the run) advance together in
one call of ``servo_cli.sim.simulate.simulate``, with per-point parameters stacked into arrays.
Point ``(grid, s)`` draws its noise for spec run ``j`` from ``SeedSequence(spec.seed, spawn_key=(s,
j))`` (``(s, j, r)`` for replicate r; ``servo_cli.sim.resolve.seed_sequences``), so a point gives
the same result alone, in any batch, or on another worker, and all grid points share the noise of
their seed index (common random numbers: differences along the grid are not noise).

For a spec with ``[[runs]]`` only the per-run metrics (each controller kind's, means over a run's
replicates) are computed; the spec's analyses (calibrations, searches, claims) are not repeated
per point. A spec without runs (all of whose work is in analyses: exp2, exp5-exp7) is run whole
at each point, with
its seed replaced by one drawn from ``SeedSequence(spec.seed, spawn_key=(s,))``, and every metric
of the experiment is recorded. Nothing here writes files.
"""

from __future__ import annotations

import gc
import hashlib
import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pandas as pd

from servo_cli.defaults import MAX_SAMPLES
from servo_cli.errors import SolverError, SpecError
from servo_cli.numerics import portable
from servo_cli.record.budget import (
    LANE_STEPS_PER_S,
    PER_SAMPLE_S,
    PER_SUBSTEP_S,
    check_size,
    samples_of,
)
from servo_cli.record.runner import run as run_experiment
from servo_cli.sim.batch import simulate_batch
from servo_cli.sim.resolve import resolve_run
from servo_cli.spec.loading import parse_override, validate
from servo_cli.spec.schema import ExperimentSpec

QUANTILES = (0.05, 0.5, 0.95)

MAX_POINTS = 100_000
"""The most points (grid x seeds) a sweep may have: each is validated before anything runs."""


@dataclass(frozen=True)
class Vary:
    """One swept spec field: ``path`` takes each of ``values`` in turn.

    ``log`` marks a geometrically spaced range (``start:stop:count:log``): its plots use a log
    axis. It is how the values are drawn, not which: the sweep's key leaves it out.
    """

    path: str
    values: tuple[Any, ...]
    log: bool = False

    @classmethod
    def parse(cls, item: str) -> Vary:
        """Parse ``key.path=RANGE``.

        RANGE is ``start:stop:count`` (linearly spaced, ends included; integers stay integers
        when every value is whole), ``start:stop:count:log`` (geometrically spaced, start and
        stop > 0), or a list ``v1,v2,...`` of TOML values (numbers, ``true``, strings bare or
        quoted: ``plant=rig,nonlinear``).
        """
        key, eq, rng = item.partition("=")
        expected = "expected key.path=start:stop:count[:log] or key.path=v1,v2,..."
        if not eq or not key.strip() or not rng:
            raise SpecError(f"--vary {item!r}: {expected}")
        parse_override(f"{key}=0")
        if ":" not in rng:
            values = tuple(_value(v) for v in rng.split(","))
            return cls(path=key.strip(), values=values)
        parts = rng.split(":")
        try:
            if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
                raise ValueError
            start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
            if count < 1 or not (np.isfinite(start) and np.isfinite(stop)):
                raise ValueError
        except ValueError:
            raise SpecError(f"--vary {item!r}: {expected}") from None
        if count > MAX_POINTS:
            raise SpecError(
                f"--vary {item!r}: {count:,} values, over the {MAX_POINTS:,} a sweep may have"
            )
        if len(parts) == 4:
            if start <= 0 or stop <= 0:
                raise SpecError(f"--vary {item!r}: a log range needs start and stop > 0")
            grid = portable.geomspace(start, stop, count)  # the same grid on every CPU
        else:
            grid = np.linspace(start, stop, count)
        values = tuple(grid.tolist())
        if all(float(v).is_integer() for v in values) and not any("." in p for p in parts[:2]):
            values = tuple(int(v) for v in values)
        return cls(path=key.strip(), values=values, log=len(parts) == 4)


def _value(text: str) -> Any:
    """One list item of ``--vary``: a TOML value, else the bare text as a string."""
    _, value = parse_override(f"v={text.strip()}")
    return value


@dataclass(frozen=True)
class SweepPlan:
    """Everything a worker needs to run any batch of a sweep (picklable, no open resources).

    Attributes
    ----------
    data : dict
        The raw spec data the grid points override.
    source : str
        The spec file, for error messages.
    overrides : tuple of str
        Fixed ``--set`` overrides applied to every point.
    varies : tuple of Vary
        The swept fields, a full grid over all of them.
    n_seeds : int
        Seed indices per grid point.
    batch_size : int
        Points per batch (the unit of work).
    runs : tuple of str
        The spec runs to simulate (all when empty).
    note : str
        One line for the user when the batches were made smaller than asked (to fit the
        sample limit), else empty.
    """

    data: dict[str, Any]
    source: str
    overrides: tuple[str, ...]
    varies: tuple[Vary, ...]
    n_seeds: int
    batch_size: int
    runs: tuple[str, ...] = ()
    note: str = ""

    @property
    def points(self) -> list[tuple[tuple[float, ...], int]]:
        """All points: (grid values, seed index), grid-major."""
        grid = itertools.product(*(v.values for v in self.varies))
        return [(g, s) for g in grid for s in range(self.n_seeds)]

    @property
    def n_batches(self) -> int:
        """Number of batches."""
        return -(-len(self.points) // self.batch_size)

    def spec_of(self, values: tuple[float, ...]) -> ExperimentSpec:
        """Return the validated spec of one grid point."""
        pairs = zip(self.varies, values, strict=True)
        point = [f"{v.path}={x!r}" for v, x in pairs]
        return validate(self.data, self.source, list(self.overrides), varied=point)

    def key(self) -> str:
        """Return a hash identifying the sweep (finished batches are reused only if it matches)."""
        text = json.dumps(
            [
                self.data,
                list(self.overrides),
                [{"path": v.path, "values": v.values} for v in self.varies],  # not v.log
                self.n_seeds,
                self.batch_size,
                list(self.runs),
            ],
            sort_keys=True,
        )
        return hashlib.sha256(text.encode()).hexdigest()


def estimate_seconds(plan: SweepPlan, samples: int, substeps: int, batches: int) -> float:
    """Estimated time of ``batches`` batches on one core, by the model of ``budget``: per
    simulation ``PER_SAMPLE_S`` a sample and ``PER_SUBSTEP_S`` an RK4 step, per trajectory
    ``1 / LANE_STEPS_PER_S`` an RK4 step.

    A field that changes the sampling grid, the run length, the substeps or the plant gives
    every point its own simulation (``run_batch``); other fields share one per batch. (A
    constant of 1.25e-4 s per RK4 step of each simulation said "about 27 s" for an exp8 sweep
    that took 1.5 s: the overhead is per sample, the compiled steps are cheap.)
    """
    separate = {"ts", "t_final", "substeps"}
    alone = any(v.path in separate or v.path.endswith((".t_final", ".plant")) for v in plan.varies)
    points = min(len(plan.points), batches * plan.batch_size)
    simulations = points if alone else batches
    steps = samples * substeps
    per_simulation = samples * PER_SAMPLE_S + steps * PER_SUBSTEP_S
    return simulations * per_simulation + points * steps / LANE_STEPS_PER_S


def make_plan(
    data: dict[str, Any],
    source: str,
    overrides: list[str],
    varies: list[str],
    n_seeds: int,
    batch_size: int,
    runs: list[str] | None = None,
    max_samples: int = MAX_SAMPLES,
) -> SweepPlan:
    """Parse and validate a sweep; every grid point's spec is validated here, before any run."""
    if n_seeds < 1 or batch_size < 1:
        raise SpecError("--seeds and --batch-size must be at least 1")
    if not varies:
        raise SpecError("a sweep needs at least one --vary key.path=start:stop:count")
    parsed = tuple(Vary.parse(v) for v in varies)
    paths = [v.path for v in parsed]
    if len(set(paths)) != len(paths):
        twice = next(p for p in paths if paths.count(p) > 1)
        raise SpecError(f"--vary {twice}: given twice; give one range or list per field")
    size = math.prod(len(v.values) for v in parsed) * n_seeds
    if size > MAX_POINTS:
        raise SpecError(f"the sweep has {size:.3g} points (grid x seeds), over {MAX_POINTS:,}")
    plan = SweepPlan(data, source, tuple(overrides), parsed, n_seeds, batch_size, tuple(runs or ()))
    per_point = 0  # samples one point holds while a batch simulates one run (its replicates)
    for values in itertools.product(*(v.values for v in plan.varies)):
        spec = plan.spec_of(values)
        if not spec.runs:  # each point is the whole experiment
            check_size(spec, max_samples)
        swept = [r for r in spec.runs if not plan.runs or r.name in plan.runs]
        per_point = max([per_point, *(r.replicates * samples_of(spec, r.t_final) for r in swept)])
    unknown = sorted(set(plan.runs) - {r.name for r in spec.runs})
    if unknown:
        raise SpecError(f"{source}: no run named {unknown[0]!r} to sweep")
    if per_point > max_samples:
        raise SpecError(
            f"{source}: one point of a swept run holds {per_point:,} samples (replicates x "
            f"samples), over the limit of {max_samples:,} samples (--max-samples)"
        )
    return fit_batches(plan, per_point, max_samples)


def fit_batches(plan: SweepPlan, per_point: int, max_samples: int) -> SweepPlan:
    """Return the plan with batches that hold at most ``max_samples`` samples each (a batch
    simulates each run for all its points at once, ``per_point`` samples per point; a point's
    rows do not depend on its batch), ``note`` saying so if they shrank."""
    fit = max(max_samples // max(per_point, 1), 1)
    if min(plan.batch_size, len(plan.points)) <= fit:  # a batch holds at most every point
        return plan
    note = (
        f"--batch-size {plan.batch_size} would hold {plan.batch_size * per_point:,} samples at "
        f"once ({per_point:,} per point); batches of {fit} points fit the limit of "
        f"{max_samples:,} samples (--max-samples)"
    )
    return replace(plan, batch_size=fit, note=note)


def run_batch(plan: SweepPlan, batch: int) -> pd.DataFrame:
    """Simulate one batch of points; one row per point and spec run with its metrics.

    Points that share the sampling period, the run length, the substeps and the types of plant,
    rig and controller advance in one vectorised simulation, each point with its run's
    replicates side by side; the others (a sweep over ``ts`` or ``t_final``) in their own, so a
    point's result never depends on the batch it falls in.
    """
    first = batch * plan.batch_size
    points = plan.points[first : first + plan.batch_size]
    specs = [plan.spec_of(values) for values, _ in points]
    base = specs[0]
    rows = []
    if not base.runs:
        for i, ((values, seed_index), spec) in enumerate(zip(points, specs, strict=True)):
            seed = int(
                np.random.SeedSequence(spec.seed, spawn_key=(seed_index,)).generate_state(1)[0]
            )
            metrics = run_experiment(spec.model_copy(update={"seed": seed})).metrics
            row = {
                "point": first + i,
                **{v.path: x for v, x in zip(plan.varies, values, strict=True)},
            }
            rows.append({**row, "seed": seed_index, "run": spec.id, **metrics})
        return pd.DataFrame(rows)
    for run in base.runs:
        if plan.runs and run.name not in plan.runs:
            continue
        resolved = [
            resolve_run(spec, spec.run(run.name), seed_index)
            for spec, (_, seed_index) in zip(specs, points, strict=True)
        ]
        for i, (r, tr) in enumerate(zip(resolved, simulate_batch(resolved), strict=True)):
            values, seed_index = points[i]
            row = {
                "point": first + i,
                **{v.path: x for v, x in zip(plan.varies, values, strict=True)},
            }
            rows.append({**row, "seed": seed_index, "run": run.name, **r.measure(tr)})
    return pd.DataFrame(rows).sort_values(["point", "run"], kind="stable", ignore_index=True)


def iter_batches(
    plan: SweepPlan,
    batches: list[int],
    workers: int | None = None,
    scheduler: str | None = None,
    connect_timeout: float = 10.0,
) -> Iterator[tuple[int, pd.DataFrame]]:
    """Yield ``(batch, rows)`` as batches finish: in-process, or on a Dask cluster.

    Parameters
    ----------
    plan : SweepPlan
        The sweep.
    batches : list of int
        The batches still to run.
    workers : int, optional
        Start a Dask ``LocalCluster`` with this many single-threaded worker processes.
    scheduler : str, optional
        Address of a running Dask scheduler to submit to (a real cluster).
    connect_timeout : float
        Seconds to wait for the scheduler before giving up (``SolverError``).
    """
    if not batches:  # all done before: no cluster to start or reach
        return
    if workers is None and scheduler is None:
        for b in batches:
            yield b, run_batch(plan, b)
        return
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        # dashboard_address=None does not disable the dashboard (dask/distributed#8136, open):
        # bind it to a free loopback port instead of 8787 on every interface
        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address="127.0.0.1:0"
        )
    failure = ""
    try:
        client = Client(scheduler or cluster, timeout=connect_timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        failure = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    if failure:
        if cluster is not None:
            cluster.close()
        # finalise the half-built Client here, with no lock held: collected later, inside the
        # next Client's LoopRunner start, its __del__ waits on that start's lock for ever
        # (a sweep after a failed connect in one process hung; tests/test_cli.py reproduces it)
        gc.collect()
        raise SolverError(f"cannot reach the Dask scheduler {scheduler!r}: {failure}")
    try:
        futures = {client.submit(run_batch, plan, b, pure=False): b for b in batches}
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def summarise(rows: pd.DataFrame, varies: tuple[Vary, ...]) -> pd.DataFrame:
    """Return mean, standard deviation and quantiles of every metric per grid point and run."""
    keys = [v.path for v in varies] + ["run"]
    metrics = [c for c in rows.columns if c not in (*keys, "seed", "point")]
    grouped = rows.groupby(keys, sort=True)[metrics]
    parts = {"mean": grouped.mean(), "std": grouped.std(ddof=1)}
    for q in QUANTILES:
        parts[f"q{round(100 * q):02d}"] = grouped.quantile(q)
    out = pd.concat(parts, axis=1)
    out.columns = [f"{metric}.{stat}" for stat, metric in out.columns]
    return pd.concat([grouped.size().rename("n"), out], axis=1).copy().reset_index()


def builtin_plan(name: str) -> SweepPlan:
    """Return the plan of the built-in sweep ``name`` (``experiments/sweeps/NAME.toml``) with
    its own settings, as ``servo sweep NAME`` runs it."""
    from servo_cli.spec.loading import load_sweep, read, spec_path

    builtin = load_sweep(name)
    path = spec_path(builtin.experiment)
    return make_plan(
        read(path),
        str(path),
        list(builtin.set),
        list(builtin.vary),
        builtin.seeds,
        64,
        list(builtin.runs) or None,
    )
