"""Paper B's controller kind: the self-tuners of Secs. 5-7 with feedback linearisation (Eq. 33)
and RLS (Eq. 29), and the per-run metrics of a pulse-tracking run (Sec. 6)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

from pydantic import model_validator

from servo_cli.kinds.kind import ControllerKind
from servo_cli.kinds.options import KindOptions, PositiveFloat
from servo_cli.papers.mirsalim.kinds.fields import Parameter

if TYPE_CHECKING:
    from servo_cli.kinds.context import RunContext
    from servo_cli.papers.mirsalim.controllers.selftuning import SelfTuner
    from servo_cli.sim.simulate import Trajectory

TRACKING_UNITS = {
    "settling_mean": "s",
    "settling_max": "s",
    "rise_mean": "s",
    "rise_max": "s",
    "overshoot_mean": "%",
    "overshoot_max": "%",
    "unsettled": "-",
    "rms_error": "rad",
    "steady_rms": "rad",
    "saturated": "-",
    "first.settling": "s",
    "first.rise": "s",
    "first.overshoot": "%",
    "gain_final": "rad per control unit",
    "kappa_err": "-",
    "kappa_err_first": "-",
    "kappa_err_late": "-",
    "steps": "-",
    "gain_ratio": "-",
    "B_at_1_final": "-",
    "kappa_final": "control unit s^2/m",
}
"""Units of a self-tuner run's per-run metrics (``tracking.tracking_metrics``)."""

SETTINGS: dict[str, float | None] = {"t_from": None, "band": 0.02, "rise_fraction": 0.9}
"""``[metrics]`` of a pulse-tracking run: the end of the first transient [s] (one pulse period
by default), the settling band and the share of the step that ends the rise time (fractions of
the step; ``metrics.pulse_metrics``)."""


class SelfTunerOptions(KindOptions):
    """The self-tuners of Secs. 5-7 with feedback linearisation (Eq. 33) and RLS (Eq. 29).

    Attributes
    ----------
    law : {"mv", "pp"}
        Minimum variance (Eqs. 38-40, the paper's) or pole placement (the comparison of Sec. 6).
    prior : {"motor_only", "gravity_known", "linear_known"} or list of 6 floats
        The initial estimate q0 of Eq. (25): the motor without the arm (chosen, the paper gives
        none), the two diagnostic priors of exp8 (``tracking.variant_priors``), or explicit
        [a1, a2, b1, b2, c1, c2].
    period, amplitude : float, optional
        The pulse reference of Sec. 6 [s, rad]; the parameter table's by default.
    omega_c, omega_m : float, optional
        The design poles [rad/s]: C(q) of Eq. (34) (MV) and A_m(q) (PP) as double poles at
        exp(-omega Delta); the parameter table's by default (a design choice of the run, so a
        spec of another paper can set it).
    estimate : list of {"a1", "a2", "b1", "b2", "c1", "c2"}
        The parameters of Eq. (28b) RLS estimates; the others stay at the prior (all six by
        default, the paper's; none: a fixed design from the prior).
    """

    kind: Literal["self_tuner"]
    law: Literal["mv", "pp"] = "mv"
    prior: (
        Literal["motor_only", "gravity_known", "linear_known"]
        | tuple[float, float, float, float, float, float]
    ) = "motor_only"
    period: PositiveFloat | None = None
    amplitude: PositiveFloat | None = None
    omega_c: PositiveFloat | None = None
    omega_m: PositiveFloat | None = None
    estimate: tuple[Parameter, ...] = ("a1", "a2", "b1", "b2", "c1", "c2")

    @model_validator(mode="after")
    def _once_each(self) -> SelfTunerOptions:
        if len(set(self.estimate)) != len(self.estimate):
            raise ValueError(f"estimate names a parameter twice: {list(self.estimate)}")
        return self


def tracking_metric_names(controller: SelfTunerOptions) -> tuple[str, ...]:
    """Return the per-run metrics of a self-tuner run (``tracking.tracking_metrics``)."""
    return tuple(TRACKING_UNITS)


def _self_tuner(options: SelfTunerOptions, ctx: RunContext) -> SelfTuner:
    from servo_cli.papers.mirsalim.analyses.tracking import self_tuner

    return self_tuner(options, ctx)


def _tracking_metrics(
    options: SelfTunerOptions, ctx: RunContext, tr: Trajectory
) -> dict[str, float]:
    from servo_cli.papers.mirsalim.analyses.tracking import tracking_metrics

    return tracking_metrics(options, ctx, tr)


SELF_TUNER = ControllerKind(
    options=SelfTunerOptions,
    build=_self_tuner,
    metrics=_tracking_metrics,
    metric_names=tracking_metric_names,
    settings=SETTINGS,
)
