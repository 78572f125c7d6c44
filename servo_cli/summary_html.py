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
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from servo_cli import registry
from servo_cli.defaults import sweeps_dir
from servo_cli.files import atomic_write
from servo_cli.metrics import STATUSES
from servo_cli.report import read_manifest
from servo_cli.spec import ExperimentSpec
from servo_cli.summary import read_comparison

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
    rows: list[dict[str, str]] = field(default_factory=list)
    figures: list[dict[str, str]] = field(default_factory=list)


def _png(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _number(value: float) -> str:
    return "" if not math.isfinite(value) else f"{value:.5g}"


def _rows(comparison: pd.DataFrame) -> list[dict[str, str]]:
    """The rows as the page shows them: claims in words and without a relative deviation; the
    relative deviation as (reproduced - paper) / |paper| in percent (one sign convention)."""
    out = []
    for r in comparison.itertuples(index=False):
        if r.unit == "claim":
            words = {1.0: "holds", 0.0: "does not hold"}
            paper = words.get(float(r.paper), _number(float(r.paper)))
            reproduced = words.get(float(r.reproduced), _number(float(r.reproduced)))
            deviation = ""
        else:
            paper, reproduced = _number(float(r.paper)), _number(float(r.reproduced))
            dev = float(r.reproduced) - float(r.paper)
            rel = dev / abs(float(r.paper)) if float(r.paper) != 0.0 else math.nan
            deviation = "" if not math.isfinite(dev) else f"{dev:+.3g}"
            if math.isfinite(rel):
                deviation += f" ({100 * rel:+.1f} %)"
        band = "" if pd.isna(r.expected_lo) else f"[{r.expected_lo:g}, {r.expected_hi:g}]"
        out.append({"quantity": str(r.quantity), "unit": str(r.unit), "paper": paper,
                    "reproduced": reproduced, "deviation": deviation, "status": str(r.status),
                    "note": str(r.note), "band": band})  # fmt: skip
    return out


def _counts(rows: list[dict[str, str]]) -> dict[str, int]:
    return {s: sum(1 for r in rows if r["status"] == s) for s in STATUSES}


def _verdict(key: str, experiments: list[_Experiment]) -> str:
    """One paragraph: how the paper's values fared, every number counted from the rows."""
    rows = [r for e in experiments for r in e.rows]
    if not rows:
        return f"Paper {key}: nothing has been run yet."
    c = _counts(rows)
    claims = [r for r in rows if r["unit"] == "claim"]
    held = sum(r["reproduced"] == "holds" for r in claims)
    text = (
        f"Of the {len(rows)} values paper {key} reports in {len(experiments)} experiments, "
        f"{c['reproduced']} are reproduced within their tolerance, {c['calibrated']} were "
        f"fitted (calibrated) and {c['by_construction']} hold by construction; "
        f"{c['deviation']} deviate, each with a measured reason and the band it explains, and "
        f"{c['fail']} fail."
    )
    if claims:
        text += f" Of its {len(claims)} claims in words, {held} hold on the simulated rig."
    return text


def _experiment(results: Path, spec: ExperimentSpec) -> _Experiment:
    from servo_cli.machine import describe

    out = results / spec.id
    m = read_manifest(out) or {}
    machine = m.get("machine")
    where = describe(machine) if isinstance(machine, dict) else "an unknown machine"
    e = _Experiment(spec.id, spec.title, spec.source, int(m.get("seed", spec.seed)),
                    str(m.get("spec_hash", "?"))[:12], where)  # fmt: skip
    path = out / "comparison.csv"
    if path.is_file():
        e.rows = _rows(read_comparison(path))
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

    from servo_cli.machine import describe

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("servo_cli", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
    )
    papers: list[dict[str, Any]] = []
    cross = 0
    for key, paper in registry.papers().items():
        own = [s for s in specs if s.paper == key and not s.cross_paper]
        experiments = [_experiment(results, s) for s in own]
        rows = [r for e in experiments for r in e.rows]
        papers.append({"key": key, "title": paper.title, "experiments": experiments,
                       "counts": _counts(rows), "rows": len(rows),
                       "verdict": _verdict(key, experiments)})  # fmt: skip
    crossing = [_experiment(results, s) for s in specs if s.cross_paper]
    if crossing:
        rows = [r for e in crossing for r in e.rows]
        cross = len(rows)
        papers.append({"key": "both", "title": "this project's cross-paper experiments",
                       "experiments": crossing, "counts": _counts(rows), "rows": len(rows),
                       "verdict": f"{cross} rows of experiments neither paper has; not counted "
                                  "among the papers' values."})  # fmt: skip
    try:
        check = json.loads((results / CHECK_FILE).read_text())
    except (OSError, ValueError):
        check = None
    manifests: list[dict[str, Any]] = [read_manifest(results / s.id) or {} for s in specs]
    machine = next((m["machine"] for m in manifests if isinstance(m.get("machine"), dict)), None)
    packages: dict[str, Any] = next((m["packages"] for m in manifests if m.get("packages")), {})
    python = next((m["python"] for m in manifests if m.get("python")), "?")
    return env.get_template("report.html.j2").render(
        results=str(results), papers=papers, statuses=STATUSES, check=check,
        total=sum(p["rows"] for p in papers) - cross, cross=cross, sweeps=_sweeps(results),
        machine=describe(machine) if machine else "unknown", python=python,
        packages=", ".join(f"{k} {v}" for k, v in packages.items()),
    )  # fmt: skip


def write_report_html(results: Path, specs: list[ExperimentSpec]) -> tuple[Path, bool]:
    """Write ``results/REPORT.html`` atomically unless it already says the same; return its
    path and whether it changed."""
    path = results / "REPORT.html"
    text = report_html(results, specs)
    try:
        if path.read_text() == text:
            return path, False
    except OSError:
        pass
    atomic_write(path, lambda p: p.write_text(text))
    return path, True
