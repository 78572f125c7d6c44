"""Locations and limits known before any heavy import (the CLI starts without numpy or pandas).

``EXPERIMENTS_DIR`` holds the shipped specs, ``RESULTS_DIR`` the committed results of the source
tree; ``MAX_SAMPLES`` bounds one trajectory (``servo_cli.runner.check_size``).
"""

from pathlib import Path

EXPERIMENTS_DIR = Path(__file__).resolve().parent.parent / "experiments"
SWEEPS_DIR = EXPERIMENTS_DIR / "sweeps"
RESULTS_DIR = EXPERIMENTS_DIR.parent / "results"

MAX_SAMPLES = 5_000_000
"""Default limit of samples per trajectory (5e6: 14 h of a 0.01 s rig, about 240 MB of arrays
and 500 MB of CSV per run); ``servo run --max-samples`` changes it."""

METRIC_UNITS = {
    "x1_final": "rad",
    "steady_err": "%",
    "control_time": "s",
    "arrival_time": "s",
    "settled": "-",
    "x1_T": "rad",
    "x2_T": "rad/s",
    "rel_err_T": "%",
    "rel_err_rest": "%",
}
"""Units of the per-run metrics (for axis labels and tables)."""

BANG_BANG_METRICS = ("x1_T", "x2_T", "rel_err_T", "rel_err_rest")
"""The per-run metrics that only a bang-bang schedule (with its horizon T) has."""
