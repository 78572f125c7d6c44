"""The ``servo`` command: parses, calls the runner and the report writer, displays.

Domain errors (``ServoError``) become one line on stderr and exit code 2; a ``servo check`` that
finds a reported number outside its tolerance without a documented reason exits with 1. The
sweep command is in ``servo_cli.cli.sweep``, what the commands share in ``servo_cli.cli.common``.
"""

from __future__ import annotations

import functools
import json
import os
import sys
import time
import tomllib
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, cast

import typer
from rich.markup import escape

from servo_cli.cli import check as cli_check
from servo_cli.cli import report as cli_report
from servo_cli.cli import sweep as cli_sweep
from servo_cli.cli import tolerance as cli_tolerance
from servo_cli.cli.common import (
    FormatOption,
    MaxSamplesOption,
    OutputFormat,
    SeedOption,
    SetOption,
    check_targets,
    comparison_records,
    complete_experiment,
    console,
    err_console,
    experiment_ids,
    fail,
    guarded,
    last_wall_time,
    load_spec,
    progress_bar,
    results_folder,
    write_records,
)
from servo_cli.cli.tables import comparison_table
from servo_cli.defaults import (
    MAX_SAMPLES,
    experiments_dir,
    paper_column,
    spec_files,
)
from servo_cli.errors import ServoError

if TYPE_CHECKING:
    import pandas as pd
    from typer._click.exceptions import ClickException

    from servo_cli.spec.schema import ExperimentSpec

app = typer.Typer(
    help="Reproduce two papers on DC servo-motor control on a simulated rig.",
    no_args_is_help=True,
    add_completion=True,  # servo --install-completion
    rich_markup_mode=None,  # help text is plain: a path like [/SWEEP] is no markup
    context_settings={"help_option_names": ["-h", "--help"]},
    pretty_exceptions_enable=False,
)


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
    experiments: Annotated[
        Path | None,
        typer.Option(
            "--experiments",
            help="Folder of specs (default: ./experiments if it has any, else the shipped ones).",
        ),
    ] = None,
    results: Annotated[
        Path | None,
        typer.Option("--results", help="Root of the results folders (default: ./results)."),
    ] = None,
) -> None:
    """Reproduce two papers on DC servo-motor control on a simulated rig."""
    # through the environment, so that worker processes (servo run --workers) see them too
    if experiments is not None:
        if not experiments.is_dir():
            fail(ServoError(f"--experiments {experiments}: no such folder"))
        os.environ["SERVO_EXPERIMENTS"] = str(experiments)
    if results is not None:
        os.environ["SERVO_RESULTS"] = str(results)


@app.command("list", short_help="List the experiments and what each reproduces.")
@guarded
def list_(fmt: FormatOption = OutputFormat.table) -> None:
    """List every experiment with its id, title and the paper section it reproduces.

    Examples:

    \b
      servo list
      servo list --format csv | grep ",B,"
    """
    from rich.table import Table

    records = []
    for path in spec_files():
        data = tomllib.loads(path.read_text())
        paper = paper_column(str(data.get("paper", "?")), data.get("cross_paper") is True)
        records.append(
            {
                "id": path.stem,
                "paper": paper,
                "source": data.get("source", ""),
                "title": data.get("title", ""),
            }
        )
    if fmt is not OutputFormat.table:
        write_records(records, fmt)
        return
    table = Table(title="experiments", caption=escape(f"specs: {experiments_dir().resolve()}"))
    for col in ("id", "paper", "source", "title"):
        table.add_column(col)
    for r in records:
        table.add_row(*(str(v) for v in r.values()))
    console.print(table)


@app.command(short_help="Print an experiment's resolved spec, as TOML.")
@guarded
def show(
    exp_id: Annotated[
        str,
        typer.Argument(
            metavar="EXP", autocompletion=complete_experiment, help="Experiment id or spec file."
        ),
    ],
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
    from servo_cli.spec.forms import to_toml
    from servo_cli.spec.schema import resolved

    spec = load_spec(exp_id, set_, seed)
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
    on_step: Callable[[str], None] | None = None,
    on_note: Callable[[str], None] | None = None,
) -> tuple[ExperimentSpec, pd.DataFrame, Path, bool]:
    """Run one experiment unless its results are current; return spec, comparison, folder, ran.

    ``results`` replaces the results root (a worker process of ``servo run --workers``);
    ``on_step`` is told each step (an in-process run's progress line), ``on_note`` a long run's
    estimate (``budget.slow_note``).
    """
    from servo_cli.record import budget, outputs, runner  # heavy: imported where needed

    spec = load_spec(exp_id, set_, seed)
    folder = results_folder(spec, out, results)
    if not force and outputs.is_current(folder, spec):
        from servo_cli.report.tally import read_comparison

        return spec, read_comparison(folder / "comparison.csv"), folder, False
    started = datetime.now(UTC)
    step = on_step or (lambda _: None)
    budget.check_size(spec, max_samples)
    if on_note is not None and (note := budget.slow_note(spec, last_wall_time(spec.id))):
        on_note(note)
    result = runner.run(spec, max_samples, step)
    step("writing the files and figures")
    outputs.write(result, folder, started, set_)
    return spec, result.comparison, folder, True


def _timed_run_one(
    exp_id: str,
    set_: list[str] | None,
    seed: int | None,
    out: Path | None,
    force: bool,
    max_samples: int,
    results: Path | None,
    on_step: Callable[[str], None] | None = None,
    on_note: Callable[[str], None] | None = None,
) -> tuple[ExperimentSpec, pd.DataFrame, Path, bool, float]:
    """``_run_one`` with its wall time (the unit of work of ``servo run --workers``)."""
    t0 = time.perf_counter()
    ran = _run_one(exp_id, set_, seed, out, force, max_samples, results, on_step, on_note)
    return (*ran, time.perf_counter() - t0)


@app.command(short_help="Run experiments; print paper against reproduced.")
@guarded
def run(
    exp_ids: Annotated[
        list[str] | None,
        typer.Argument(
            metavar="EXP...",
            autocompletion=complete_experiment,
            help="Experiment ids (servo list) or spec files.",
        ),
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
    fmt: FormatOption = OutputFormat.table,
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
      servo run exp4 --format csv > exp4.csv               # the comparison rows only
    """
    from servo_cli.report.markdown import experiment_status

    if bool(exp_ids) == all_:
        both = "name the experiments to run (servo list) or pass --all, not both"
        fail(ServoError(both if all_ else "name the experiments to run (servo list), or --all"))
    ids = experiment_ids(exp_ids, all_)
    if out is not None and len(ids) > 1:
        fail(ServoError("--out takes one experiment; got " + ", ".join(ids)))
    check_targets(ids, set_, seed, out, force, results)
    args = [(i, set_, seed, out, force, max_samples, results) for i in ids]
    done = {}
    with progress_bar(to_stderr=fmt is not OutputFormat.table) as progress:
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

                def step(what: str, exp_id: str = a[0]) -> None:
                    progress.update(task, description=f"{exp_id}: {what}")

                note = functools.partial(progress.console.print, highlight=False, soft_wrap=True)
                finished(a[0], _timed_run_one(*a, on_step=step, on_note=note))
        else:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor, as_completed

            context = multiprocessing.get_context("spawn")
            progress.update(task, description=f"running {len(ids)} experiments on {workers}")
            with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
                order = sorted(args, key=lambda a: -last_wall_time(a[0]))
                futures = {pool.submit(_timed_run_one, *a): a[0] for a in order}
                for future in as_completed(futures):
                    finished(futures[future], future.result())
    if fmt is not OutputFormat.table:
        write_records([r for i in ids for r in comparison_records(i, done[i][1])], fmt)
        return
    for exp_id in ids:
        console.print(comparison_table(*done[exp_id], console.width, not console.is_terminal))


app.command("report", short_help="Write results/REPORT.md and the README table.")(
    cli_report.report_
)
app.command(short_help="Rerun; check against the paper and results/.")(cli_check.check)
app.command(short_help="Measure cross-machine tolerances (results/tolerance/).")(
    cli_tolerance.tolerance
)
app.command(short_help="Sweep spec fields over a grid and noise seeds.")(cli_sweep.sweep)


def main() -> None:
    """Entry point of ``servo`` and ``python -m servo_cli``: a usage error is one line, exit 2."""
    # typer vendors click: find its exception base through a public subclass
    click_exception = cast(
        "type[ClickException]",
        next(c for c in typer.BadParameter.__mro__ if c.__name__ == "ClickException"),
    )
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
