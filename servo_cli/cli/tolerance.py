"""``servo tolerance``: measure the cross-machine tolerances ``servo check`` uses elsewhere
(``servo_cli.verify.tolerance``). This module parses and displays.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from servo_cli.cli.common import complete_experiment, console, experiment_ids, guarded, progress_bar
from servo_cli.defaults import results_dir
from servo_cli.errors import ServoError

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID


@guarded
def tolerance(
    exp_ids: Annotated[
        list[str] | None,
        typer.Argument(
            metavar="EXP...",
            autocompletion=complete_experiment,
            help="Experiment ids (default: every one).",
        ),
    ] = None,
    trials: Annotated[
        int, typer.Option("--trials", min=1, help="One-ulp perturbation trials per experiment.")
    ] = 12,
    environments: Annotated[
        bool,
        typer.Option(
            "--environments/--no-environments",
            help="Also rerun under each arithmetic environment this machine offers.",
        ),
    ] = True,
    force: Annotated[
        bool, typer.Option("--force", help="Measure even if the table is current.")
    ] = False,
) -> None:
    """Measure how far each number moves when the arithmetic moves, for servo check elsewhere.

    For each experiment: its committed results/EXP are rerun with every parameter moved by one
    ulp (--trials times, random signs) and, with --environments, in a subprocess under each
    arithmetic environment this machine can select (numpy SIMD levels, OpenBLAS kernel sets,
    glibc without FMA, numba's generic target), saying whether the files come out byte for
    byte the same. Each number's tolerance is 4 x its largest deviation (never less than the
    same-machine 1e-9); results/tolerance/EXP.json keeps it, with the SHA-256 of the
    metrics.csv it belongs to. A current table is skipped unless --force. Minutes, not seconds.

    Examples:

    \b
      servo tolerance exp9                  # after servo run exp9
      servo tolerance --trials 4 --no-environments
    """
    from servo_cli.record.files import check_ours
    from servo_cli.verify import tolerance as tol

    ids = experiment_ids(exp_ids, False)
    for exp_id in ids:  # every table first: refused before anything is measured
        check_ours(tol.path_of(results_dir(), exp_id), lambda p: tol.read(p) is not None)
    for exp_id in ids:
        committed = results_dir() / exp_id
        path = tol.path_of(results_dir(), exp_id)
        if not force and _measured(path, committed):
            console.print(f"{exp_id}: tolerances current (skipped); {path}", highlight=False)
            continue
        if not (committed / "metrics.csv").is_file():
            raise ServoError(f"{exp_id}: no results in {committed}; run `servo run {exp_id}`")
        with progress_bar() as progress:
            task = progress.add_task(exp_id, total=None)

            def step(what: str, task: TaskID = task, progress: Progress = progress) -> None:
                progress.update(task, description=what)

            table = tol.measure(exp_id, committed, trials, None if environments else [], step)
        tol.write(table, path)
        wide = sorted(table.spread, key=lambda k: -_relative(table.spread[k], committed, k))[:3]
        identical = sum("byte-identical" in t for t in table.trials)
        n_env = sum(":" in t and not t.startswith("one ulp") for t in table.trials)
        fragile = ", ".join(table.statuses) or "none"
        console.print(
            f"{exp_id}: {trials} one-ulp trials, {n_env} environments ({identical} "
            f"byte-identical); widest spreads: {', '.join(wide)}; statuses not the same in "
            f"every trial: {fragile}; {path}",
            highlight=False,
            soft_wrap=True,
        )


def _measured(path: Path, committed: Path) -> bool:
    """Whether the table ``path`` is current for ``committed`` and as measured (else measure)."""
    from servo_cli.verify import tolerance as tol

    try:
        return tol.verified(path, committed) is not None
    except ServoError:
        return False


def _relative(spread: float, committed: Path, name: str) -> float:
    """A spread relative to the committed value (for the summary line's ordering)."""
    import pandas as pd

    frame = pd.read_csv(committed / "metrics.csv").set_index("metric")["value"]
    value = abs(float(frame.get(name, 1.0))) if name in frame.index else 1.0
    return spread / value if value else spread
