"""The reproduction report as one self-contained HTML page: ``results/REPORT.html``.

``servo report --html`` (and ``make reproduce``) write it for a reviewer: per paper a verdict
paragraph whose every number is counted here, then per experiment its rows (paper value,
reproduced value, deviation, status, reason and the band the reason explains) beside its
figures, then the built-in sweeps with their plots, the machine and packages of the committed
numbers and the verdict of the last ``servo check`` (``results/check.json``). The figures are
embedded as data URIs and the page needs no script and no network, so it opens offline and can
be attached to a review. The page is a Jinja2 template (``templates/report.html.j2``); this
module only reads the files and counts.
"""

from __future__ import annotations

import base64
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from servo_cli.defaults import sweeps_dir
from servo_cli.record.comparison import STATUSES
from servo_cli.record.files import GENERATED, check_ours, write_text_if_changed
from servo_cli.record.outputs import read_manifest
from servo_cli.report.tally import Row, groups
from servo_cli.spec.schema import ExperimentSpec

CHECK_FILE = "check.json"
"""The last ``servo check``'s verdict, in the results root (not committed: it is this machine's)."""


@dataclass
class _Experiment:
    id: str
    title: str
    source: str
    seed: int
    hash: str
    machine: str
    rows: list[Row] = field(default_factory=list)
    figures: list[dict[str, str]] = field(default_factory=list)


def _png(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _experiment(results: Path, spec: ExperimentSpec, rows: list[Row]) -> _Experiment:
    from servo_cli.record.machine import describe

    out = results / spec.id
    m = read_manifest(out) or {}
    machine = m.get("machine")
    where = describe(machine) if isinstance(machine, dict) else "an unknown machine"
    e = _Experiment(spec.id, spec.title, spec.source, int(m.get("seed", spec.seed)),
                    str(m.get("spec_hash", "?"))[:12], where)  # fmt: skip
    e.rows = [r for r in rows if r.experiment == spec.id]
    for plot in spec.plots:
        png = out / f"{plot.name}.png"
        if png.is_file():
            e.figures.append({"name": plot.name, "title": plot.title, "data": _png(png)})
    return e


def _sweeps(results: Path) -> list[dict[str, Any]]:
    out = []
    for path in sorted(sweeps_dir().glob("*.toml")):
        folder = results / "sweeps" / path.stem
        pngs = sorted(folder.glob("*.png"))
        if not pngs:
            continue
        data = tomllib.loads(path.read_text())
        out.append({
            "name": path.stem, "title": data.get("title", ""),
            "description": " ".join(str(data.get("description", "")).split()),
            "figures": [{"name": p.name, "data": _png(p)} for p in pngs],
        })  # fmt: skip
    return out


def report_html(results: Path, specs: list[ExperimentSpec]) -> str:
    """Return the page (see the module docstring) for the results root ``results``."""
    import jinja2

    from servo_cli.record.machine import describe

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("servo_cli.report.markdown", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
    )
    by_id = {s.id: s for s in specs}
    papers = [{"key": g.key, "title": g.title, "counts": g.counts, "n_values": len(g.values),
               "readings": g.readings, "n_derived": len(g.derived), "n_checks": len(g.checks),
               "verdict": g.verdict(),
               "experiments": [_experiment(results, by_id[e], g.rows) for e in g.experiments]}
              for g in groups(results, specs)]  # fmt: skip
    try:
        check = json.loads((results / CHECK_FILE).read_text())
    except (OSError, ValueError):
        check = None
    manifests: list[dict[str, Any]] = [read_manifest(results / s.id) or {} for s in specs]
    machine = next((m["machine"] for m in manifests if isinstance(m.get("machine"), dict)), None)
    packages: dict[str, Any] = next((m["packages"] for m in manifests if m.get("packages")), {})
    python = next((m["python"] for m in manifests if m.get("python")), "?")
    return env.get_template("report.html.j2").render(
        generated=GENERATED, results=str(results), papers=papers, statuses=STATUSES, check=check,
        sweeps=_sweeps(results),
        machine=describe(machine) if machine else "unknown", python=python,
        packages=", ".join(f"{k} {v}" for k, v in packages.items()),
    )  # fmt: skip


def write_report_html(results: Path, specs: list[ExperimentSpec]) -> tuple[Path, bool]:
    """Write ``results/REPORT.html`` atomically unless it already says the same; return its
    path and whether it changed.

    Raises
    ------
    ServoError
        A ``REPORT.html`` is there that servo did not write (``servo_cli.record.files.check_ours``).
    """
    path = results / "REPORT.html"
    check_ours(path)
    return path, write_text_if_changed(path, report_html(results, specs))
