"""The reproduction report as one self-contained HTML page: ``results/REPORT.html``.

``servo report --html`` (and ``make reproduce``) write it for a reviewer, as a replication
article: a table of contents; per paper a conclusion whose every number is read from the rows
(``servo_cli.report.verdicts``); per experiment what the paper claims (its sections, figures and
equations), then its rows, each with a one-line verdict and its measured reasoning folded under
it, the figures that support them right under them (``servo_cli.report.article``), full width,
each a link to its PNG at full resolution; the machine and packages each experiment's manifest
names; the built-in sweeps' plots; the verdict of the last ``servo check``
(``results/check.json``: when, on which machine, at which commit). The figures are embedded as
data URIs and the page needs no script and no network, so it opens offline and can be attached
to a review. The page is a Jinja2 template (``templates/report.html.j2``); this module only
reads the files and counts.
"""

from __future__ import annotations

import base64
import json
import os
import re
import struct
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from servo_cli.defaults import sweeps_dir
from servo_cli.record.comparison import STATUSES
from servo_cli.record.files import GENERATED, check_ours, write_text_if_changed
from servo_cli.record.outputs import read_manifest
from servo_cli.report.article import sections
from servo_cli.report.tally import Group, Row, groups
from servo_cli.report.verdicts import anchor, conclusion, first_sentence, shown, verdict_line
from servo_cli.spec.schema import ExperimentSpec

if TYPE_CHECKING:
    from markupsafe import Markup

CHECK_FILE = "check.json"
"""The last ``servo check``'s verdict, in the results root (not committed: it is this machine's)."""


_CODE = re.compile(r"`([^`]+)`|([A-Za-z]\w*(?:[./][A-Za-z_]\w*)+|[A-Za-z]\w*_\w*)")
"""In a note: a span in backticks (an expression), or an identifier (``rel_err_lin``,
``servo_cli.papers``, ``readings.csv``, ``servo_cli/papers/gorczyca/metrics.py``)."""


def identifiers(text: str) -> Markup:
    """Return a note as HTML with its identifiers in ``<code class="id">`` (kept on one line by
    the page's style, never broken inside) and its backticked expressions in ``<code>``."""
    from markupsafe import Markup, escape

    out, at = [], 0
    for m in _CODE.finditer(text):
        expression, name = m.group(1), m.group(2)
        if name is not None and "_" not in name:  # a dotted name or a path, not "e.g", "rad/s"
            if "." not in name or min(len(part) for part in re.split("[./]", name)) < 2:
                continue
        out.append(escape(text[at : m.start()]))
        if expression is not None:
            out.append(Markup("<code>{}</code>").format(expression))
        else:
            out.append(Markup('<code class="id">{}</code>').format(name))
        at = m.end()
    out.append(escape(text[at:]))
    return Markup("").join(out)


@dataclass(frozen=True)
class Figure:
    """A PNG of the page: embedded (``data``), linked at full size (``href``, relative to the
    page) and its width in pixels as drawn (``width``)."""

    name: str
    title: str
    data: str
    href: str
    width: int
    file: str
    """The PNG's path in the results root, as the caption names it."""


@dataclass(frozen=True)
class RowView:
    """A row with the words the page shows for it."""

    row: Row
    anchor: str
    verdict: str


@dataclass
class Part:
    """Rows of an experiment and the figures right under them."""

    rows: list[RowView] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)


@dataclass
class Experiment:
    """One experiment of the page, as its spec and manifest say."""

    id: str
    title: str
    source: str
    description: str
    seed: int
    hash: str
    machine: str
    machine_id: str
    python: str
    packages: str
    parts: list[Part] = field(default_factory=list)

    @property
    def rows(self) -> list[RowView]:
        """Every row of the experiment, in the page's order."""
        return [v for part in self.parts for v in part.rows]


def _figure(path: Path, where: tuple[Path, Path], title: str) -> Figure:
    """Return a PNG of the page; ``where`` is the results root and the page's folder."""
    data = path.read_bytes()
    (width,) = struct.unpack(">I", data[16:20])  # the PNG header's IHDR width
    results, page_dir = where
    href = Path(os.path.relpath(path, page_dir)).as_posix()
    uri = "data:image/png;base64," + base64.b64encode(data).decode("ascii")
    return Figure(path.stem, title, uri, href, width, path.relative_to(results).as_posix())


def _environment(m: dict[str, object]) -> tuple[str, str, str, str]:
    """Return the machine (one line and its id), Python and packages a manifest names."""
    from servo_cli.record.machine import describe

    machine = m.get("machine")
    if not isinstance(machine, dict):
        return "an unknown machine", "?", "?", "not recorded"
    packages = m.get("packages")
    named = dict(packages) if isinstance(packages, dict) else {}
    listed = ", ".join(f"{k} {v}" for k, v in named.items())
    if "numba" not in named:
        listed += "; numba (its version not recorded in this manifest)"
    return describe(machine), str(machine.get("id", "?")), str(m.get("python", "?")), listed


def _experiment(results: Path, page_dir: Path, spec: ExperimentSpec, rows: list[Row]) -> Experiment:
    out = results / spec.id
    m = read_manifest(out) or {}
    machine, machine_id, python, packages = _environment(m)
    seed = m.get("seed", spec.seed)
    e = Experiment(
        spec.id,
        spec.title,
        spec.source,
        " ".join(spec.description.split()),
        int(seed) if isinstance(seed, int) else spec.seed,
        str(m.get("spec_hash", "?"))[:12],
        machine,
        machine_id,
        python,
        packages,
    )
    drawn = [p for p in spec.plots if (out / f"{p.name}.png").is_file()]
    mine = [r for r in rows if r.experiment == spec.id]
    for section in sections(spec, mine, drawn):
        e.parts.append(
            Part(
                [RowView(r, anchor(r), verdict_line(r)) for r in section.rows],
                [
                    _figure(out / f"{p.name}.png", (results, page_dir), p.title)
                    for p in section.plots
                ],
            )
        )
    return e


def _sweeps(results: Path, page_dir: Path) -> list[dict[str, object]]:
    out: list[dict[str, object]] = []
    for path in sorted(sweeps_dir().glob("*.toml")):
        pngs = sorted((results / "sweeps" / path.stem).glob("*.png"))
        if not pngs:
            continue
        data = tomllib.loads(path.read_text())
        out.append(
            {
                "name": path.stem,
                "title": data.get("title", ""),
                "description": " ".join(str(data.get("description", "")).split()),
                "figures": [_figure(p, (results, page_dir), p.stem) for p in pngs],
            }
        )
    return out


def _paper(
    g: Group, results: Path, page_dir: Path, by_id: dict[str, ExperimentSpec]
) -> dict[str, object]:
    parts, why = conclusion(g)
    return {
        "key": g.key,
        "title": g.title,
        "anchor": "paper-" + g.key.lower(),
        "counts": g.counts,
        "n_values": len(g.values),
        "readings": g.readings,
        "n_derived": len(g.derived),
        "n_checks": len(g.checks),
        "verdict": g.verdict(),
        "parts": parts,
        "why": why,
        "experiments": [_experiment(results, page_dir, by_id[e], g.rows) for e in g.experiments],
    }


def _machines(papers: list[dict[str, object]]) -> list[tuple[str, list[str]]]:
    """Return each machine the experiments were written on, with the experiments it wrote."""
    found: dict[str, list[str]] = {}
    for p in papers:
        experiments = p["experiments"]
        assert isinstance(experiments, list)
        for e in experiments:
            found.setdefault(e.machine, []).append(e.id)
    return list(found.items())


def _check(results: Path) -> dict[str, object] | None:
    try:
        record = json.loads((results / CHECK_FILE).read_text())
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def report_html(results: Path, specs: list[ExperimentSpec], page_dir: Path | None = None) -> str:
    """Return the page (see the module docstring) for the results root ``results``; its links
    to the PNGs are relative to ``page_dir`` (where the page goes: ``results`` by default)."""
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.PackageLoader("servo_cli.report.markdown", "templates"),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        undefined=jinja2.StrictUndefined,
    )
    env.filters["identifiers"] = identifiers
    here = page_dir if page_dir is not None else results
    by_id = {s.id: s for s in specs}
    papers = [_paper(g, results, here, by_id) for g in groups(results, specs)]
    return env.get_template("report.html.j2").render(
        generated=GENERATED,
        results=str(results),
        papers=papers,
        statuses=STATUSES,
        check=_check(results),
        sweeps=_sweeps(results, here),
        machines=_machines(papers),
        shown=shown,
        first_sentence=first_sentence,
    )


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
