"""What every ``servo`` command shares: consoles, options, spec loading, results folders, errors.

The commands (``servo_cli.cli.main``, ``servo_cli.cli.sweep``) parse and display; nothing here
computes physics.
"""

from __future__ import annotations

import functools
import json
import sys
from collections.abc import Callable
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, SupportsFloat

import typer
from rich.console import Console
from rich.markup import escape

from servo_cli.defaults import experiments_dir, results_dir, spec_files
from servo_cli.errors import ServoError

if TYPE_CHECKING:  # the heavy libraries are imported where they are used: `servo --help` is fast
    import pandas as pd
    from rich.progress import Progress

    from servo_cli.spec.schema import ExperimentSpec

# a CI log or a pipe is no terminal: rich would fall back to 80 columns and cut the tables
console = Console(width=None if sys.stdout.isatty() else 160, emoji=False)
err_console = Console(stderr=True, width=None if sys.stderr.isatty() else 160, emoji=False)


class OutputFormat(StrEnum):
    """How a command prints its result: a table for people, CSV or JSON for programs."""

    table = "table"
    csv = "csv"
    json = "json"


FormatOption = Annotated[
    OutputFormat,
    typer.Option(
        "--format",
        help="table (for people), csv or json (for programs: progress goes to stderr).",
    ),
]


def write_records(records: list[dict[str, object]], fmt: OutputFormat) -> None:
    """Print ``records`` to stdout as CSV (header from the first record) or as a JSON list."""
    if fmt is OutputFormat.json:
        clean = [{k: _plain(v) for k, v in r.items()} for r in records]
        sys.stdout.write(json.dumps(clean, indent=2, allow_nan=False) + "\n")
        return
    import csv

    if not records:
        return
    writer = csv.DictWriter(sys.stdout, fieldnames=list(records[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: _plain(v) for k, v in r.items()} for r in records)  # NaN: empty


def _plain(value: object) -> object:
    """A JSON value: strings and booleans as they are, numbers as floats, NaN as null."""
    if value is None or isinstance(value, str | bool):
        return value
    if not isinstance(value, SupportsFloat):  # numpy scalars are: they define __float__
        return str(value)
    number = float(value)
    return None if number != number else number


SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override a spec field: key.path=value (runs by name)."),
]
SeedOption = Annotated[int | None, typer.Option("--seed", help="Replace the spec's seed.")]
MaxSamplesOption = Annotated[
    int,
    typer.Option("--max-samples", min=1, help="Refuse trajectories longer than this (samples)."),
]


def complete_experiment(incomplete: str) -> list[str]:
    """The experiment ids that start with what was typed (shell completion of an EXP)."""
    return [p.stem for p in spec_files() if p.stem.startswith(incomplete)]


def experiment_ids(ids: list[str] | None, all_: bool) -> list[str]:
    if all_ or not ids:
        return [p.stem for p in spec_files()]
    return ids


def load_spec(exp_id: str, overrides: list[str] | None, seed: int | None) -> ExperimentSpec:
    from servo_cli.spec.loading import load, spec_path

    return load(spec_path(exp_id), overrides, seed)


def is_reference(spec: ExperimentSpec) -> bool:
    """Whether ``spec`` is the spec of its id in the specs folder (or that folder has none)."""
    from servo_cli.spec.forms import spec_hash
    from servo_cli.spec.loading import load

    shipped = experiments_dir() / f"{spec.id}.toml"
    if not shipped.is_file():
        return True
    try:
        return spec_hash(load(shipped)) == spec_hash(spec)
    except ServoError:
        return False


def results_folder(spec: ExperimentSpec, out: Path | None, results: Path | None = None) -> Path:
    """Return the results folder of a run: ``--out``, the reference, or the variant's own.

    The committed ``results/EXP/`` is written only by the spec as committed; a variant (any
    ``--set`` or ``--seed`` that changes the resolved spec) goes to
    ``results/variants/EXP/HASH/``, HASH the first 12 digits of its spec hash.
    """
    from servo_cli.spec.forms import spec_hash

    if out is not None:
        return out
    if results is not None:
        root, variants = results, results / "variants"
    else:
        root, variants = results_dir(), results_dir() / "variants"
    if is_reference(spec):
        return root / spec.id
    return variants / spec.id / spec_hash(spec)[:12]


def check_targets(
    ids: list[str],
    set_: list[str] | None,
    seed: int | None,
    out: Path | None,
    force: bool = True,
    results: Path | None = None,
) -> None:
    """Refuse, before any experiment runs, if a folder the command would write holds a file of
    the user's (``servo_cli.record.files.check_replaceable``): one line, and nothing written
    anywhere.

    Without ``force`` a folder whose results are current is not written, so not checked.
    """
    from servo_cli.record import outputs
    from servo_cli.record.files import check_replaceable

    for exp_id in ids:
        spec = load_spec(exp_id, set_, seed)
        folder = results_folder(spec, out, results)
        if force or not outputs.is_current(folder, spec):
            check_replaceable(folder)


def fail(exc: ServoError) -> None:
    err_console.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True)
    raise typer.Exit(code=2)


def guarded(command: Callable[..., None]) -> Callable[..., None]:
    """Turn every failure a user can cause into one line and an exit code (2; 130 on Ctrl-C)."""

    @functools.wraps(command)
    def wrapper(*args: object, **kwargs: object) -> None:
        try:
            command(*args, **kwargs)
        except ServoError as exc:
            fail(exc)
        except OSError as exc:
            where = f"{exc.filename}: " if exc.filename else ""
            fail(ServoError(f"{where}{exc.strerror or exc}"))
        except KeyboardInterrupt:
            err_console.print("interrupted")
            raise typer.Exit(code=130) from None

    return wrapper


def progress_bar(to_stderr: bool = False) -> Progress:
    """A transient progress bar on a terminal; its ``console`` carries the status lines.

    ``to_stderr``: the bar and the lines go to stderr (stdout carries CSV or JSON).
    """
    from rich.progress import BarColumn, Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

    where = err_console if to_stderr else console
    return Progress(
        SpinnerColumn(),
        TextColumn("{task.description}"),
        BarColumn(),
        TimeElapsedColumn(),
        console=where,
        transient=True,
        disable=not where.is_terminal,
    )


def comparison_records(spec_id: str, comparison: pd.DataFrame) -> list[dict[str, object]]:
    """The rows of a comparison (``comparison.csv``'s columns) with the experiment first."""
    return [{"experiment": spec_id, **row} for row in comparison.to_dict("records")]


def last_wall_time(exp_id: str) -> float:
    """The wall time of an experiment's last run here (``run.json``; 0 if unknown)."""
    try:
        return float(json.loads((results_dir() / exp_id / "run.json").read_text())["wall_time_s"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0.0


def lock_warnings() -> list[str]:
    from servo_cli.verify.environment import find_lock, lock_mismatches

    lock = find_lock()
    return [] if lock is None else lock_mismatches(lock)
