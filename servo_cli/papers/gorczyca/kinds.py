"""Paper A's kinds as a spec writes them: the option models of its controllers and analyses.

Light on purpose (pydantic only): validating a spec imports this module and nothing numeric.
The functions behind the kinds are in ``loops`` (plants, controllers, per-run metrics),
``analyses`` and ``optimal_analyses``; the registry (``servo_cli.papers.gorczyca.PAPER``) ties
each kind to its functions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import BaseModel, Field, model_validator

from servo_cli.errors import SpecError
from servo_cli.options import KindOptions

if TYPE_CHECKING:
    from servo_cli.spec import RunSpec

PositiveFloat = Annotated[float, Field(gt=0)]
Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")]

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
"""The ``[metrics]`` settings of a set-point run and their defaults (``metrics.run_metrics``)."""


class _Model(KindOptions):
    """Every options model of this paper (frozen, no unknown keys, no NaN: ``KindOptions``)."""


# --- controllers ---------------------------------------------------------------------------------


class BangBangSpec(_Model):
    """Open-loop schedule +1 on [0, t1), -1 on [t1, T), 0 afterwards (Sec. 3.3, paper A)."""

    kind: Literal["bang_bang"]
    t1: PositiveFloat
    T: PositiveFloat

    def horizon(self) -> float:
        """The horizon T [s] of the schedule."""
        return self.T

    @model_validator(mode="after")
    def _order(self) -> BangBangSpec:
        if self.T <= self.t1:
            raise ValueError(f"T must exceed t1 (got t1 = {self.t1}, T = {self.T})")
        return self


def bang_bang_of(run: RunSpec) -> BangBangSpec:
    """Return a run's open-loop schedule; a run of another controller is refused (SpecError)."""
    if not isinstance(run.controller, BangBangSpec):
        raise SpecError(f"run {run.name!r} is no bang_bang run (kind {run.controller.kind!r})")
    return run.controller


class SwitchingCurveSpec(_Model):
    """The regulator of Eq. (14); with ``M`` the time-suboptimal variant of Sec. 3.1."""

    kind: Literal["switching_curve"]
    M: PositiveFloat | None = None
    decay: Literal["compound", "proportional"] = "compound"


def metric_names(controller: BaseModel) -> tuple[str, ...]:
    """Return the per-run metrics of a set-point run: all of them for a bang-bang schedule."""
    bang_bang = isinstance(controller, BangBangSpec)
    return tuple(m for m in METRIC_UNITS if bang_bang or m not in BANG_BANG_METRICS)


# --- analyses ------------------------------------------------------------------------------------


class TimeOptimalAnalysis(_Model):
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


class TimeOptimalInverse(_Model):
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
            raise ValueError(f"no linear model has t1 = {self.t1} s, T = {self.T} s: "
                             "need t1 < T < 2 t1")  # fmt: skip
        return self


class _Bracketed(_Model):
    bracket: tuple[float, float]

    @model_validator(mode="after")
    def _ordered(self) -> _Bracketed:
        lo, hi = self.bracket
        if not lo < hi:
            raise ValueError(f"bracket = [{lo}, {hi}] must have lo < hi")
        return self


class SwitchingTimeSearch(_Bracketed):
    """Search the switching time t1 of a bang-bang run that zeroes its angle error at T."""

    kind: Literal["switching_time_search"]
    run: str
    bracket: tuple[PositiveFloat, PositiveFloat] = (1.5, 1.75)

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [self.run]


Reading = Literal["at_T", "at_rest"]
"""Where a bang-bang run's relative angle error is read: the encoder angle at the horizon T, or
the angle once the motor has come to rest after the control is switched off (end of the run)."""


class Calibration(_Bracketed):
    """Recompute a calibrated rig constant: the value giving a run's angle error [%]."""

    kind: Literal["calibration"]
    param: Literal["dead_zone"]
    run: str
    target: float
    reading: Reading = "at_T"

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [self.run]


class Readings(_Bracketed):
    """Both readings of a bang-bang angle error (exp3): calibrate on one run, predict another.

    For each reading the rig constant ``param`` is calibrated so that run ``calibrate`` gives
    ``target`` [%]; run ``predict`` is then simulated on that rig (a prediction, not a fit).
    Calibration and prediction read the angle through one sensor: the true angle, and then each
    encoder of ``encoder_counts`` (counts per revolution) in turn. ``resolution`` is the last
    digit the paper prints [%]: an encoder can give the paper's value only if one of its levels
    rounds to it at that digit, as a decimal (``sensor_readings.prints_as``).
    """

    kind: Literal["readings"]
    param: Literal["dead_zone"]
    calibrate: str
    target: float
    predict: str
    paper_prediction: float
    resolution: PositiveFloat = 0.01
    encoder_counts: list[Annotated[int, Field(gt=0)]] = Field(default_factory=list)

    @model_validator(mode="after")
    def _distinct(self) -> Readings:
        if len(set(self.encoder_counts)) != len(self.encoder_counts):
            raise ValueError(f"encoder_counts = {self.encoder_counts}: each encoder once")
        return self

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [self.calibrate, self.predict]


class BrakingBound(_Model):
    """How far ``u = -1`` can lower the angle between two horizons of one bang-bang schedule.

    Runs ``earlier`` and ``later`` share the schedule up to the earlier horizon; from there the
    later one brakes on to its own horizon. ``paper_later`` is the paper's angle error of the
    later run [%], the value the bound is held against; ``paper_earlier`` the earlier run's, on
    which the rig is calibrated (its true angle at the earlier horizon is then
    x1f (1 + paper_earlier / 100) by construction).
    """

    kind: Literal["braking_bound"]
    earlier: str
    later: str
    paper_earlier: float
    paper_later: float

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [self.earlier, self.later]


class ModelError(_Model):
    """Errors eps = nominal-model simulation minus rig (Fig. 5 of paper A)."""

    kind: Literal["model_error"]
    pairs: list[tuple[str, str]]
    t_from: float = 0.0

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [n for pair in self.pairs for n in pair]


class SuboptimalBand(_Model):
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


class TimeOptimalOptions(_Model):
    """Options of ``time_optimal_mse`` (exp2)."""

    kind: Literal["time_optimal_mse"]
    sensitivities: list[str] = Field(default_factory=lambda: ["c", "a7+"])
    tol: Annotated[float, Field(gt=0, lt=1e-3)] = 1e-9


class QuadraticOptions(_Model):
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


# --- the metric names of the analyses (light: checked when a spec loads) -------------------------


def time_optimal_metrics(a: TimeOptimalAnalysis) -> tuple[str, ...]:
    """``NAME.t1``, ``NAME.T``, ``NAME.x2_peak``."""
    name = a.name or a.model
    return (f"{name}.t1", f"{name}.T", f"{name}.x2_peak")


def time_optimal_inverse_metrics(a: TimeOptimalInverse) -> tuple[str, ...]:
    """``NAME.{a, b, Ts, v_inf, residual}``."""
    return tuple(f"{a.name or 'inverse'}.{k}" for k in ("a", "b", "Ts", "v_inf", "residual"))


def suboptimal_band_metrics(a: SuboptimalBand) -> tuple[str, ...]:
    """``band.{M_rel, x2_curve, coast}`` and ``band.RUN.{x2_entry, u_cmd_final, u_final}``."""
    per_run = tuple(f"band.{r}.{k}" for r in a.runs for k in ("x2_entry", "u_cmd_final", "u_final"))
    return ("band.M_rel", "band.x2_curve", "band.coast", *per_run)


def search_metrics(a: SwitchingTimeSearch) -> tuple[str, ...]:
    """``search.RUN.{t1, t1_interpolated, rel_err_T}``."""
    return tuple(f"search.{a.run}.{k}" for k in ("t1", "t1_interpolated", "rel_err_T"))


def calibration_metrics(a: Calibration) -> tuple[str, ...]:
    """``calibration.PARAM`` (``.at_rest`` for that reading)."""
    return (f"calibration.{a.param}" + ("" if a.reading == "at_T" else f".{a.reading}"),)


READINGS: tuple[Reading, ...] = ("at_T", "at_rest")
"""Both readings of a bang-bang run's angle error, in the order the analyses report them."""


def readings_metrics(a: Readings) -> tuple[str, ...]:
    """``readings.READING.{PARAM, CALIBRATE_RUN, PREDICT_RUN}`` and
    ``readings.READING.CALIBRATE_RUN.OTHER_READING`` (true angle), and per encoder N
    ``encoder.N.{counts, step}``, ``encoder.N.{level, readable}.RUN`` for both runs,
    ``encoder.N.READING.{PARAM, PARAM.lo, PARAM.hi, CALIBRATE_RUN, PREDICT_RUN,
    PREDICT_RUN.lo, PREDICT_RUN.hi}``; with encoders, ``encoder.both_readable``,
    ``encoder.coarsest_both`` and ``encoder.READING.PREDICT_RUN.{lowest, highest}``."""
    true = tuple(f"readings.{r}.{k}" for r in READINGS for k in (a.param, a.calibrate, a.predict))
    crossed = zip(READINGS, READINGS[::-1], strict=True)
    true += tuple(f"readings.{r}.{a.calibrate}.{o}" for r, o in crossed)
    per_encoder = tuple(
        f"encoder.{n}.{k}"
        for n in a.encoder_counts
        for k in (
            "counts", "step",
            *(f"{what}.{run}" for what in ("level", "readable") for run in a.runs_named()),
            *(f"{r}.{name}" for r in READINGS
              for name in (a.param, f"{a.param}.lo", f"{a.param}.hi", a.calibrate, a.predict,
                           f"{a.predict}.lo", f"{a.predict}.hi")),
        )
    )  # fmt: skip
    summary = ("encoder.both_readable", "encoder.coarsest_both",
               *(f"encoder.{r}.{a.predict}.{end}" for r in READINGS
                 for end in ("lowest", "highest")))  # fmt: skip
    return true + per_encoder + (summary if a.encoder_counts else ())


def braking_metrics(a: BrakingBound) -> tuple[str, ...]:
    """``braking.{tau, g_0m, decel, drop, drop_closed_form, drop_pct, needed, needed_pct,
    t_stop}`` and ``braking.x2_true.{EARLIER, LATER}``."""
    names = ("tau", "g_0m", "decel", "drop", "drop_closed_form", "drop_pct", "needed",
             "needed_pct", "t_stop", f"x2_true.{a.earlier}", f"x2_true.{a.later}")  # fmt: skip
    return tuple(f"braking.{n}" for n in names)


def no_metrics(a: BaseModel) -> tuple[str, ...]:
    """An analysis that returns tables only."""
    return ()


def time_optimal_mse_metrics(a: TimeOptimalOptions) -> tuple[str, ...]:
    """The structural solver's metrics for both models, the quadrature, the sensitivities."""
    return ("nonlinear.*", "linear.*", "quadrature.t1", "quadrature.T", "closed_form.t1",
            "closed_form.T", *(f"sensitivity.{p}.*" for p in a.sensitivities))  # fmt: skip


def quadratic_metrics(a: QuadraticOptions) -> tuple[str, ...]:
    """LQ, optimal and rig costs, their ratios, the readings' extremes, the residuals."""
    rig = tuple(f"{run}.{k}" for run in ("rig_lq", "rig_opt") for k in ("S", "S_cmd", "z1_end"))
    rig += ("rig_ratio", "rig_ratio_cmd")
    volts = ["S_lq", "S_opt", "ratio"]
    volts += [f"{k}_vs_paper" for k in volts] if a.paper else []
    names = ("lq.K1", "lq.K2", "lq.S", "lq.remainder", "opt.S", "opt.remainder", "opt.s.residual.*",
             "ratio", "max_ratio", *(f"volts_no_half.{k}" for k in volts),
             *(rig if a.rig else ()))  # fmt: skip
    return tuple(f"{a.name}.{n}" for n in names) if a.name else names
