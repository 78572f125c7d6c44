"""Experiment-specific analyses and figures, registered by kind.

The generic runner simulates ``[[runs]]`` and knows a few paper A analyses; anything else an
experiment computes (paper B's discrete-model checks, RLS, self-tuners; paper A's optimal-control
solutions) is an *analysis plugin*: a pydantic model for its options and a function

    analysis(spec, options, result) -> None

that adds metrics, tables and trajectories to ``result`` (``servo_cli.runner.Result``), and
optionally figure functions ``plot(result, plot_spec) -> matplotlib Figure`` used by the report.
Both are named here as ``"module:attribute"`` and imported only when used, so validating a spec
never imports matplotlib and no module imports the runner at import time.
"""

from __future__ import annotations

import importlib
from typing import Any

from pydantic import BaseModel

ANALYSES: dict[str, tuple[str, str]] = {
    "time_optimal_mse": (
        "servo_cli.optimal.experiments:TimeOptimalOptions",
        "servo_cli.optimal.experiments:time_optimal_mse",
    ),
    "quadratic_optimal": (
        "servo_cli.optimal.experiments:QuadraticOptions",
        "servo_cli.optimal.experiments:quadratic_optimal",
    ),
    # kind: ("module:OptionsModel", "module:function")
    "datasheet": (
        "servo_cli.paper_b.experiments:DatasheetOptions",
        "servo_cli.paper_b.experiments:datasheet",
    ),
    "discrete_models": (
        "servo_cli.paper_b.experiments:DiscreteModelsOptions",
        "servo_cli.paper_b.experiments:discrete_models",
    ),
    "time_scales": (
        "servo_cli.paper_b.experiments:TimeScalesOptions",
        "servo_cli.paper_b.experiments:time_scales",
    ),
    "rls_convergence": (
        "servo_cli.paper_b.experiments:RLSOptions",
        "servo_cli.paper_b.experiments:rls_convergence",
    ),
    "self_tuning": (
        "servo_cli.paper_b.experiments:SelfTuningOptions",
        "servo_cli.paper_b.experiments:self_tuning",
    ),
    "self_tuner_comparison": (
        "servo_cli.paper_b.experiments:ComparisonOptions",
        "servo_cli.paper_b.experiments:self_tuner_comparison",
    ),
}
"""Analysis kinds beyond the runner's built-in ones."""

PLOTS: dict[str, str] = {
    "switching_function": "servo_cli.optimal.figures:switching_function",
    "time_optimal_states": "servo_cli.optimal.figures:time_optimal_states",
    "quadratic_nominal": "servo_cli.optimal.figures:quadratic_nominal",
    "quadratic_rig": "servo_cli.optimal.figures:quadratic_rig",
    # kind: "module:function"
    "discrete_errors": "servo_cli.paper_b.figures:discrete_errors",
    "time_scales": "servo_cli.paper_b.figures:time_scales",
    "rls_convergence": "servo_cli.paper_b.figures:rls_convergence",
    "rls_errors": "servo_cli.paper_b.figures:rls_errors",
    "tracking": "servo_cli.paper_b.figures:tracking",
    "disturbed": "servo_cli.paper_b.figures:disturbed",
    "paired": "servo_cli.paper_b.figures:paired",
}
"""Figure kinds beyond the report's built-in ones."""


def _resolve(target: str) -> Any:
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def options_model(kind: str) -> type[BaseModel]:
    """Return the options model of analysis ``kind`` (KeyError if unknown)."""
    return _resolve(ANALYSES[kind][0])


def analysis_function(kind: str) -> Any:
    """Return the function of analysis ``kind``."""
    return _resolve(ANALYSES[kind][1])


def plot_function(kind: str) -> Any:
    """Return the figure function of plot ``kind``."""
    return _resolve(PLOTS[kind])
