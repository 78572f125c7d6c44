"""``servo sweep``: a grid of spec fields times noise seeds, batched, resumable, plotted.

The grid and the batches come from ``servo_cli.record.sweeps``, the files and plots from
``servo_cli.record.sweep_files``; this module parses and displays.
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape

from servo_cli.cli.common import (
    MaxSamplesOption,
    SetOption,
    console,
    fail,
    guarded,
    last_wall_time,
)
from servo_cli.defaults import MAX_SAMPLES, experiments_dir, results_dir, spec_files, sweeps_dir
from servo_cli.errors import ServoError
from servo_cli.spec.schema import ExperimentSpec


@guarded
def sweep(
    name: Annotated[
        str,
        typer.Argument(
            metavar="EXP|SWEEP", help="An experiment id (with --vary) or a built-in sweep."
        ),
    ],
    vary: Annotated[
        list[str] | None,
        typer.Option(
            "--vary",
            help="A swept field: key.path=start:stop:count, start:stop:count:log or v1,v2,... "
            "(repeat for a grid).",
        ),
    ] = None,
    seeds: Annotated[
        int | None, typer.Option("--seeds", min=1, help="Noise seeds per point.")
    ] = None,
    run: Annotated[
        list[str] | None, typer.Option("--run", help="Simulate only this run (repeatable).")
    ] = None,
    metric: Annotated[
        list[str] | None, typer.Option("--metric", help="Metric to plot (default: reported ones).")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Default: results/sweeps/SWEEP, or results/sweeps/EXP-HASH for --vary.",
        ),
    ] = None,
    results: Annotated[
        Path | None,
        typer.Option("--results", help="Root of the results folders (default: results/)."),
    ] = None,
    batch_size: Annotated[int, typer.Option("--batch-size", min=1, help="Points per batch.")] = 64,
    workers: Annotated[
        int | None,
        typer.Option("--workers", min=1, help="Run on a Dask LocalCluster of N workers."),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Submit to a running Dask scheduler (tcp://HOST:PORT)."),
    ] = None,
    connect_timeout: Annotated[
        float, typer.Option("--connect-timeout", min=0.1, help="Seconds to reach the scheduler.")
    ] = 10.0,
    set_: SetOption = None,
    max_samples: MaxSamplesOption = MAX_SAMPLES,
) -> None:
    """Sweep spec fields over a grid and noise seeds; write runs, summary and plots.

    NAME is an experiment (then --vary is required) or a built-in sweep of experiments/sweeps/,
    whose options the command line can override. Finished batches are kept: a restarted sweep
    with the same arguments runs only the rest.

    Examples:

    \b
      servo sweep exp4_M                                        # a built-in sweep
      servo sweep exp3 --vary rig.dead_zone=0:0.05:11 --seeds 20
      servo sweep exp4 --vary runs.optimal.plant=rig,nonlinear --run optimal
      servo sweep exp4 --vary rig.tach_noise=1e-4:1e-2:5:log --workers 2
      servo sweep exp4_M --results /tmp/r                      # into /tmp/r/sweeps/exp4_M/
    """
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from servo_cli.kinds import registry
    from servo_cli.record import sweep_files
    from servo_cli.record import sweeps as sw
    from servo_cli.record.files import folder_lock
    from servo_cli.record.outputs import write_csv
    from servo_cli.spec.loading import load_sweep, read, spec_path, validate
    from servo_cli.spec.placeholders import unknown_metrics

    lock = contextlib.ExitStack()
    try:
        builtin = load_sweep(name) if (sweeps_dir() / f"{name}.toml").is_file() else None
        exp_id = builtin.experiment if builtin else name
        if builtin is None and not (experiments_dir() / f"{name}.toml").is_file():
            sweeps = ", ".join(sorted(p.stem for p in sweeps_dir().glob("*.toml")))
            experiments = ", ".join(p.stem for p in spec_files())
            if not name.endswith(".toml"):
                raise ServoError(
                    f"unknown experiment or sweep {name!r} (experiments: "
                    f"{experiments}; built-in sweeps: {sweeps})"
                )
        path = spec_path(exp_id)
        plan = sw.make_plan(
            read(path),
            str(path),
            [*(builtin.set if builtin else []), *(set_ or [])],
            vary or (builtin.vary if builtin else []),
            seeds if seeds is not None else (builtin.seeds if builtin else 1),
            batch_size,
            run or (builtin.runs if builtin else None),
            max_samples,
        )
        if plan.note:
            console.print(
                f"sweep {escape(name)}: {escape(plan.note)}", highlight=False, soft_wrap=True
            )
        spec = plan.spec_of(tuple(v.values[0] for v in plan.varies))
        # each sweep its own folder: a built-in one by name, an ad-hoc one by its arguments
        adhoc = f"{spec.id}-{plan.key()[:12]}"
        folder = out or (results or results_dir()) / "sweeps" / (name if builtin else adhoc)
        sweep_files.check_sweep_folder(folder)  # before the lock: its file goes beside the folder
        lock.enter_context(folder_lock(folder))  # one process writes a sweep's folder
        sweep_files.check_sweep_folder(folder)  # again, now that no other servo can write it
        todo = sweep_files.pending_batches(folder, plan.key(), plan.n_batches)
        simulated = set(plan.runs) or {r.name for r in spec.runs}
        reported = [r.metric for r in spec.reported.values()]
        wanted = metric or (builtin.metrics if builtin else [])
        if spec.runs:
            wanted = wanted or [
                m.split(".", 1)[1] for m in reported if m.split(".")[0] in simulated
            ]
            per_run = {
                name
                for r in spec.runs
                if r.name in simulated
                for name in registry.controller_kind(r.controller.kind)[1].metric_names(
                    r.controller
                )
            }
            unknown = unknown_metrics(sorted(set(wanted)), dict.fromkeys(per_run, 0.0))
            if unknown:
                raise ServoError(f"--metric: no per-run metric {unknown[0]}")
            if not wanted:  # the reported numbers come from analyses: draw the first metric
                wanted = [first_metric(spec, simulated)]
                console.print(
                    f"sweep {escape(name)}: no reported number is a run's metric; plotting "
                    f"{wanted[0]}, the first of the runs' metrics (choose with --metric: "
                    f"{', '.join(sorted(per_run))})",
                    highlight=False,
                )
        else:
            simulated = {spec.id}  # run whole at each point: every metric of the experiment
            wanted = wanted or reported
        samples = sum(
            round((r.t_final or spec.t_final) / spec.ts) + 1
            for r in spec.runs
            if not plan.runs or r.name in plan.runs
        ) or round(spec.t_final / spec.ts)
        seconds = sw.estimate_seconds(plan, samples, spec.substeps, len(todo))
        if not spec.runs:  # each point is the whole experiment: its committed run's wall time
            seconds = min(len(plan.points), len(todo) * plan.batch_size) * last_wall_time(spec.id)
        console.print(
            f"sweep {escape(name)}: {len(plan.points)} points ({len(todo)} of "
            f"{plan.n_batches} batches to run), {samples} samples per point; about "
            f"{seconds:.0f} s on one core",
            highlight=False,
        )
        with Progress(
            SpinnerColumn(),
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total} batches"),
            TimeElapsedColumn(),
            console=console,
            transient=True,
            disable=not console.is_terminal,
        ) as progress:
            task = progress.add_task(
                f"sweep {name}", total=plan.n_batches, completed=plan.n_batches - len(todo)
            )
            started, done = time.perf_counter(), plan.n_batches - len(todo)
            for b, rows in sw.iter_batches(plan, todo, workers, scheduler, connect_timeout):
                write_csv(rows, sweep_files.batch_path(folder, b))
                progress.advance(task)
                done += 1
                if not console.is_terminal:  # a log has no bar: one line per finished batch
                    console.print(
                        f"sweep {escape(name)}: batch {b} done ({done}/"
                        f"{plan.n_batches}), {time.perf_counter() - started:.1f} s",
                        highlight=False,
                    )
        rows = sweep_files.collect_batches(folder, plan.n_batches)
        unknown = sorted(set(wanted) - set(rows.columns))
        if unknown:
            raise ServoError(f"no metric {unknown[0]!r}; metrics: {', '.join(rows.columns[3:])}")
        summary = sw.summarise(rows, plan.varies)
        committed = validate(plan.data, plan.source, list(plan.overrides))
        title = builtin.title if builtin else f"{name} sweep"
        paths = sweep_files.write_sweep(
            folder,
            rows,
            summary,
            plan.varies[0].path,
            sorted(set(wanted)),
            title,
            committed,
            plan.varies,
        )
    except ServoError as exc:
        fail(exc)
    finally:
        lock.close()
    console.print(
        f"{len(plan.points)} points x {len(simulated)} runs "
        f"({plan.n_batches - len(todo)} batches reused); wrote {folder}:"
    )
    for p in paths:
        console.print(f"  {p.name}")


def first_metric(spec: ExperimentSpec, simulated: set[str]) -> str:
    """Return the first per-run metric of the first simulated run, in its paper's order.

    What a sweep draws when no reported number is a run's metric (exp3's come from analyses):
    a plot, rather than none.
    """
    from servo_cli.kinds import registry

    run = next(r for r in spec.runs if r.name in simulated)
    names = registry.controller_kind(run.controller.kind)[1].metric_names
    return str(names(run.controller)[0])
