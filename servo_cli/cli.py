"""The ``servo`` command: parses, calls the runner and the report writer, displays.

Domain errors (``ServoError``) become one line on stderr and exit code 2; a ``servo check`` that
finds a reported number outside its tolerance without a documented reason exits with 1.
"""

from __future__ import annotations

import contextlib
import functools
import json
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.markup import escape

from servo_cli.defaults import EXPERIMENTS_DIR, MAX_SAMPLES, RESULTS_DIR
from servo_cli.errors import ServoError
from servo_cli.tables import comparison_table, drift_table

if TYPE_CHECKING:  # the heavy libraries are imported where they are used: `servo --help` is fast
    import pandas as pd
    from rich.progress import Progress

    from servo_cli.spec import ExperimentSpec

app = typer.Typer(
    help="Reproduce two papers on DC servo-motor control on a simulated rig.",
    no_args_is_help=True,
    add_completion=True,  # servo --install-completion
    rich_markup_mode=None,  # help text is plain: a path like [/SWEEP] is no markup
    pretty_exceptions_enable=False,
)
# a CI log or a pipe is no terminal: rich would fall back to 80 columns and cut the tables
console = Console(width=None if sys.stdout.isatty() else 160, emoji=False)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 160, emoji=False)

VARIANTS_DIR = RESULTS_DIR / "variants"

SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a spec field: key.path=value (runs by name)."),
]
SeedOption = Annotated[int | None, typer.Option("--seed", help="Replace the spec's seed.")]
MaxSamplesOption = Annotated[
    int,
    typer.Option("--max-samples", min=1, help="Refuse trajectories longer than this (samples)."),
]


def _ids(ids: list[str] | None, all_: bool) -> list[str]:
    if all_ or not ids:
        return sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml"))
    return ids


def _load(exp_id: str, overrides: list[str] | None, seed: int | None) -> ExperimentSpec:
    from servo_cli.spec import load, spec_path

    return load(spec_path(exp_id), overrides, seed)


def _is_reference(spec: ExperimentSpec) -> bool:
    """Whether ``spec`` is the shipped spec of its id as committed (or no shipped spec has it)."""
    from servo_cli.spec import load, spec_hash

    shipped = EXPERIMENTS_DIR / f"{spec.id}.toml"
    if not shipped.is_file():
        return True
    try:
        return spec_hash(load(shipped)) == spec_hash(spec)
    except ServoError:
        return False


def _folder(spec: ExperimentSpec, out: Path | None, results: Path | None = None) -> Path:
    """Return the results folder of a run: ``--out``, the reference, or the variant's own.

    The committed ``results/EXP/`` is written only by the spec as committed; a variant (any
    ``--set`` or ``--seed`` that changes the resolved spec) goes to
    ``results/variants/EXP/HASH/``, HASH the first 12 digits of its spec hash.
    """
    from servo_cli.spec import spec_hash

    if out is not None:
        return out
    if results is not None:
        root, variants = results, results / "variants"
    else:
        root, variants = RESULTS_DIR, VARIANTS_DIR
    if _is_reference(spec):
        return root / spec.id
    return variants / spec.id / spec_hash(spec)[:12]


def _fail(exc: ServoError) -> None:
    err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
    raise typer.Exit(code=2)


def _guarded(command: Callable[..., None]) -> Callable[..., None]:
    """Turn every failure a user can cause into one line and an exit code (2; 130 on Ctrl-C)."""

    @functools.wraps(command)
    def wrapper(*args: object, **kwargs: object) -> None:
        try:
            command(*args, **kwargs)
        except ServoError as exc:
            _fail(exc)
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            _fail(ServoError(f"{where}{exc.strerror or exc}"))
        except KeyboardInterrupt:
            err_console.print("interrupted")
            raise typer.Exit(code=130) from None

    return wrapper


def _progress() -> Progress:
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    return Progress(
        SpinnerColumn(), TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(),
        console=console, transient=True, disable=not console.is_terminal,
    )  # fmt: skip


def _version(value: bool) -> None:
    if value:
        from servo_cli import __version__

        console.print(f"servo {__version__}", highlight=False)
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """Reproduce two papers on DC servo-motor control on a simulated rig."""


@app.command("list")
@_guarded
def list_() -> None:
    """List every experiment with its id, title and the paper section it reproduces.

    Examples:

    \b
      servo list
      servo list | grep "paper B"
    """
    from rich.table import Table

    table = Table(title="experiments")
    for col in ("id", "paper", "source", "title"):
        table.add_column(col)
    for path in sorted(EXPERIMENTS_DIR.glob("*.toml")):
        data = tomllib.loads(path.read_text())
        table.add_row(
            path.stem, data.get("paper", "?"), data.get("source", ""), data.get("title", "")
        )
    console.print(table)


@app.command()
@_guarded
def show(
    exp_id: Annotated[str, typer.Argument(metavar="EXP", help="Experiment id or spec file.")],
    set_: SetOption = None,
    seed: SeedOption = None,
    as_json: Annotated[bool, typer.Option("--json", help="JSON instead of TOML.")] = False,
) -> None:
    """Print the fully resolved spec: every default and every parameter used, as TOML.

    The output is a spec file that servo run accepts back: servo show exp3 > x.toml.

    Examples:

    \b
      servo show exp3 > mine.toml        # then edit and: servo run mine.toml
      servo show exp4 --set rig.dead_zone=0 --json
    """
    from servo_cli.spec import resolved, to_toml

    spec = _load(exp_id, set_, seed)
    if as_json:
        sys.stdout.write(json.dumps(resolved(spec), indent=2, default=list) + "\n")
    else:
        sys.stdout.write(to_toml(spec))


def _run_one(
    exp_id: str,
    set_: list[str] | None,
    seed: int | None,
    out: Path | None,
    force: bool = True,
    max_samples: int = MAX_SAMPLES,
    results: Path | None = None,
) -> tuple[ExperimentSpec, pd.DataFrame, Path, bool]:
    """Run one experiment unless its results are current; return spec, comparison, folder, ran.

    ``results`` replaces the results root (a worker process of ``servo run --workers``).
    """
    from servo_cli import report, runner  # heavy: imported by the commands that need them

    spec = _load(exp_id, set_, seed)
    folder = _folder(spec, out, results)
    if not force and report.is_current(folder, spec):
        return spec, report.read_comparison(folder / "comparison.csv"), folder, False
    started = datetime.now(UTC)
    result = runner.run(spec, max_samples)
    report.write(result, folder, started, set_)
    return spec, result.comparison, folder, True


def _timed_run_one(*args: object) -> tuple[ExperimentSpec, pd.DataFrame, Path, bool, float]:
    """``_run_one`` with its wall time (the unit of work of ``servo run --workers``)."""
    t0 = time.perf_counter()
    return (*_run_one(*args), time.perf_counter() - t0)  # type: ignore[arg-type]


def _last_wall_time(exp_id: str) -> float:
    """The wall time of an experiment's committed run (0 if unknown): longest first."""
    try:
        return float(
            json.loads((RESULTS_DIR / exp_id / "manifest.json").read_text())["wall_time_s"]
        )
    except (OSError, ValueError, KeyError, TypeError):
        return 0.0


@app.command()
@_guarded
def run(
    exp_ids: Annotated[
        list[str] | None,
        typer.Argument(metavar="EXP...", help="Experiment ids (servo list) or spec files."),
    ] = None,
    all_: Annotated[bool, typer.Option("--all", help="Run every experiment.")] = False,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (one experiment only).")
    ] = None,
    results: Annotated[
        Path | None,
        typer.Option("--results", help="Root of the results folders (default: results/)."),
    ] = None,
    set_: SetOption = None,
    seed: SeedOption = None,
    max_samples: MaxSamplesOption = MAX_SAMPLES,
    workers: Annotated[
        int, typer.Option("--workers", min=1, help="Experiments run in parallel processes.")
    ] = 1,
    force: Annotated[
        bool, typer.Option("--force", help="Run even if the results match spec and code.")
    ] = False,
) -> None:
    """Run experiments, write results/EXP/, print the paper-versus-reproduced table.

    A variant (--set or --seed changing the spec) writes to results/variants/EXP/HASH/ and never
    over the committed results/EXP/. An experiment whose results folder holds a finished run of
    the same spec (hash) with the same code (hash of the package sources) is skipped unless
    --force is given. With --workers N the experiments run in N processes (the same files
    byte for byte: every random draw comes from the spec's seed).

    Examples:

    \b
      servo run exp4
      servo run --all --workers 2
      servo run exp3 --set rig.dead_zone=0 --seed 7     # a variant: results/variants/
      servo run exp1 --out /tmp/exp1
    """
    from servo_cli.report import experiment_status

    ids = _ids(exp_ids, all_)
    if out is not None and len(ids) > 1:
        _fail(ServoError("--out takes one experiment; got " + ", ".join(ids)))
    args = [(i, set_, seed, out, force, max_samples, results) for i in ids]
    done = {}
    with _progress() as progress:
        task = progress.add_task("experiments", total=len(ids))

        def finished(exp_id: str, outcome: tuple) -> None:
            spec, comparison, folder, ran, seconds = outcome
            what = f"ran in {seconds:.1f} s" if ran else "up to date (skipped)"
            progress.console.print(
                f"{exp_id}: {what}; {experiment_status(comparison)}; {folder}", highlight=False
            )
            progress.advance(task)
            done[exp_id] = (spec, comparison, folder)

        if workers == 1 or len(ids) == 1:
            for a in args:
                progress.update(task, description=f"running {a[0]}")
                finished(a[0], _timed_run_one(*a))
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor, as_completed

            context = multiprocessing.get_context("spawn")
            progress.update(task, description=f"running {len(ids)} experiments on {workers}")
            with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
                order = sorted(args, key=lambda a: -_last_wall_time(a[0]))
                futures = {pool.submit(_timed_run_one, *a): a[0] for a in order}
                for future in as_completed(futures):
                    finished(futures[future], future.result())
    for exp_id in ids:
        console.print(comparison_table(*done[exp_id], console.width))


def _lock_warnings() -> list[str]:
    from servo_cli.environment import find_lock, lock_mismatches

    lock = find_lock()
    return [] if lock is None else lock_mismatches(lock)


@app.command()
@_guarded
def check(
    exp_ids: Annotated[
        list[str] | None,
        typer.Argument(metavar="EXP...", help="Experiment ids (servo list) or spec files."),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Keep the fresh results in OUT (one experiment only)."),
    ] = None,
    results: Annotated[
        Path | None,
        typer.Option("--results", help="Keep the fresh results in RESULTS/EXP/."),
    ] = None,
    set_: SetOption = None,
    seed: SeedOption = None,
    max_samples: MaxSamplesOption = MAX_SAMPLES,
) -> None:
    """Rerun experiments and check them against the paper and against the committed results.

    Each experiment is run into a temporary folder (never into results/; --out and --results
    as for servo run keep the files elsewhere). Exit 1 if a reported
    number fails (outside its tolerance with no reason, outside the band its reason explains,
    or a calibrated or by-construction number that misses), or if any metric or reported row of
    a shipped spec moved against the committed results/EXP/ (relative 1e-9). A variant (--set,
    --seed) is checked against the paper only.

    Examples:

    \b
      servo check                              # every experiment, about a minute
      servo check exp2 --set params.c=2.0      # a variant: exits 1, T and t1 fail
    """
    from servo_cli import report, runner
    from servo_cli.drift import drift

    failed: list[str] = []
    moved: list[str] = []
    ids = _ids(exp_ids, False)
    if out is not None and len(ids) > 1:
        _fail(ServoError("--out takes one experiment (--results DIR keeps several); got "
                         + ", ".join(ids)))  # fmt: skip
    try:
        for warning in _lock_warnings():
            err_console.print(f"[yellow]warning:[/] {escape(warning)} (requirements.lock)")
        with tempfile.TemporaryDirectory(prefix="servo-check-") as tmp, _progress() as progress:
            task = progress.add_task("check", total=len(ids))
            for exp_id in ids:
                progress.update(task, description=f"checking {exp_id}")
                spec = _load(exp_id, set_, seed)
                folder = out or (results or Path(tmp)) / spec.id
                shown = folder if out is not None or results is not None else None
                started = datetime.now(UTC)
                result = runner.run(spec, max_samples)
                report.write(result, folder, started, set_, figures=False)
                comparison = result.comparison
                progress.console.print(comparison_table(spec, comparison, shown, console.width))
                for row in comparison[comparison.status == "fail"].itertuples():
                    failed.append(f"{spec.id}.{row.quantity}")
                    progress.console.print(
                        f"[bold red]fail[/] {spec.id}.{escape(row.quantity)}: {escape(row.note)}"
                    )
                if _is_reference(spec):
                    rows = drift(spec.id, RESULTS_DIR / spec.id, folder)
                    if len(rows):
                        progress.console.print(drift_table(rows))
                    moved += [f"{spec.id}:{w}" for w in rows["what"]]
                else:
                    progress.console.print(
                        f"{spec.id}: a variant of the shipped spec; checked against the paper "
                        "only, not against the committed results",
                        highlight=False,
                    )
                progress.advance(task)
    except ServoError as exc:
        _fail(exc)
    if failed or moved:
        if failed:
            err_console.print(f"[bold red]check failed:[/] {escape(', '.join(failed))}")
        if moved:
            err_console.print(f"[bold red]moved against results/:[/] {escape(', '.join(moved))}")
        raise typer.Exit(code=1)
    console.print("[green]check passed: every reported number is reproduced, calibrated, "
                  "by construction or a deviation inside its band; nothing moved[/]")  # fmt: skip


@app.command("report")
@_guarded
def report_(
    results: Annotated[
        Path, typer.Option("--results", help="Results folder to summarise.")
    ] = RESULTS_DIR,
    readme: Annotated[
        bool, typer.Option("--readme/--no-readme", help="Also update README's experiment table.")
    ] = True,
) -> None:
    """Write results/REPORT.md from the results folders (and the README's experiment table)."""
    from servo_cli import report
    from servo_cli.spec import load

    try:
        specs = [load(p) for p in sorted(EXPERIMENTS_DIR.glob("*.toml"))]
    except ServoError as exc:
        _fail(exc)
    path = report.write_summary(results, specs)
    if readme:
        report.update_readme(EXPERIMENTS_DIR.parent / "README.md", results, specs)
    console.print(f"wrote {path}")


@app.command()
@_guarded
def sweep(
    name: Annotated[str, typer.Argument(metavar="EXP|SWEEP")],
    vary: Annotated[
        list[str] | None,
        typer.Option(
            "--vary", help="A swept field: key.path=start:stop:count (repeat for a grid)."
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
    """
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    from servo_cli import report
    from servo_cli import sweep as sw
    from servo_cli.defaults import METRIC_UNITS
    from servo_cli.files import folder_lock
    from servo_cli.placeholders import unknown_metrics
    from servo_cli.spec import SWEEPS_DIR, load_sweep, read, spec_path, validate

    lock = contextlib.ExitStack()
    try:
        builtin = load_sweep(name) if (SWEEPS_DIR / f"{name}.toml").is_file() else None
        exp_id = builtin.experiment if builtin else name
        if builtin is None and not (EXPERIMENTS_DIR / f"{name}.toml").is_file():
            sweeps = ", ".join(sorted(p.stem for p in SWEEPS_DIR.glob("*.toml")))
            experiments = ", ".join(sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml")))
            if not name.endswith(".toml"):
                raise ServoError(f"unknown experiment or sweep {name!r} (experiments: "
                                 f"{experiments}; built-in sweeps: {sweeps})")  # fmt: skip
        path = spec_path(exp_id)
        plan = sw.make_plan(
            read(path), str(path), [*(builtin.set if builtin else []), *(set_ or [])],
            vary or (builtin.vary if builtin else []),
            seeds if seeds is not None else (builtin.seeds if builtin else 1), batch_size,
            run or (builtin.runs if builtin else None),
        )  # fmt: skip
        spec = plan.spec_of(tuple(v.values[0] for v in plan.varies))
        # each sweep its own folder: a built-in one by name, an ad-hoc one by its arguments
        adhoc = f"{spec.id}-{plan.key()[:12]}"
        folder = out or RESULTS_DIR / "sweeps" / (name if builtin else adhoc)
        lock.enter_context(folder_lock(folder))  # one process writes a sweep's folder
        todo = report.pending_batches(folder, plan.key(), plan.n_batches)
        simulated = set(plan.runs) or {r.name for r in spec.runs}
        reported = [r.metric for r in spec.reported.values()]
        wanted = metric or (builtin.metrics if builtin else [])
        if spec.runs:
            wanted = wanted or [
                m.split(".", 1)[1] for m in reported if m.split(".")[0] in simulated
            ]
            unknown = unknown_metrics(sorted(set(wanted)), dict.fromkeys(METRIC_UNITS, 0.0))
            if unknown:
                raise ServoError(f"--metric: no per-run metric {unknown[0]}")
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
            seconds = min(len(plan.points), len(todo) * plan.batch_size) * _last_wall_time(spec.id)
        console.print(
            f"sweep {escape(name)}: {len(plan.points)} points ({len(todo)} of "
            f"{plan.n_batches} batches to run), {samples} samples per point; about "
            f"{seconds:.0f} s on one core", highlight=False
        )  # fmt: skip
        with Progress(
            SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
            TextColumn("{task.completed}/{task.total} batches"), TimeElapsedColumn(),
            console=console, transient=True, disable=not console.is_terminal,
        ) as progress:  # fmt: skip
            task = progress.add_task(f"sweep {name}", total=plan.n_batches,
                                     completed=plan.n_batches - len(todo))  # fmt: skip
            for b, rows in sw.iter_batches(plan, todo, workers, scheduler, connect_timeout):
                report.write_csv(rows, report.batch_path(folder, b))
                progress.advance(task)
        rows = report.collect_batches(folder, plan.n_batches)
        unknown = sorted(set(wanted) - set(rows.columns))
        if unknown:
            raise ServoError(f"no metric {unknown[0]!r}; metrics: {', '.join(rows.columns[3:])}")
        summary = sw.summarise(rows, plan.varies)
        committed = validate(plan.data, plan.source, list(plan.overrides))
        paths = report.write_sweep(folder, rows, summary, plan.varies[0].path,
                                   sorted(set(wanted)), f"{name} sweep", committed)  # fmt: skip
    except ServoError as exc:
        _fail(exc)
    finally:
        lock.close()
    console.print(f"{len(plan.points)} points x {len(simulated)} runs "
                  f"({plan.n_batches - len(todo)} batches reused); wrote {folder}:")  # fmt: skip
    for p in paths:
        console.print(f"  {p.name}")


def main() -> None:
    """Entry point of ``servo`` and ``python -m servo_cli``: a usage error is one line, exit 2."""
    # typer vendors click: find its exception base through a public subclass
    click_exception = next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException")
    try:
        code = app(standalone_mode=False)
    except click_exception as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":  # plain `servo`: the help
            exc.show()
        else:
            err_console.print(f"error: {escape(exc.format_message())}", highlight=False)
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        err_console.print("interrupted")
        sys.exit(130)
    sys.exit(code or 0)
