"""Paper A's optimal-control analyses (exp2, exp5): the structural solvers of Secs. 3.2 and 3.5."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field

from servo_cli.kinds.kind import AnalysisKind
from servo_cli.kinds.options import KindOptions, Name, PositiveFloat

if TYPE_CHECKING:
    from servo_cli.kinds.context import AnalysisContext, Output


class TimeOptimalOptions(KindOptions):
    """Options of ``time_optimal_mse`` (exp2)."""

    kind: Literal["time_optimal_mse"]
    sensitivities: list[str] = Field(default_factory=lambda: ["c", "a7+"])
    tol: Annotated[float, Field(gt=0, lt=1e-3)] = 1e-9


def time_optimal_mse_metrics(a: TimeOptimalOptions) -> tuple[str, ...]:
    """The structural solver's metrics for both models, the quadrature, the sensitivities."""
    return (
        "nonlinear.*",
        "linear.*",
        "quadrature.t1",
        "quadrature.T",
        "closed_form.t1",
        "closed_form.T",
        *(f"sensitivity.{p}.*" for p in a.sensitivities),
    )


class QuadraticOptions(KindOptions):
    """Options of ``quadratic_optimal`` (exp5): the horizons (the weights are parameters).

    ``T`` splits the optimal control's integral (the rest is the linearised tail value);
    ``T_lq`` is the horizon of the saturated LQ run, which sticks short of the target and
    creeps back with a time constant of about 140 s, so its tail estimate needs a long run.
    """

    kind: Literal["quadratic_optimal"]
    T: Annotated[float, Field(gt=5, le=200)] = 30.0
    T_lq: Annotated[float, Field(gt=5, le=5000)] = 1500.0
    rig: bool = True
    name: Name | None = None
    """Prefix of every metric (``NAME.lq.S``): a variant beside the reference, with ``params``;
    its readings table is ``NAME_readings``."""
    params: dict[str, float] = Field(default_factory=dict)
    """Overrides of the spec's parameters for this analysis only (c = 3.05 beside 2.99)."""
    paper: tuple[PositiveFloat, PositiveFloat] | None = None
    """The paper's (S_lq, S_opt) of Sec. 3.5: each reading's costs are then also given as their
    excess over these [%]."""

    def param_overrides(self) -> dict[str, float]:
        """The parameters this analysis sets (``params``)."""
        return self.params


def quadratic_metrics(a: QuadraticOptions) -> tuple[str, ...]:
    """LQ, optimal and rig costs, their ratios, the readings' extremes, the residuals."""
    rig = tuple(f"{run}.{k}" for run in ("rig_lq", "rig_opt") for k in ("S", "S_cmd", "z1_end"))
    rig += ("rig_ratio", "rig_ratio_cmd")
    volts = ["S_lq", "S_opt", "ratio"]
    volts += [f"{k}_vs_paper" for k in volts] if a.paper else []
    names = (
        "lq.K1",
        "lq.K2",
        "lq.S",
        "lq.remainder",
        "opt.S",
        "opt.remainder",
        "opt.s.residual.*",
        "ratio",
        "max_ratio",
        *(f"volts_no_half.{k}" for k in volts),
        *(rig if a.rig else ()),
    )
    return tuple(f"{a.name}.{n}" for n in names) if a.name else names


def _time_optimal_mse(options: TimeOptimalOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.optimal import time_optimal_mse

    return time_optimal_mse(options, ctx)


def _quadratic_optimal(options: QuadraticOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.optimal import quadratic_optimal

    return quadratic_optimal(options, ctx)


TIME_OPTIMAL_MSE = AnalysisKind(
    options=TimeOptimalOptions, analyse=_time_optimal_mse, metric_names=time_optimal_mse_metrics
)
QUADRATIC_OPTIMAL = AnalysisKind(
    options=QuadraticOptions, analyse=_quadratic_optimal, metric_names=quadratic_metrics
)
