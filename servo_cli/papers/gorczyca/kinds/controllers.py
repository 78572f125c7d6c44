"""Paper A's controller kinds: the open-loop bang-bang schedule (Sec. 3.3) and the
switching-curve regulator of Eq. (14) with its time-suboptimal variant (Sec. 3.1), and the
per-run metrics of a rest-to-rest run to x1f (Eq. 9 of paper A)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import model_validator

from servo_cli.errors import SpecError
from servo_cli.kinds.kind import ControllerKind
from servo_cli.kinds.options import KindOptions, PositiveFloat

if TYPE_CHECKING:
    from servo_cli.kinds.context import RunContext
    from servo_cli.papers.gorczyca.controllers import OpenLoopBangBang, SwitchingCurveRegulator
    from servo_cli.sim.simulate import Trajectory
    from servo_cli.spec.schema import RunSpec

METRIC_UNITS = {
    "x1_final": "rad",
    "steady_err": "%",
    "control_time": "s",
    "arrival_time": "s",
    "leave_time": "s",
    "stay_time": "s",
    "settled": "-",
    "x1_T": "rad",
    "x2_T": "rad/s",
    "rel_err_T": "%",
    "rel_err_rest": "%",
}
"""Units of the per-run metrics of a set-point run (``servo_cli.papers.gorczyca.metrics``)."""


BANG_BANG_METRICS = ("x1_T", "x2_T", "rel_err_T", "rel_err_rest")
"""The per-run metrics that only a bang-bang schedule (with its horizon T) has."""


SETTINGS: dict[str, float | None] = {"u_off": 0.01, "band_x1": 0.01, "band_x2": 0.05}
"""The ``[metrics]`` settings of a set-point run and their defaults
(``metrics.rest_to_rest_metrics``)."""


class BangBangOptions(KindOptions):
    """Open-loop schedule +1 on [0, t1), -1 on [t1, T), 0 afterwards (Sec. 3.3, paper A)."""

    kind: Literal["bang_bang"]
    t1: PositiveFloat
    T: PositiveFloat

    def horizon(self) -> float:
        """The horizon T [s] of the schedule."""
        return self.T

    @model_validator(mode="after")
    def _order(self) -> BangBangOptions:
        if self.T <= self.t1:
            raise ValueError(f"T must exceed t1 (got t1 = {self.t1}, T = {self.T})")
        return self


def bang_bang_of(run: RunSpec) -> BangBangOptions:
    """Return a run's open-loop schedule; a run of another controller is refused (SpecError)."""
    if not isinstance(run.controller, BangBangOptions):
        raise SpecError(f"run {run.name!r} is no bang_bang run (kind {run.controller.kind!r})")
    return run.controller


class SwitchingCurveOptions(KindOptions):
    """The regulator of Eq. (14); with ``M`` the time-suboptimal variant of Sec. 3.1."""

    kind: Literal["switching_curve"]
    M: PositiveFloat | None = None
    decay: Literal["compound", "proportional"] = "compound"


def metric_names(controller: BangBangOptions | SwitchingCurveOptions) -> tuple[str, ...]:
    """Return the per-run metrics of a set-point run: all of them for a bang-bang schedule."""
    bang_bang = isinstance(controller, BangBangOptions)
    return tuple(m for m in METRIC_UNITS if bang_bang or m not in BANG_BANG_METRICS)


def bang_bang(options: BangBangOptions, ctx: RunContext) -> OpenLoopBangBang:
    """Controller kind ``bang_bang``: +1 on [0, t1), -1 on [t1, T), 0 afterwards."""
    from servo_cli.papers.gorczyca.controllers import OpenLoopBangBang

    return OpenLoopBangBang(t1=options.t1, T=options.T)


def switching_curve(options: SwitchingCurveOptions, ctx: RunContext) -> SwitchingCurveRegulator:
    """Controller kind ``switching_curve``: Eq. (14) on the linear model, with ``M`` Sec. 3.1."""
    from servo_cli.papers.gorczyca.controllers import SwitchingCurveRegulator
    from servo_cli.papers.gorczyca.plants import linear_model

    lin = linear_model(ctx.params)
    return SwitchingCurveRegulator(
        a=lin.a,
        b=lin.b,
        x1f=ctx.params["x1f"],
        x2f=ctx.params["x2f"],
        M=options.M,
        decay=options.decay,
    )


def set_point_metrics(
    options: BangBangOptions | SwitchingCurveOptions, ctx: RunContext, tr: Trajectory
) -> dict[str, float]:
    """Per-run metrics of a rest-to-rest run to x1f (``metrics.rest_to_rest_metrics``)."""
    from servo_cli.papers.gorczyca.metrics import rest_to_rest_metrics

    T = options.T if isinstance(options, BangBangOptions) else None
    return rest_to_rest_metrics(
        tr.t,
        tr.y[0],
        tr.u[0],
        ctx.params["x1f"],
        ctx.params["x2f"],
        ctx.setting("u_off"),
        ctx.setting("band_x1"),
        ctx.setting("band_x2"),
        T,
    )


BANG_BANG = ControllerKind(
    options=BangBangOptions,
    build=bang_bang,
    metrics=set_point_metrics,
    metric_names=metric_names,
    settings=SETTINGS,
)
SWITCHING_CURVE = ControllerKind(
    options=SwitchingCurveOptions,
    build=switching_curve,
    metrics=set_point_metrics,
    metric_names=metric_names,
    settings=SETTINGS,
)
