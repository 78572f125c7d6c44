"""``servo report``: REPORT.md, REPORT.html and the README's tables from the result files
(``servo_cli.report``). This module parses and displays."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from servo_cli.cli.common import console, guarded
from servo_cli.defaults import results_dir, spec_files


@guarded
def report_(
    results: Annotated[
        Path | None, typer.Option("--results", help="Results folder to summarise.")
    ] = None,
    readme: Annotated[
        bool, typer.Option("--readme/--no-readme", help="Also update README's experiment table.")
    ] = True,
    html: Annotated[
        bool,
        typer.Option("--html", help="Also write REPORT.html: one page, figures inside, offline."),
    ] = False,
) -> None:
    """Write results/REPORT.md from the results folders (and the README's table).

    The README is the one of the servo checkout the working directory is in, if it has the
    tables' markers and the results are that checkout's. It reads the files only: run the
    experiments first (servo run, make reproduce). A REPORT.md or REPORT.html that servo did not
    write (its first line is servo's marker) stops the command before anything is written.

    Examples:

    \b
      servo report                                  # after servo run --all
      servo report --html                           # and results/REPORT.html
      servo report --results /tmp/r --no-readme     # a results root of its own
    """
    from servo_cli.record.files import check_ours
    from servo_cli.report.markdown import project_readme, update_readme, write_summary
    from servo_cli.spec.loading import load

    results = results or results_dir()
    for name in ("REPORT.md", "REPORT.html") if html else ("REPORT.md",):
        check_ours(results / name)  # every file first: refused before anything is written
    specs = [load(p) for p in spec_files()]
    path, wrote = write_summary(results, specs)
    if html:
        from servo_cli.report.html import write_report_html

        page, changed = write_report_html(results, specs)
        console.print(f"{'wrote' if changed else 'unchanged:'} {page}")
    if readme:
        readme_path, why = project_readme(results)
        if readme_path is None:
            console.print(f"README left alone: {why}", highlight=False)
        else:
            changed = update_readme(readme_path, results, specs)
            console.print(f"{'updated' if changed else 'unchanged:'} {readme_path}")
    console.print(f"{'wrote' if wrote else 'unchanged:'} {path}")
