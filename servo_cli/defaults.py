"""Locations and limits known before any heavy import (the CLI starts without numpy or pandas).

Specs: the folder given by ``--experiments`` (or ``SERVO_EXPERIMENTS``), else ``experiments/`` in
the working directory if there is one, else the specs shipped inside the package. Results: the
folder given by ``--results`` (or ``SERVO_RESULTS``), else ``results/`` in the working directory.
``MAX_SAMPLES`` bounds one trajectory (``servo_cli.runner.check_size``).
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


def experiments_dir() -> Path:
    """Return the folder the CLI reads specs from (see the module docstring)."""
    given = os.environ.get("SERVO_EXPERIMENTS")
    if given:
        return Path(given)
    here = Path("experiments")
    return here if here.is_dir() and any(here.glob("*.toml")) else shipped_experiments()


def sweeps_dir() -> Path:
    """Return the folder of the built-in sweeps (``sweeps/`` inside the specs folder)."""
    return experiments_dir() / "sweeps"


def results_dir() -> Path:
    """Return the folder results are written to (see the module docstring)."""
    return Path(os.environ.get("SERVO_RESULTS") or "results")


def spec_files(folder: Path | None = None) -> list[Path]:
    """Return the ``*.toml`` specs of a folder (the specs folder by default) in natural order.

    Natural order: exp2 before exp10.
    """
    folder = folder or experiments_dir()
    return sorted(folder.glob("*.toml"), key=lambda p: _natural(p.stem))


def _natural(text: str) -> list[tuple[int, int | str]]:
    return [(0, int(t)) if t.isdigit() else (1, t) for t in re.split(r"(\d+)", text) if t]
