"""Paper A's analyses on the rig of Sec. 3.3 (exp3, exp4): the switching-time search, the
calibration of the dead zone, both readings of the angle errors, the braking bound."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, model_validator

from servo_cli.kinds.kind import AnalysisKind
from servo_cli.kinds.options import KindOptions, PositiveFloat

if TYPE_CHECKING:
    from servo_cli.kinds.context import AnalysisContext, Output

ROOT_POINTS = 33
"""Grid values per round of a calibration's root search (``analyses.rig.batched_roots``)."""


class _Bracketed(KindOptions):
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

    def simulated_lanes(self, ts: float) -> int:
        """Every sample k ts in ``bracket`` is a switching time simulated (one batch)."""
        lo, hi = (min(b / ts, 1e18) for b in self.bracket)  # 1e308 / ts: no count, too many
        return max(math.floor(hi) - math.ceil(lo) + 1, 0)


def search_metrics(a: SwitchingTimeSearch) -> tuple[str, ...]:
    """``search.RUN.{t1, t1_interpolated, rel_err_T}``."""
    return tuple(f"search.{a.run}.{k}" for k in ("t1", "t1_interpolated", "rel_err_T"))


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

    def simulated_lanes(self, ts: float) -> int:
        """One round of the root search (``ROOT_POINTS`` values) at a time."""
        return ROOT_POINTS


def calibration_metrics(a: Calibration) -> tuple[str, ...]:
    """``calibration.PARAM`` (``.at_rest`` for that reading)."""
    return (f"calibration.{a.param}" + ("" if a.reading == "at_T" else f".{a.reading}"),)


READINGS: tuple[Reading, ...] = ("at_T", "at_rest")
"""Both readings of a bang-bang run's angle error, in the order the analyses report them."""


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

    def simulated_lanes(self, ts: float) -> int:
        """At most: a round of ``ROOT_POINTS`` per calibration, two readings x three targets per
        sensor (the true angle and each encoder; ``analyses.sensors.readings``)."""
        return ROOT_POINTS * 2 * 3 * (1 + len(self.encoder_counts))

    @model_validator(mode="after")
    def _distinct(self) -> Readings:
        if len(set(self.encoder_counts)) != len(self.encoder_counts):
            raise ValueError(f"encoder_counts = {self.encoder_counts}: each encoder once")
        return self

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [self.calibrate, self.predict]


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
            "counts",
            "step",
            *(f"{what}.{run}" for what in ("level", "readable") for run in a.runs_named()),
            *(
                f"{r}.{name}"
                for r in READINGS
                for name in (
                    a.param,
                    f"{a.param}.lo",
                    f"{a.param}.hi",
                    a.calibrate,
                    a.predict,
                    f"{a.predict}.lo",
                    f"{a.predict}.hi",
                )
            ),
        )
    )
    summary = (
        "encoder.both_readable",
        "encoder.coarsest_both",
        *(f"encoder.{r}.{a.predict}.{end}" for r in READINGS for end in ("lowest", "highest")),
    )
    return true + per_encoder + (summary if a.encoder_counts else ())


class BrakingBound(KindOptions):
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


def braking_metrics(a: BrakingBound) -> tuple[str, ...]:
    """``braking.{tau, g_0m, decel, drop, drop_closed_form, drop_pct, needed, needed_pct,
    t_stop}`` and ``braking.x2_true.{EARLIER, LATER}``."""
    names = (
        "tau",
        "g_0m",
        "decel",
        "drop",
        "drop_closed_form",
        "drop_pct",
        "needed",
        "needed_pct",
        "t_stop",
        f"x2_true.{a.earlier}",
        f"x2_true.{a.later}",
    )
    return tuple(f"braking.{n}" for n in names)


def _switching_time_search(options: SwitchingTimeSearch, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.rig import switching_time_search

    return switching_time_search(options, ctx)


def _calibration(options: Calibration, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.rig import calibration

    return calibration(options, ctx)


def _readings(options: Readings, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.sensor_readings import readings

    return readings(options, ctx)


def _braking_bound(options: BrakingBound, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.gorczyca.analyses.rig import braking_bound

    return braking_bound(options, ctx)


SWITCHING_TIME_SEARCH = AnalysisKind(
    options=SwitchingTimeSearch, analyse=_switching_time_search, metric_names=search_metrics
)
CALIBRATION = AnalysisKind(
    options=Calibration, analyse=_calibration, metric_names=calibration_metrics
)
READINGS_KIND = AnalysisKind(options=Readings, analyse=_readings, metric_names=readings_metrics)
BRAKING_BOUND = AnalysisKind(
    options=BrakingBound, analyse=_braking_bound, metric_names=braking_metrics
)
