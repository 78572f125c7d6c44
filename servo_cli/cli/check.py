"""``servo check``: the committed results against a fresh run.

``check`` reruns experiments and compares them with the paper and with ``results/`` at the
level ``servo_cli.verify.drift.level`` chooses (this machine or another), with the cross-machine
tolerances ``servo tolerance`` measured (``servo_cli.cli.tolerance``). This module parses and
displays.
"""

from __future__ import annotations

import tempfile
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape

from servo_cli.cli.common import (
    FormatOption,
    MaxSamplesOption,
    OutputFormat,
    SeedOption,
    SetOption,
    comparison_records,
    complete_experiment,
    console,
    err_console,
    experiment_ids,
    fail,
    guarded,
    is_reference,
    load_spec,
    lock_warnings,
    progress_bar,
    write_records,
)
from servo_cli.cli.tables import comparison_table, drift_table
from servo_cli.defaults import MAX_SAMPLES, results_dir
from servo_cli.errors import ServoError

if TYPE_CHECKING:
    import pandas as pd
    from rich.progress import Progress


@guarded
def check(
    exp_ids: Annotated[
        list[str] | None,
        typer.Argument(
            metavar="EXP...",
            autocompletion=complete_experiment,
            help="Experiment ids (servo list) or spec files.",
        ),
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
    fmt: FormatOption = OutputFormat.table,
    sweeps: Annotated[
        list[str] | None,
        typer.Option(
            "--sweep",
            help="Also rerun this built-in sweep and hold its runs.csv and summary.csv to "
            "results/sweeps/ (repeatable; 'all' for every one). Alone: only the sweeps.",
        ),
    ] = None,
    verbose: Annotated[
        bool,
        typer.Option("--verbose", "-v", help="Print each experiment's comparison table too."),
    ] = False,
) -> None:
    """Rerun experiments and check them against the paper and against the committed results.

    Each experiment is run into a temporary folder (never into results/; --out and --results
    as for servo run keep the files elsewhere). Exit 1 if a reported
    number fails (outside its tolerance with no reason, outside the band its reason explains,
    or a calibrated or by-construction number that misses), or if any metric or reported row of
    a shipped spec moved against the committed results/EXP/: by more than relative 1e-9 on the
    machine that wrote them (the fingerprint in their manifest.json), by more than the measured
    tolerances of results/tolerance/ on another machine (statuses and the words of the notes
    exactly); one line says which. A variant (--set, --seed) is checked against the paper only.
    One line per experiment (its statuses), then what failed or moved and the verdict;
    --verbose also prints the comparison tables.

    Examples:

    \b
      servo check                              # every experiment, about 30 s
      servo check exp2 --set params.c=2.0      # a variant: exits 1, T and t1 fail
      servo check exp4 --format json           # the rows as JSON; the verdict in the exit code
      servo check exp3 --verbose               # with the paper-versus-reproduced table
    """
    from servo_cli.record import outputs, runner
    from servo_cli.report.markdown import experiment_status
    from servo_cli.verify.drift import drift, level, level_line

    machine = fmt is not OutputFormat.table
    records: list[dict[str, object]] = []
    failed: list[str] = []
    moved: list[str] = []
    levels: dict[str, tuple[str, str]] = {}
    uncompared: list[str] = []  # shipped specs without committed results to compare with
    ids = [] if sweeps and not exp_ids else experiment_ids(exp_ids, False)
    if out is not None and len(ids) > 1:
        fail(
            ServoError(
                "--out takes one experiment (--results DIR keeps several); got " + ", ".join(ids)
            )
        )
    try:
        _check_targets(ids, out, results, set_, seed)
        for warning in lock_warnings():
            err_console.print(f"[yellow]warning:[/] {escape(warning)} (requirements.lock)")
        bar = progress_bar(to_stderr=machine)
        with tempfile.TemporaryDirectory(prefix="servo-check-") as tmp, bar as progress:
            task = progress.add_task("check", total=len(ids))
            for exp_id in ids:
                progress.update(task, description=f"checking {exp_id}")
                spec = load_spec(exp_id, set_, seed)
                folder = out or (results or Path(tmp)) / spec.id
                shown = folder if out is not None or results is not None else None
                started = datetime.now(UTC)

                def step(what: str, exp_id: str = spec.id) -> None:
                    progress.update(task, description=f"checking {exp_id}: {what}")

                result = runner.run(spec, max_samples, step)
                outputs.write(result, folder, started, set_, figures=False)
                comparison = result.comparison
                assert comparison is not None  # runner.run compares
                seconds = (datetime.now(UTC) - started).total_seconds()
                if machine:
                    records += comparison_records(spec.id, comparison)
                    progress.console.print(
                        f"{spec.id}: checked in {seconds:.1f} s", highlight=False
                    )
                else:
                    progress.console.print(
                        f"{spec.id}: checked in {seconds:.1f} s; {experiment_status(comparison)}",
                        highlight=False,
                    )
                if verbose and not machine:
                    progress.console.print(
                        comparison_table(
                            spec, comparison, shown, console.width, not console.is_terminal
                        )
                    )
                for row in comparison[comparison.status == "fail"].itertuples():
                    failed.append(f"{spec.id}.{row.quantity}")
                    progress.console.print(
                        f"[bold red]fail[/] {spec.id}.{escape(row.quantity)}: {escape(row.note)}"
                    )
                committed = results_dir() / spec.id
                if is_reference(spec) and not (committed / "comparison.csv").is_file():
                    uncompared.append(spec.id)
                    progress.console.print(
                        f"{spec.id}: no committed results in {committed} (an installed copy, "
                        "not a checkout?); checked against the paper only",
                        highlight=False,
                    )
                elif is_reference(spec):
                    kind, tolerances, wrote = level(spec.id, committed, results_dir())
                    levels[spec.id] = (kind, wrote)
                    rows = drift(spec.id, committed, folder, tolerances)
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
            for name in _sweep_names(sweeps or []):
                rows = _check_sweep(name, Path(tmp), progress)
                moved += [f"sweeps/{name}:{w}" for w in rows["what"]]
    except ServoError as exc:
        fail(exc)
    if machine:
        write_records(records, fmt)
    say = err_console if machine else console
    line = level_line(levels) if levels else ""
    if line:
        say.print(escape(line), highlight=False, soft_wrap=True)
    if failed or moved:
        if moved:
            err_console.print(
                f"[bold red]moved against results/:[/] {escape(', '.join(moved))}", soft_wrap=True
            )
        verdict = []
        if failed:
            verdict.append(f"{len(failed)} reported number(s) failed ({', '.join(failed)})")
        if moved:
            per_exp = sorted({m.split(":", 1)[0] for m in moved})
            verdict.append(
                f"{len(moved)} number(s), status(es) or note(s) moved beyond what "
                f"their level allows ({', '.join(per_exp)})"
            )
        err_console.print(
            f"[bold red]check failed:[/] {escape('; '.join(verdict))}", soft_wrap=True
        )
        _record(levels, line, f"check failed: {'; '.join(verdict)}", False, set_, seed)
        raise typer.Exit(code=1)
    against = f"no committed results for {', '.join(uncompared)}" if uncompared else "nothing moved"
    passed = (
        "check passed: every reported number is reproduced, calibrated, "
        f"by construction or a deviation inside its band; {against}"
    )
    say.print(f"[green]{passed}[/]")
    _record(levels, line, passed, True, set_, seed)


RECORD_KEYS = {"when", "passed", "verdict", "level", "experiments", "commit", "machine"}
"""The keys of ``results/check.json`` (``_record``): a JSON object with exactly these is servo's
(or with all but ``commit`` and ``machine``: a record of a servo before it kept them)."""


def _is_record(path: Path) -> bool:
    import json

    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):
        return False
    return isinstance(record, dict) and set(record) in (
        RECORD_KEYS,
        RECORD_KEYS - {"commit", "machine"},
    )


def _check_targets(
    ids: list[str],
    out: Path | None,
    results: Path | None,
    set_: list[str] | None,
    seed: int | None,
) -> None:
    """Refuse before anything runs if a folder the fresh results are kept in (--out, --results)
    or the verdict file ``check.json`` holds something of the user's, or a committed table of
    tolerances is not as measured (``servo_cli.verify.tolerance.verified``)."""
    from servo_cli.record.files import check_ours, check_replaceable
    from servo_cli.report.html import CHECK_FILE
    from servo_cli.verify.tolerance import path_of, verified

    if out is not None:
        check_replaceable(out)
    elif results is not None:
        for exp_id in ids:
            check_replaceable(results / load_spec(exp_id, set_, seed).id)
    if not set_ and seed is None:
        check_ours(results_dir() / CHECK_FILE, _is_record)
    for exp_id in ids:  # a loosened tolerance table, on this machine too
        spec = load_spec(exp_id, set_, seed)
        if is_reference(spec) and (results_dir() / spec.id / "metrics.csv").is_file():
            verified(path_of(results_dir(), spec.id), results_dir() / spec.id)


def _record(
    levels: dict[str, tuple[str, str]],
    line: str,
    verdict: str,
    passed: bool,
    overrides: list[str] | None,
    seed: int | None,
) -> None:
    """Keep the verdict of a check of the committed results for the HTML report (check.json)."""
    import json

    from servo_cli.record.files import atomic_write
    from servo_cli.record.machine import fingerprint
    from servo_cli.record.outputs import git_state
    from servo_cli.report.html import CHECK_FILE

    if not levels or overrides or seed is not None:  # a variant or nothing compared: no record
        return
    git = git_state()
    commit = f"{git['commit']}{' (with uncommitted changes)' if git['dirty'] else ''}"
    record = {
        "when": datetime.now(UTC).isoformat(timespec="seconds"),
        "passed": passed,
        "verdict": verdict,
        "level": line,
        "experiments": sorted(levels),
        "commit": commit if git["commit"] else "not in a git checkout",
        "machine": str(fingerprint()["id"]),
    }
    atomic_write(
        results_dir() / CHECK_FILE, lambda p: p.write_text(json.dumps(record, indent=2) + "\n")
    )


def _sweep_names(names: list[str]) -> list[str]:
    from servo_cli.defaults import sweeps_dir

    builtin = sorted(p.stem for p in sweeps_dir().glob("*.toml"))
    if "all" in names:
        return builtin
    unknown = [n for n in names if n not in builtin]
    if unknown:
        raise ServoError(
            f"--sweep {unknown[0]}: no built-in sweep (built-in: {', '.join(builtin)})"
        )
    return names


def _check_sweep(name: str, tmp: Path, progress: Progress) -> pd.DataFrame:
    """Rerun a built-in sweep into ``tmp`` and return what moved against results/sweeps/."""
    from servo_cli.record import sweep_files
    from servo_cli.record import sweeps as sw
    from servo_cli.record.outputs import write_csv
    from servo_cli.verify.drift import sweep_drift

    progress.console.print(f"sweeps/{name}: rerunning every batch", highlight=False)
    plan = sw.builtin_plan(name)
    fresh = tmp / "sweeps" / name
    # as servo sweep does: each batch through its CSV file, the summary from the files read back
    for b, rows in sw.iter_batches(plan, list(range(plan.n_batches))):
        write_csv(rows, sweep_files.batch_path(fresh, b))
    rows = sweep_files.collect_batches(fresh, plan.n_batches)
    write_csv(rows, fresh / "runs.csv")
    write_csv(sw.summarise(rows, plan.varies), fresh / "summary.csv")
    moved = sweep_drift(name, results_dir() / "sweeps" / name, fresh)
    if len(moved):
        progress.console.print(drift_table(moved))
    else:
        progress.console.print(f"sweeps/{name}: nothing moved (relative 1e-9)", highlight=False)
    return moved
