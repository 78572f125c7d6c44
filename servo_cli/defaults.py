"""Locations and limits known before any heavy import (the CLI starts without numpy or pandas).

Specs: the folder given by ``--experiments`` (or ``SERVO_EXPERIMENTS``), else the checkout's
``experiments/`` when the working directory is inside a checkout of servo (``project_root``),
else ``experiments/`` in the working directory if there is one, else the specs shipped inside
the package. Results: the folder given by ``--results`` (or ``SERVO_RESULTS``), else the
checkout's ``results/`` inside a checkout (``cd tests && servo run exp1`` writes the project's
results, not ``tests/results/``), else ``results/`` in the working directory. ``MAX_SAMPLES``
bounds one trajectory (``servo_cli.record.runner.check_size``). ``paper_column`` is what the
lists of experiments (``servo list``, the README, the report) say in their paper column.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent

MAX_SAMPLES = 5_000_000
"""Default limit of samples per trajectory (5e6: 14 h of a 0.01 s rig, about 240 MB of arrays
and 500 MB of CSV per run); ``servo run --max-samples`` changes it."""


def shipped_experiments() -> Path:
    """Return the folder of the specs that come with the package.

    An installed wheel holds them as package data (``servo_cli/experiments``); a source checkout
    (an editable install) has them at the top level, ``experiments/`` beside the package.
    """
    inside = _PACKAGE / "experiments"
    return inside if inside.is_dir() else _PACKAGE.parent / "experiments"


def project_root() -> Path | None:
    """Return the checkout of servo the working directory is in (or under), if any.

    A checkout is a folder holding ``pyproject.toml`` of the ``servo-cli`` project and an
    ``experiments/`` folder of specs; its path is given relative to the working directory, as
    the CLI prints paths.
    """
    here = Path.cwd()
    for level, folder in enumerate((here, *here.parents)):
        try:
            project = (folder / "pyproject.toml").read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            continue
        if 'name = "servo-cli"' in project and any((folder / "experiments").glob("*.toml")):
            return Path(*([".."] * level)) if level else Path()
    return None


def experiments_dir() -> Path:
    """Return the folder the CLI reads specs from (see the module docstring)."""
    given = os.environ.get("SERVO_EXPERIMENTS")
    if given:
        return Path(given)
    root = project_root()
    if root is not None:
        return root / "experiments"
    here = Path("experiments")
    return here if here.is_dir() and any(here.glob("*.toml")) else shipped_experiments()


def sweeps_dir() -> Path:
    """Return the folder of the built-in sweeps (``sweeps/`` inside the specs folder)."""
    return experiments_dir() / "sweeps"


def results_dir() -> Path:
    """Return the folder results are written to (see the module docstring)."""
    given = os.environ.get("SERVO_RESULTS")
    if given:
        return Path(given)
    root = project_root()
    return root / "results" if root is not None else Path("results")


def spec_files(folder: Path | None = None) -> list[Path]:
    """Return the ``*.toml`` specs of a folder (the specs folder by default) in natural order.

    Natural order: exp2 before exp10.
    """
    folder = folder or experiments_dir()
    return sorted(folder.glob("*.toml"), key=lambda p: _natural(p.stem))


def _natural(text: str) -> list[tuple[int, int | str]]:
    return [(0, int(t)) if t.isdigit() else (1, t) for t in re.split(r"(\d+)", text) if t]


def paper_column(paper: str, cross_paper: bool) -> str:
    """Return an experiment's paper column: its spec's ``paper``, or for a cross-paper one
    (``ExperimentSpec.cross_paper``: a model of one paper, a method of the other) both papers,
    and that neither has it."""
    return "A and B (neither has it)" if cross_paper else paper
