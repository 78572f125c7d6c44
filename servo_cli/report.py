"""Files from numbers: CSV tables, PNG figures, the manifest, and the reproduction report.

Every file is written atomically (a temporary file in the same folder, then ``os.replace``).
A run first removes the folder's old ``manifest.json`` and writes the new one last, so a folder
without a manifest is an interrupted run, never a complete-looking mix. Nothing here computes
physics.
"""

from __future__ import annotations

import hashlib
import json
import platform
import subprocess
from collections.abc import Callable
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from servo_cli import __version__, plugins
from servo_cli.defaults import METRIC_UNITS
from servo_cli.errors import ServoError
from servo_cli.files import atomic_write, is_complete, publish, sha256
from servo_cli.metrics import STATUSES
from servo_cli.params import A_MINUS, A_PLUS, A_PLUS_PRINTED
from servo_cli.plants import g_static
from servo_cli.runner import Result, linear_model
from servo_cli.spec import ExperimentSpec, PlotSpec, spec_hash
from servo_cli.timeoptimal import switching_curve

FLOAT_FORMAT = "%.10g"
STYLE = {
    "figure.figsize": (7.0, 4.2),
    "figure.dpi": 110,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "font.size": 9,
    "legend.fontsize": 8,
    "lines.linewidth": 1.4,
}
PACKAGES = ("numpy", "scipy", "pandas", "matplotlib", "pydantic", "typer", "rich")


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """Write ``frame`` as CSV atomically, floats with ten significant digits."""
    atomic_write(path, lambda p: frame.to_csv(p, index=False, float_format=FLOAT_FORMAT))


def git_state() -> dict[str, object]:
    """Return the git commit of the working tree and whether its code has uncommitted changes."""
    root = Path(__file__).resolve().parent.parent

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=root, capture_output=True, text=True, check=False
        ).stdout.strip()

    # results/ is what a run writes, so only changes elsewhere make the code "dirty"
    dirty = bool(git("status", "--porcelain", "--", ".", ":(exclude)results"))
    return {"commit": git("rev-parse", "HEAD") or None, "dirty": dirty}


def code_hash() -> str:
    """Return the SHA-256 over the package's Python sources (what ``servo run`` skips on)."""
    digest = hashlib.sha256()
    package = Path(__file__).resolve().parent
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def read_manifest(out: Path) -> dict | None:
    """Return the manifest of a results folder, or None if there is none (or it is unreadable)."""
    try:
        return json.loads((out / "manifest.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None


def is_current(out: Path, spec: ExperimentSpec) -> bool:
    """Whether ``out`` holds a finished run of this exact spec with this exact code."""
    m = read_manifest(out)
    return (
        m is not None
        and m.get("spec_hash") == spec_hash(spec)
        and m.get("code_hash") == code_hash()
        and is_complete(out)
    )


def manifest(result: Result, started: datetime, ended: datetime) -> dict[str, object]:
    """Return the provenance of a run: spec, hash, seed, versions, git state, times."""
    versions = {}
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
        "git": git_state(),
        "python": platform.python_version(),
        "packages": versions,
        "started": started.isoformat(),
        "ended": ended.isoformat(),
        "wall_time_s": (ended - started).total_seconds(),
    }


def _save(fig: plt.Figure, path: Path) -> None:
    fig.tight_layout()
    atomic_write(path, lambda p: fig.savefig(p, format="png"))
    plt.close(fig)


def _labels(result: Result) -> dict[str, str]:
    return {r.name: r.label for r in result.spec.runs}


def state_axes(title: str, measured: bool = False) -> tuple[plt.Figure, np.ndarray]:
    """Return the papers' trajectory figure: angle, velocity and the applied u against t.

    ``measured`` labels the rows as the rig's readings y1 (encoder), y2 (tachogenerator)
    rather than the states x1, x2.
    """
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7.0, 6.5))
    labels = (
        ("y1 [rad] (encoder)", "y2 [rad/s] (tachogenerator)", "u [-] (applied)")
        if measured
        else ("x1 [rad]", "x2 [rad/s]", "u [-] (applied)")
    )
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
    axes[2].set_xlabel("t [s]")
    axes[0].set_title(title)
    return fig, axes


MARK_STYLES = (("k", "X"), ("C3", "P"), ("C2", "D"), ("C4", "s"))
"""Colour and marker of the paper's values on a figure, one per mark (distinct, in the legend)."""


def plot_states(result: Result, plot: PlotSpec) -> plt.Figure:
    """Measured angle, velocity and applied control of the chosen runs (Figs. 4, 6 of paper A).

    The paper's values are drawn distinctly and named in the legend: a reported time as a
    vertical line through all three rows, an angle error as a point at (t, x1f (1 + e / 100)),
    a steady-state error as a level x1f (1 - e / 100) at the end. Where the figure marks angles,
    an inset zooms on the final approach, where their difference is visible.
    """
    fig, axes = state_axes(plot.title, measured=True)
    labels = _labels(result)
    x1f = result.spec.param("x1f")
    ends = []
    for name in plot.runs:
        tr = result.trajectories[name]
        keep = tr.t >= plot.t_from
        axes[0].plot(tr.t[keep], tr.y[0, keep, 0], label=labels[name])
        axes[1].plot(tr.t[keep], tr.y[0, keep, 1], label=labels[name])
        axes[2].step(tr.t[keep], tr.u[0, keep], where="post", label=labels[name])
        ends.append(tr.t[-1])
    axes[0].axhline(x1f, color="k", lw=0.8, ls=":", label="target x1f = 10π/9 rad")
    points = []  # (t, angle, colour, marker, label) of the marks on the angle
    for (colour, marker), mark in zip(MARK_STYLES, plot.marks, strict=False):
        rep = result.spec.reported[mark.quantity]
        if mark.kind == "time":
            for i, ax in enumerate(axes):
                ax.axvline(
                    rep.paper,
                    color=colour,
                    lw=1.0,
                    ls="--",
                    label=f"paper: {mark.quantity} = {rep.paper:g} s" if i == 0 else None,
                )
        elif mark.kind == "angle_error":
            label = f"paper: {mark.quantity} = {rep.paper:g} % at t = {mark.t:g} s"
            points.append((mark.t, x1f * (1 + rep.paper / 100), colour, marker, label))
        else:  # steady_error: a magnitude, drawn short of the target
            t_end = mark.t if mark.t is not None else max(ends)
            label = f"paper: {mark.quantity} = {rep.paper:g} % (drawn short of x1f)"
            points.append((t_end, x1f * (1 - rep.paper / 100), colour, marker, label))
    for t, angle, colour, marker, label in points:
        axes[0].plot([t], [angle], marker=marker, color=colour, ls="none", ms=8, label=label)
    if points:
        ts = [p[0] for p in points]
        angles = [p[1] for p in points]
        inset = axes[0].inset_axes([0.56, 0.08, 0.42, 0.55])
        for line in axes[0].get_lines():
            inset.plot(*line.get_data(), color=line.get_color(), ls=line.get_linestyle(),
                       marker=line.get_marker(), ms=6, lw=line.get_linewidth())  # fmt: skip
        span = max(abs(x1f - a) for a in angles) + 0.01 * x1f
        steady = any(m.kind == "steady_error" for m in plot.marks)
        inset.set_xlim(min(ts) - (1.5 if steady else 0.3), max(ts) + (0.1 if steady else 0.3))
        inset.set_ylim(x1f - 1.3 * span, x1f + 0.6 * span)
        inset.tick_params(labelsize=7)
        inset.set_title("final approach", fontsize=7)
        axes[0].indicate_inset_zoom(inset, edgecolor="0.5")
    # the velocity row is empty at the top right once the motor slows down: the legend goes there
    handles, names = axes[0].get_legend_handles_labels()
    axes[1].legend(handles, names, loc="upper right", fontsize=7)
    return fig


def plot_phase_plane(result: Result, plot: PlotSpec) -> plt.Figure:
    """Switching curve (bold) and optimal trajectories in the z-plane (Fig. 3 of paper A)."""
    fig, ax = plt.subplots(figsize=(7.0, 5.0))
    lin = linear_model(result.spec)
    x1f = result.spec.param("x1f")
    v = 0.999 * lin.b / -lin.a
    z2 = np.linspace(-v, v, 801)
    ax.plot(switching_curve(z2, lin.a, lin.b), z2, "k", lw=3.0, label="switching curve z1 = φ(z2)")
    for name in plot.runs:
        tr = result.trajectories[name]
        ax.plot(tr.x[0, :, 0] - x1f, tr.x[0, :, 1], label=_labels(result)[name])
    ax.plot([0.0], [0.0], "ko", ms=4)
    ax.set_xlabel("z1 = x1 - x1f [rad]")
    ax.set_ylabel("z2 = x2 [rad/s]")
    ax.set_ylim(-v, v)
    ax.legend(loc="lower left")
    ax.set_title(plot.title)
    return fig


def plot_errors(result: Result, plot: PlotSpec) -> plt.Figure:
    """eps1 and eps2, nominal simulation minus rig, for t >= t_from (Fig. 5 of paper A)."""
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7.0, 5.0))
    errors = result.tables["errors"]
    labels = _labels(result)
    for pair, grp in errors.groupby("pair", sort=False):
        keep = grp["t [s]"] >= plot.t_from
        rig = pair.split(" - ")[1]
        label = f"model minus {labels.get(rig, rig)}"
        axes[0].plot(grp["t [s]"][keep], grp["eps1 [rad]"][keep], label=label)
        axes[1].plot(grp["t [s]"][keep], grp["eps2 [rad/s]"][keep], label=label)
    for ax in axes:
        ax.axhline(0.0, color="k", lw=0.8)
    axes[0].set_ylabel("ε1 = x1 (model) - y1 (rig) [rad]")
    axes[1].set_ylabel("ε2 = x2 (model) - y2 (rig) [rad/s]")
    axes[1].set_xlabel("t [s]")
    axes[0].legend(loc="upper left", fontsize=7)
    axes[0].set_title(plot.title)
    return fig


def plot_g(result: Result, plot: PlotSpec) -> plt.Figure:
    """The inverted static characteristic u = g(x2) of Eqs. (6)-(8), printed and corrected."""
    fig, ax = plt.subplots()
    x2 = np.linspace(-4.5, 4.5, 1801)
    x2 = x2[x2 != 0.0]
    neg, pos = x2[x2 < 0], x2[x2 > 0]
    corrected = g_static(x2, A_MINUS, A_PLUS)
    ax.plot(neg, corrected[x2 < 0], "C0", label="g(x2), Table 1 (a7+ sign corrected)")
    ax.plot(pos, corrected[x2 > 0], "C0")
    printed = g_static(pos, A_MINUS, A_PLUS_PRINTED)
    ax.plot(pos, printed, "C3--", label="g(x2), a+ column as printed")
    ax.axhline(1.0, color="k", lw=0.8, ls=":")
    ax.axhline(-1.0, color="k", lw=0.8, ls=":", label="|u| = 1: top speed where g crosses it")
    ax.set_ylim(-1.3, 1.3)
    ax.set_xlabel("x2 [rad/s]")
    ax.set_ylabel("u = g(x2) [-]")
    ax.legend(loc="upper left")
    ax.set_title(plot.title)
    return fig


PLOTTERS: dict[str, Callable[[Result, PlotSpec], plt.Figure]] = {
    "states": plot_states,
    "phase_plane": plot_phase_plane,
    "errors": plot_errors,
    "g_characteristic": plot_g,
}


def metrics_frame(metrics: dict[str, float], with_units: bool = False) -> pd.DataFrame:
    """Return the metrics as a table sorted by name; ``with_units`` adds the unit where known.

    The unit of a per-run metric ``RUN.NAME`` is that of ``NAME`` (``METRIC_UNITS``); analyses'
    metrics have none recorded (empty).
    """
    frame = pd.DataFrame(sorted(metrics.items()), columns=["metric", "value"])
    if with_units:
        frame["unit"] = [METRIC_UNITS.get(m.rpartition(".")[2], "") for m in frame["metric"]]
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
            plotter = PLOTTERS.get(plot.kind) or plugins.plot_function(plot.kind)
            out[plot.name] = plotter(result, plot)
    return out


def write(
    result: Result,
    out: Path,
    started: datetime,
    overrides: list[str] | None = None,
    figures: bool = True,
) -> list[Path]:
    """Write the files of one experiment as the folder ``out`` and return their paths.

    The folder is replaced as a whole (``servo_cli.files.publish``): a reader, or a run that is
    killed, sees either the complete old result or the complete new one. ``manifest.json``,
    written last, lists every file with its SHA-256 (``is_complete`` checks them).
    ``overrides`` (the ``--set`` items of a variant) are recorded in the manifest; without
    ``figures`` only the CSV tables and the manifest are written (``servo check``).
    """

    def write_into(folder: Path) -> list[Path]:
        written = []
        tables = {
            "trajectories": result.trajectory_frame(),
            "metrics": metrics_frame(result.metrics, with_units=True),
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
        record = manifest(result, started, datetime.now(UTC)) | {
            "overrides": overrides or [],
            "files": {p.name: sha256(p) for p in written},
        }
        text = json.dumps(record, indent=2)
        atomic_write(path, lambda p: p.write_text(text + "\n"))
        return [*written, path]

    return publish(out, write_into)


def _report_rows(comparison: pd.DataFrame) -> pd.DataFrame:
    """Return a comparison as REPORT.md shows it: the band a reason explains as ``[lo, hi]``."""
    band = [
        "" if pd.isna(lo) else f"[{lo:g}, {hi:g}]"
        for lo, hi in zip(comparison.expected_lo, comparison.expected_hi, strict=True)
    ]
    rows = comparison.drop(columns=["tolerance", "relative", "expected_lo", "expected_hi"])
    rows.insert(rows.columns.get_loc("status"), "band", band)
    return rows


def read_comparison(path: Path) -> pd.DataFrame:
    """Read a ``comparison.csv`` back (empty notes as empty strings)."""
    frame = pd.read_csv(path)
    frame["note"] = frame["note"].fillna("")
    return frame


def _md_table(frame: pd.DataFrame) -> str:
    """Return ``frame`` as a GitHub Markdown table (no index)."""

    def cell(v: object) -> str:
        text = f"{v:.6g}" if isinstance(v, float) else str(v)
        return " ".join(text.split()).replace("|", "\\|")

    head = "| " + " | ".join(frame.columns) + " |"
    rule = "| " + " | ".join("---" for _ in frame.columns) + " |"
    rows = ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.itertuples(index=False)]
    return "\n".join([head, rule, *rows])


def experiment_status(comparison: pd.DataFrame) -> str:
    """Return the one-line status of an experiment: counts per status."""
    counts = comparison["status"].value_counts()
    return ", ".join(f"{counts.get(s, 0)} {s}" for s in STATUSES)


def experiments_table(results_dir: Path, specs: list[ExperimentSpec]) -> str:
    """Return the Markdown table of experiments with their status (README and REPORT.md)."""
    rows = []
    for spec in specs:
        path = results_dir / spec.id / "comparison.csv"
        if not path.is_file():
            status = "not run"
        elif not is_complete(results_dir / spec.id):
            status = "incomplete (no finished manifest: run it again)"
        else:
            status = experiment_status(read_comparison(path))
        reproduces = f"{spec.source}: {spec.title}"
        rows.append(
            {"id": spec.id, "paper": spec.paper, "reproduces": reproduces, "status": status}
        )
    return _md_table(pd.DataFrame(rows, columns=["id", "paper", "reproduces", "status"]))


def summary_markdown(results_dir: Path, specs: list[ExperimentSpec]) -> str:
    """Return REPORT.md: a summary of every reported quantity, then one section per experiment."""
    frames = []
    for spec in specs:
        path = results_dir / spec.id / "comparison.csv"
        if path.is_file():
            frame = read_comparison(path)
            frame.insert(0, "experiment", spec.id)
            frames.append(frame)
    allrows = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["status"])
    lines = [
        "# Reproduction report",
        "",
        "Generated by `servo report` from the files in this folder; every number below is in "
        "`EXP/comparison.csv`, and every run's provenance in `EXP/manifest.json`.",
        "",
        f"**{len(allrows)} reported quantities: {experiment_status(allrows)}.**",
        "",
        experiments_table(results_dir, specs),
        "",
        "## All reported quantities",
        "",
    ]
    if frames:
        cols = ["experiment", "quantity", "unit", "paper", "reproduced", "rel_dev", "status"]
        lines.append(_md_table(allrows[cols]))
    for spec in specs:
        out = results_dir / spec.id
        m = read_manifest(out) or {}
        provenance = (
            f"Paper {spec.paper}, {spec.source}. Spec `experiments/{spec.id}.toml`, seed "
            f"{m.get('seed', spec.seed)}, spec hash `{str(m.get('spec_hash', '?'))[:12]}`; "
            f"git commit, versions and times in `{spec.id}/manifest.json`."
        )
        lines += ["", f"## {spec.id}: {spec.title}", "", provenance, "",
                  " ".join(spec.description.split()), ""]  # fmt: skip
        path = out / "comparison.csv"
        if not path.is_file():
            lines.append("*Not run yet.*")
            continue
        lines.append(_md_table(_report_rows(read_comparison(path))))
        for plot in spec.plots:
            if (out / f"{plot.name}.png").is_file():
                lines += ["", f"![{plot.title}]({spec.id}/{plot.name}.png)"]
    return "\n".join(lines) + "\n"


def write_summary(results_dir: Path, specs: list[ExperimentSpec]) -> Path:
    """Write ``results_dir/REPORT.md`` atomically and return its path."""
    path = results_dir / "REPORT.md"
    text = summary_markdown(results_dir, specs)
    atomic_write(path, lambda p: p.write_text(text))
    return path


README_START, README_END = "<!-- experiments:start -->", "<!-- experiments:end -->"


def update_readme(readme: Path, results_dir: Path, specs: list[ExperimentSpec]) -> None:
    """Replace the experiments table between the README's markers with the current one."""
    text = readme.read_text()
    head, rest = text.split(README_START, 1)
    _, tail = rest.split(README_END, 1)
    new = f"{head}{README_START}\n{experiments_table(results_dir, specs)}\n{README_END}{tail}"
    atomic_write(readme, lambda p: p.write_text(new))


def batch_path(out: Path, batch: int) -> Path:
    """Return the file of one finished sweep batch."""
    return out / "batches" / f"batch_{batch:05d}.csv"


def pending_batches(out: Path, key: str, n_batches: int) -> list[int]:
    """Return the batches a sweep still has to run, resetting ``out`` if it holds another sweep.

    ``out/sweep.json`` records the sweep's key; batches already written for the same key are
    finished (each batch file is written atomically) and are not run again.
    """
    marker = out / "sweep.json"
    try:
        same = json.loads(marker.read_text()).get("key") == key
    except (OSError, json.JSONDecodeError):
        same = False
    if not same:
        for old in (out / "batches").glob("batch_*.csv"):
            old.unlink()
        text = json.dumps({"key": key, "n_batches": n_batches}, indent=2)
        atomic_write(marker, lambda p: p.write_text(text + "\n"))
    return [b for b in range(n_batches) if not batch_path(out, b).is_file()]


def collect_batches(out: Path, n_batches: int) -> pd.DataFrame:
    """Read all batch files of a finished sweep back, in batch order."""
    return pd.concat([pd.read_csv(batch_path(out, b)) for b in range(n_batches)], ignore_index=True)


def _short(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


FIELD_UNITS = {
    "ts": "s", "t_final": "s", "substeps": "-", "rig.dead_zone": "-", "rig.u_bound": "-",
    "rig.encoder_counts": "counts/rev", "rig.tach_noise": "of full scale",
    "rig.tach_full_scale": "rad/s", "rig.angle_noise": "rad", "controller.t1": "s",
    "controller.T": "s", "controller.M": "rad",
}  # fmt: skip
"""Units of the spec fields a sweep varies (``params.NAME`` take the parameter table's)."""


def field_unit(spec: ExperimentSpec, path: str) -> str:
    """Return the unit of spec field ``path`` for an axis label ("" if none is known)."""
    if path.startswith("params."):
        entry = _parameter_table(spec).get(path.removeprefix("params."))
        return entry.unit if entry is not None else ""
    for key, unit in FIELD_UNITS.items():
        if path == key or path.endswith("." + key):
            return unit
    return ""


def _parameter_table(spec: ExperimentSpec) -> dict:
    from servo_cli.spec import parameter_table

    return dict(parameter_table(spec.paper))


def plot_sweep(
    summary: pd.DataFrame, x: str, metric: str, title: str, spec: ExperimentSpec | None = None
) -> plt.Figure:
    """Metric against the first swept field: mean with a 5-95 % band over seeds, per run.

    With the spec (as committed, without the swept values), runs are named by their labels,
    the axes carry units, the paper's value of a reported quantity on this metric is a dashed
    line in the run's colour, and a calibrated rig constant on the x-axis is marked at its
    calibrated value. A point whose metric is not finite is a cross at 0, not dropped; a
    verdict (only 0 and 1) is drawn as markers on two named levels.
    """
    fig, ax = plt.subplots()
    labels = {r.name: r.label for r in spec.runs} if spec is not None else {}
    if spec is not None and not spec.runs:
        labels = {spec.id: f"{spec.id}, the whole experiment at each point"}
    means = summary[f"{metric}.mean"].to_numpy(dtype=float)
    boolean = bool(np.isin(means[np.isfinite(means)], (0.0, 1.0)).all())
    others = [c for c in summary.columns[: summary.columns.get_loc("n")] if c not in (x, "run")]
    colours: dict[str, str] = {}
    for key, grp in summary.groupby(["run", *others], sort=False):
        key = key if isinstance(key, tuple) else (key,)
        pairs = zip(others, key[1:], strict=True)
        run = labels.get(str(key[0]), str(key[0]))
        label = ", ".join([run, *(f"{o} = {_short(v)}" for o, v in pairs)])
        grp = grp.sort_values(x)
        mean = grp[f"{metric}.mean"]
        style = {"ls": "none", "marker": "s", "ms": 6} if boolean else {"marker": "o", "ms": 3}
        line = ax.plot(grp[x], mean, label=label, **style)[0]
        colours.setdefault(str(key[0]), line.get_color())
        missing = grp[x][~np.isfinite(mean.to_numpy(dtype=float))]
        if len(missing):
            ax.plot(missing, np.zeros(len(missing)), "x", color=line.get_color(), ms=7,
                    label=f"{run}: not finite (drawn at 0)")  # fmt: skip
        if grp["n"].max() > 1 and not boolean:
            ax.fill_between(grp[x], grp[f"{metric}.q05"], grp[f"{metric}.q95"],
                            color=line.get_color(), alpha=0.2)  # fmt: skip
    unit = METRIC_UNITS.get(metric, "")
    if spec is not None:
        runs_shown = set(summary["run"])
        for name, rep in spec.reported.items():
            run_name, _, metric_name = rep.metric.partition(".")
            whole = not spec.runs and rep.metric == metric  # a spec without runs: full names
            if whole or (metric_name == metric and run_name in runs_shown):
                colour = colours.get(spec.id if whole else run_name, "k")
                ax.axhline(rep.paper, color=colour, ls="--", lw=1.0,
                           label=f"paper: {name} = {rep.paper:g} {rep.unit}")  # fmt: skip
                unit = unit or ("" if rep.unit == "claim" else rep.unit)
        constant = x.removeprefix("rig.")
        if x.startswith("rig.") and constant in spec.rig.calibrated:
            ax.axvline(getattr(spec.rig, constant), color="0.3", ls=":", lw=1.2,
                       label=f"calibrated {x} = {getattr(spec.rig, constant):g}")  # fmt: skip
    if boolean:  # a verdict (holds, settled): two levels, named
        ax.set_yticks([0.0, 1.0], ["no (0)", "yes (1)"])
        ax.set_ylim(-0.25, 1.25)
        unit = ""
    x_unit = field_unit(spec, x) if spec is not None else ""
    ax.set_xlabel(f"{x} [{x_unit}]" if x_unit else x)
    ax.set_ylabel(f"{metric} [{unit}]" if unit else metric)
    ax.set_title(title)
    ax.legend(loc="best", fontsize=7)
    return fig


def write_sweep(out: Path, rows: pd.DataFrame, summary: pd.DataFrame, x: str,
                metrics: list[str], title: str,
                spec: ExperimentSpec | None = None) -> list[Path]:  # fmt: skip
    """Write a sweep's run table, summary and plots into ``out``; return the paths."""
    paths = [out / "runs.csv", out / "summary.csv"]
    write_csv(rows, paths[0])
    write_csv(summary, paths[1])
    with plt.rc_context(STYLE):
        for metric in metrics:
            path = out / f"{metric}.png"
            _save(plot_sweep(summary, x, metric, f"{title}: {metric}", spec), path)
            paths.append(path)
    return paths
