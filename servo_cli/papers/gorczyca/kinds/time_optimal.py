"""Paper A's analyses of the time-optimal problem in closed form and of its runs (Secs. 3.1-3.2):
the solutions and their inverse, the suboptimal band, the model errors of Fig. 5."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, model_validator

from servo_cli.kinds.kind import AnalysisKind, no_metrics
from servo_cli.kinds.options import KindOptions, Name, PositiveFloat

if TYPE_CHECKING:
    from servo_cli.kinds.context import AnalysisContext, Output


class TimeOptimalAnalysis(KindOptions):
    """The time-optimal t1 and T of a model: closed form (linear) or quadrature (nonlinear).

    Metrics ``NAME.t1``, ``NAME.T``, ``NAME.x2_peak``; ``NAME`` is ``name`` or the model.
    ``params`` overrides the spec's parameters for this analysis only (a variant such as
    c = 3.05 computed beside the reference, so a reason can quote it as a placeholder).
    """

    kind: Literal["time_optimal"]
    model: Literal["linear", "nonlinear"]
    name: Name | None = None
    params: dict[str, float] = Field(default_factory=dict)
    a: Annotated[float, Field(lt=0)] | None = None
    """The linear model's a [1/s] as given (the rounded -0.7692 printed in Sec. 2.1) instead of
    Eq. (3) from the parameters; with ``b``, for ``model = "linear"`` only."""
    b: PositiveFloat | None = None
    """The linear model's b [rad/s^2] as given, with ``a``."""

    def param_overrides(self) -> dict[str, float]:
        """The parameters this analysis sets (``params``)."""
        return self.params

    @model_validator(mode="after")
    def _coefficients(self) -> TimeOptimalAnalysis:
        if (self.a is None) != (self.b is None):
            raise ValueError("give both a and b of the linear model, or neither")
        if self.a is not None and self.model != "linear":
            raise ValueError("a and b are the linear model's coefficients (model = 'linear')")
        return self


def time_optimal_metrics(a: TimeOptimalAnalysis) -> tuple[str, ...]:
    """``NAME.t1``, ``NAME.T``, ``NAME.x2_peak``."""
    name = a.name or a.model
    return (f"{name}.t1", f"{name}.T", f"{name}.x2_peak")


class TimeOptimalInverse(KindOptions):
    """The linear model (a, b) whose closed-form time-optimal solution has a given (t1, T).

    Inverts the closed form of Sec. 3.1 (``phase_plane.linear_time_optimal_inverse``), starting
    from the spec's linear model. Metrics ``NAME.a`` [1/s], ``NAME.b`` [rad/s^2], ``NAME.Ts``
    = -1/a [s] (Eq. 3), ``NAME.v_inf`` = -b/a [rad/s] (the top speed) and ``NAME.residual`` [s]
    (the forward closed form's miss at the solution); ``NAME`` is ``name`` or ``inverse``.
    """

    kind: Literal["time_optimal_inverse"]
    name: Name | None = None
    t1: PositiveFloat
    T: PositiveFloat

    @model_validator(mode="after")
    def _reachable(self) -> TimeOptimalInverse:
        if not self.t1 < self.T < 2.0 * self.t1:
            raise ValueError(
                f"no linear model has t1 = {self.t1} s, T = {self.T} s: need t1 < T < 2 t1"
            )
        return self


def time_optimal_inverse_metrics(a: TimeOptimalInverse) -> tuple[str, ...]:
    """``NAME.{a, b, Ts, v_inf, residual}``."""
    return tuple(f"{a.name or 'inverse'}.{k}" for k in ("a", "b", "Ts", "v_inf", "residual"))


class SuboptimalBand(KindOptions):
    """The band |z1| < M of the time-suboptimal regulator (Sec. 3.1, paper A) and its runs.

    ``runs`` are time-suboptimal runs (``switching_curve`` with one M). From M and the spec's
    models: ``band.M_rel`` = 100 M / x1f [%], the band's half-width as a relative angle error;
    ``band.x2_curve`` [rad/s], the velocity at which the linear model's switching curve enters
    the band (``phase_plane.switching_curve_entry``); ``band.coast`` [rad], the angle the
    nominal nonlinear model (Eq. 16) covers from that velocity to rest with u = 0
    (``phase_plane.coasting_angle``). Per run: ``band.RUN.x2_entry`` [rad/s], the true
    velocity (not the tachogenerator's reading) at the first sample whose measured angle, the
    regulator's, is inside the band; ``band.RUN.u_cmd_final`` and
    ``band.RUN.u_final`` [-], |u_cmd| and the |u| applied after the dead zone at the end of the
    run.
    """

    kind: Literal["suboptimal_band"]
    runs: Annotated[list[str], Field(min_length=1)]

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return list(self.runs)


def suboptimal_band_metrics(a: SuboptimalBand) -> tuple[str, ...]:
    """``band.{M_rel, x2_curve, coast}`` and ``band.RUN.{x2_entry, u_cmd_final, u_final}``."""
    per_run = tuple(f"band.{r}.{k}" for r in a.runs for k in ("x2_entry", "u_cmd_final", "u_final"))
    return ("band.M_rel", "band.x2_curve", "band.coast", *per_run)


class ModelError(KindOptions):
    """Errors eps = nominal-model simulation minus rig (Fig. 5 of paper A)."""

    kind: Literal["model_error"]
    pairs: list[tuple[str, str]]
    t_from: float = 0.0

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [n for pair in self.pairs for n in pair]


def _time_optimal(options: TimeOptimalAnalysis, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.runs import time_optimal

    return time_optimal(options, ctx)


def _time_optimal_inverse(options: TimeOptimalInverse, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.runs import time_optimal_inverse

    return time_optimal_inverse(options, ctx)


def _suboptimal_band(options: SuboptimalBand, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.runs import suboptimal_band

    return suboptimal_band(options, ctx)


def _model_error(options: ModelError, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.runs import model_error

    return model_error(options, ctx)


TIME_OPTIMAL = AnalysisKind(
    options=TimeOptimalAnalysis, analyse=_time_optimal, metric_names=time_optimal_metrics
)
TIME_OPTIMAL_INVERSE = AnalysisKind(
    options=TimeOptimalInverse,
    analyse=_time_optimal_inverse,
    metric_names=time_optimal_inverse_metrics,
)
SUBOPTIMAL_BAND = AnalysisKind(
    options=SuboptimalBand, analyse=_suboptimal_band, metric_names=suboptimal_band_metrics
)
MODEL_ERROR = AnalysisKind(options=ModelError, analyse=_model_error, metric_names=no_metrics)
