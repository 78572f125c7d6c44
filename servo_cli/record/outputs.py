"""Files from numbers: an experiment's CSV tables, PNG figures and manifest.

Every file is written atomically (a temporary file in the same folder, then ``os.replace``).
A run first removes the folder's old ``manifest.json`` and writes the new one last, so a folder
without a manifest is an interrupted run, never a complete-looking mix. Nothing here computes
physics.
"""

from __future__ import annotations

import json
import platform
import subprocess
from collections.abc import Mapping
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from servo_cli import __version__
from servo_cli.errors import ServoError
from servo_cli.kinds.context import Result
from servo_cli.numerics.compiled import source_hash
from servo_cli.record.files import atomic_write, is_complete, publish, sha256
from servo_cli.record.machine import fingerprint
from servo_cli.spec.forms import spec_hash
from servo_cli.spec.schema import ExperimentSpec

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType

FLOAT_FORMAT = "%.10g"
STYLE: dict[RcKeyType, Any] = {
    "figure.figsize": (7.0, 4.2),
    "figure.dpi": 110,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "font.size": 9,
    "legend.fontsize": 8,
    "lines.linewidth": 1.4,
    # every figure lays itself out: a plain fig.savefig of result.plot() keeps it whole
    "figure.constrained_layout.use": True,
}
PACKAGES = ("numpy", "scipy", "pandas", "matplotlib", "pydantic", "typer", "rich")


def trajectory_frame(result: Result) -> pd.DataFrame:
    """Return all runs' trajectories in one long-format table (units in the headers).

    A run with replicates contributes its first replicate (the others are summarised in its
    metrics; ``Result.trajectories`` holds them all).
    """
    frames = [
        tr.lane(0).to_frame([name], result.u_unit) for name, tr in result.trajectories.items()
    ]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """Write ``frame`` as CSV atomically, floats with ten significant digits."""
    atomic_write(path, lambda p: frame.to_csv(p, index=False, float_format=FLOAT_FORMAT))


def git_state() -> dict[str, object]:
    """Return the git commit of the working tree and whether its code has uncommitted changes."""
    root = Path(__file__).resolve().parent.parent

    def git(*args: str) -> str:
        try:
            return subprocess.run(
                ["git", *args], cwd=root, capture_output=True, text=True, check=False
            ).stdout.strip()
        except OSError:  # no git on this machine
            return ""

    # results/ is what a run writes, so only changes elsewhere make the code "dirty"
    dirty = bool(git("status", "--porcelain", "--", ".", ":(exclude)results"))
    return {"commit": git("rev-parse", "HEAD") or None, "dirty": dirty}


def code_hash() -> str:
    """Return the SHA-256 over the package's Python sources (what ``servo run`` skips on)."""
    return source_hash()


def read_manifest(out: Path) -> dict | None:
    """Return the manifest of a results folder, or None if there is none (or it is unreadable)."""
    try:
        record = json.loads((out / "manifest.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return record if isinstance(record, dict) else None


def is_current(out: Path, spec: ExperimentSpec) -> bool:
    """Whether ``out`` holds a finished run of this exact spec with this exact code."""
    m = read_manifest(out)
    return (
        m is not None
        and m.get("spec_hash") == spec_hash(spec)
        and m.get("code_hash") == code_hash()
        and is_complete(out)
    )


def manifest(result: Result, overrides: list[str] | None = None) -> dict[str, object]:
    """Return what identifies a result: spec, hashes, seed, versions and the machine.

    Nothing in it changes when the same result is computed again (no time, no commit: those
    go to the run log, ``run_log``), so a folder whose numbers did not move keeps its bytes.
    The ``files`` and their SHA-256 are added by ``write``.
    """
    versions: dict[str, str | None] = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "experiment": result.spec.id,
        "spec_hash": spec_hash(result.spec),
        "seed": result.spec.seed,
        "spec": result.spec.model_dump(mode="json"),
        "servo_version": __version__,
        "code_hash": code_hash(),
        "python": platform.python_version(),
        "packages": versions,
        "overrides": overrides or [],
        "machine": fingerprint(),
    }


def run_log(started: datetime, ended: datetime) -> str:
    """Return the text of ``run.json``: when this run was, its wall time, commit and machine."""
    record = {
        "started": started.isoformat(),
        "ended": ended.isoformat(),
        "wall_time_s": (ended - started).total_seconds(),
        "git": git_state(),
        "machine": fingerprint()["id"],
    }
    return json.dumps(record, indent=2) + "\n"


def _save(fig: plt.Figure, path: Path) -> None:
    if fig.get_layout_engine() is None:  # a figure with its own layout keeps it
        fig.tight_layout()
    atomic_write(path, lambda p: fig.savefig(p, format="png"))
    plt.close(fig)


def metrics_frame(
    metrics: Mapping[str, float], units: Mapping[str, str] | None = None
) -> pd.DataFrame:
    """Return the metrics as a table sorted by name; with ``units`` the unit where known.

    The unit of a per-run metric ``RUN.NAME`` is that of ``NAME`` (its paper's
    ``metric_units``, ``Result.metric_units``); analyses' metrics have none recorded (empty).
    """
    frame = pd.DataFrame(sorted(metrics.items()), columns=["metric", "value"])
    if units is not None:
        frame["unit"] = [units.get(m.rpartition(".")[2], "") for m in frame["metric"]]
    return frame


def draw_figures(result: Result, name: str | None = None) -> dict[str, plt.Figure]:
    """Return the spec's figures by name (``[[plots]]``), or only the one called ``name``."""
    chosen = [p for p in result.spec.plots if name is None or p.name == name]
    if name is not None and not chosen:
        known = ", ".join(p.name for p in result.spec.plots)
        raise ServoError(f"{result.spec.id}: no figure {name!r} (figures: {known})")
    with plt.rc_context(STYLE):
        out = {}
        for plot in chosen:
            out[plot.name] = result.figures[plot.name].draw(result, plot)
    return out


def write(
    result: Result,
    out: Path,
    started: datetime,
    overrides: list[str] | None = None,
    figures: bool = True,
) -> list[Path]:
    """Write the files of one experiment as the folder ``out`` and return their paths.

    The folder is replaced as a whole (``servo_cli.record.files.publish``): a reader, or a run that
    is killed, sees either the complete old result or the complete new one. ``manifest.json``,
    written last, lists every file with its SHA-256 (``is_complete`` checks them).
    ``overrides`` (the ``--set`` items of a variant) are recorded in the manifest; without
    ``figures`` only the CSV tables and the manifest are written (``servo check``).

    When every table and figure comes out byte for byte as the folder already holds them, the
    manifest keeps the machine it names (the one that first computed these bytes), and if
    nothing else in it changed either the folder is left untouched: a rerun that reproduces a
    result changes no file. The time and commit of each run go to ``run.json`` beside them.
    """
    previous = read_manifest(out)

    def write_into(folder: Path) -> list[Path]:
        written = []
        tables = {
            "trajectories": trajectory_frame(result),
            "metrics": metrics_frame(result.metrics, result.metric_units),
            "comparison": result.comparison,
            **result.tables,
        }
        for name, frame in tables.items():
            path = folder / f"{name}.csv"
            write_csv(frame, path)
            written.append(path)
        with plt.rc_context(STYLE):  # the style holds for the layout and the saving too
            for name, fig in (draw_figures(result) if figures else {}).items():
                path = folder / f"{name}.png"
                _save(fig, path)
                written.append(path)
        path = folder / "manifest.json"
        record = manifest(result, overrides) | {"files": {p.name: sha256(p) for p in written}}
        if previous is not None and previous.get("files") == record["files"]:
            record["machine"] = previous.get("machine", record["machine"])
        text = json.dumps(record, indent=2)
        atomic_write(path, lambda p: p.write_text(text + "\n"))
        return [*written, path]

    return publish(out, write_into, run_log(started, datetime.now(UTC)))
