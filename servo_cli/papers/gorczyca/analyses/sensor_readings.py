"""exp3's sensor question (paper A, Sec. 3.3): which sensor readings the paper's values can be.

``readings``: the dead zone calibrated and the other run predicted on one sensor at a time (the
true angle and encoders of several resolutions), with each encoder's quantisation step, and
whether the paper's printed values are readable levels of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from servo_cli.kinds.context import AnalysisContext, Output
from servo_cli.papers.gorczyca.analyses.rig import calibrate_all, rel_errors, with_rig
from servo_cli.papers.gorczyca.kinds.rig import READINGS, Calibration, Reading, Readings
from servo_cli.sim.resolve import build_rig
from servo_cli.spec.placeholders import as_decimal, round_decimal
from servo_cli.spec.schema import ExperimentSpec, RunSpec


def reading_cell(x1f: float, step: float, value: float) -> tuple[float, float]:
    """Return the encoder level nearest ``value`` and the level above it [%].

    An encoder of increment ``step`` [rad] reads the angle as ``floor(x1 / step) step``
    (``servo_cli.sim.effects.quantise``), so the relative error it reads takes only the levels
    ``100 (k step - x1f) / x1f`` (steps of ``100 step / x1f`` %), and level k is read for every
    true error in [level k, level k + 1). ``step = 0``, the true angle, reads every value:
    ``(value, value)``.
    """
    if step == 0.0:
        return value, value
    k = round(x1f * (1.0 + value / 100.0) / step)
    return 100.0 * (k * step - x1f) / x1f, 100.0 * ((k + 1) * step - x1f) / x1f


def prints_as(level: float, paper: float, resolution: float) -> bool:
    """Whether a sensor's ``level`` [%] prints as the paper's ``paper`` [%].

    The paper prints to ``resolution`` (its last digit, a power of ten), so a reading prints as
    ``paper`` if, taken as the decimal it stands for (``as_decimal``: float arithmetic puts
    8000 counts' level -1.315 % at -1.3149999999999977), it rounds to ``paper`` at that digit,
    half-even (``round_decimal``): -1.315 rounds to -1.32 (half-up too), not to -1.31.
    """
    places = -as_decimal(resolution).adjusted()
    return round_decimal(as_decimal(level), places) == as_decimal(paper)


def readings(a: Readings, ctx: AnalysisContext) -> Output:
    """Both readings of a bang-bang angle error, each on one sensor: calibrate, then predict.

    For each reading (``kinds.Reading``) and each sensor, the true angle and then every encoder
    of ``a.encoder_counts``, the rig constant is calibrated on run ``a.calibrate`` through that
    sensor and run ``a.predict`` is predicted through the same sensor. An encoder of increment
    q reads only the levels of ``reading_cell``, so the calibration aims at the level nearest
    ``a.target``: every constant whose true error falls in that level's cell gives the same
    reading; the constant reported is the one putting the true error at the cell's centre, with
    the interval of constants that read the level (``calibrate_all`` at the cell's two edges).
    Both runs are then simulated on the full rig with that encoder (``rel_errors``): the
    calibrated run reads its level, the other run's reading is the prediction, and its readings
    over the whole interval are its range. A paper value is readable on an encoder if its level
    nearest the value prints as it, rounded as a decimal to ``a.resolution`` (``prints_as``).

    Metrics: on the true angle ``readings.READING.PARAM`` and ``readings.READING.RUN`` [%] (the
    spec's calibrated constant is the true angle's reading A), and
    ``readings.READING.CALIBRATE.OTHER``, the calibrated run's other reading on that reading's
    rig (reading A's rig at rest: exp4's time-optimal run); per encoder N
    ``encoder.N.counts``, ``encoder.N.step`` (the quantisation step [%]), ``encoder.N.level.RUN``
    and ``encoder.N.readable.RUN`` (the level nearest the paper's value of RUN, 1 if it prints
    as that value), ``encoder.N.READING.PARAM`` with ``.lo`` and ``.hi``, ``encoder.N.READING.RUN``
    for both runs and ``.lo`` / ``.hi`` for the predicted one; over the encoders
    ``encoder.both_readable`` (how many read both paper values), ``encoder.coarsest_both``
    (the fewest counts that do, NaN if none) and ``encoder.READING.PREDICT.{lowest, highest}``
    (the range of every encoder's predictions). Table ``readings``: one row per sensor,
    reading and run, the true angle as encoder 0 with step 0.
    """
    spec = ctx.spec
    x1f = spec.param("x1f")
    sensors = [0, *a.encoder_counts]
    steps = {n: float(build_rig(with_rig(spec, encoder_counts=n)).encoder_step) for n in sensors}
    cases = [(n, reading) for n in sensors for reading in READINGS]
    constants = _constants(
        a, spec, cases, {n: reading_cell(x1f, steps[n], a.target) for n in sensors}
    )
    # on the true angle also the calibrated run's other reading, on each reading's rig
    other: dict[Reading, Reading] = {"at_T": "at_rest", "at_rest": "at_T"}
    errors = rel_errors(_variants(a, spec, cases, constants, other))
    metrics: dict[str, float] = {
        f"readings.{r}.{a.calibrate}.{other[r]}": value
        for r, value in zip(READINGS, errors[4 * len(cases) :], strict=True)
    }
    rows = []
    papers = {a.calibrate: a.target, a.predict: a.paper_prediction}
    for i, (n, reading) in enumerate(cases):
        centre, *edges = constants[(n, reading)]
        calibrated, predicted, *ends = errors[4 * i : 4 * i + 4]
        levels = {run: reading_cell(x1f, steps[n], p)[0] for run, p in papers.items()}
        case = _CaseNumbers(
            n=n,
            reading=reading,
            step=100.0 * steps[n] / x1f,
            constant=(centre, min(edges), max(edges)),
            calibrated=calibrated,
            predicted=(predicted, min(predicted, *ends), max(predicted, *ends)),
            levels=levels,
            readable={
                run: float(prints_as(levels[run], p, a.resolution)) for run, p in papers.items()
            },
        )
        rows += _rows(a, case, papers)
        metrics |= _case_metrics(a, case)
    if a.encoder_counts:
        metrics |= _over_the_encoders(a, metrics, papers)
    return Output(metrics=metrics, tables={"readings": pd.DataFrame(rows)})


Case = tuple[int, Reading]
"""A sensor (its encoder counts, 0 the true angle) and a reading."""


@dataclass(frozen=True)
class _CaseNumbers:
    """One sensor's reading, calibrated and predicted (``readings``): its numbers [%]."""

    n: int
    reading: Reading
    step: float
    constant: tuple[float, float, float]  # calibrated at the cell's centre, lowest, highest
    calibrated: float
    predicted: tuple[float, float, float]  # at the centre's constant, lowest, highest
    levels: dict[str, float]
    readable: dict[str, float]


def _constants(
    a: Readings, spec: ExperimentSpec, cases: list[Case], cells: dict[int, tuple[float, float]]
) -> dict[Case, list[float]]:
    """Per case the rig constant putting the true error at its cell's centre, lower, upper edge.

    One calibration per distinct (reading, target): encoders share levels, the true angle's
    three targets are one.
    """
    targets = [(0.5 * (cells[n][0] + cells[n][1]), cells[n][0], cells[n][1]) for n, _ in cases]
    distinct = list(
        dict.fromkeys(
            (reading, t) for (_, reading), three in zip(cases, targets, strict=True) for t in three
        )
    )
    calibs = [
        Calibration(
            kind="calibration",
            param=a.param,
            run=a.calibrate,
            target=target,
            bracket=a.bracket,
            reading=reading,
        )
        for reading, target in distinct
    ]
    fitted = dict(zip(distinct, calibrate_all(spec, spec.run(a.calibrate), calibs), strict=True))
    return {
        case: [fitted[(case[1], t)] for t in three]
        for case, three in zip(cases, targets, strict=True)
    }


def _variants(
    a: Readings,
    spec: ExperimentSpec,
    cases: list[Case],
    constants: dict[Case, list[float]],
    other: dict[Reading, Reading],
) -> list[tuple[ExperimentSpec, RunSpec, Reading]]:
    """The runs on the full rig: four per case, then the calibrated run's ``other`` readings.

    Per case the calibrated run at the centre's constant and the predicted run at the centre's
    and both edges' constants; then, on the true angle, the calibrated run's other reading.
    """
    variants = []
    for n, reading in cases:
        centre, *edges = constants[(n, reading)]
        on = [with_rig(spec, **{a.param: v, "encoder_counts": n}) for v in (centre, *edges)]
        variants += [
            (on[0], spec.run(a.calibrate), reading),
            *((s, spec.run(a.predict), reading) for s in on),
        ]
    variants += [
        (
            with_rig(spec, **{a.param: constants[(0, r)][0], "encoder_counts": 0}),
            spec.run(a.calibrate),
            other[r],
        )
        for r in READINGS
    ]
    return variants


def _rows(a: Readings, c: _CaseNumbers, papers: dict[str, float]) -> list[dict[str, str | float]]:
    """The table's two rows of a case: the calibrated run and the predicted one."""
    spread = {a.calibrate: (c.calibrated, c.calibrated), a.predict: c.predicted[1:]}
    return [
        {
            "encoder [counts/rev]": c.n,
            "step [%]": c.step,
            "reading": c.reading,
            "run": run,
            "role": role,
            "paper [%]": papers[run],
            "nearest level [%]": c.levels[run],
            "readable": c.readable[run],
            f"rig.{a.param}": c.constant[0],
            f"rig.{a.param} lo": c.constant[1],
            f"rig.{a.param} hi": c.constant[2],
            "simulated [%]": value,
            "simulated lo [%]": spread[run][0],
            "simulated hi [%]": spread[run][1],
            "deviation [%]": value - papers[run],
        }
        for run, value, role in (
            (a.calibrate, c.calibrated, "calibrated"),
            (a.predict, c.predicted[0], "predicted"),
        )
    ]


def _case_metrics(a: Readings, c: _CaseNumbers) -> dict[str, float]:
    """A case's metrics: ``readings.*`` on the true angle, ``encoder.N.*`` on an encoder."""
    if c.n == 0:
        return {
            f"readings.{c.reading}.{a.param}": c.constant[0],
            f"readings.{c.reading}.{a.calibrate}": c.calibrated,
            f"readings.{c.reading}.{a.predict}": c.predicted[0],
        }
    head = f"encoder.{c.n}"
    metrics = {f"{head}.counts": float(c.n), f"{head}.step": c.step}
    for run in c.levels:
        metrics[f"{head}.level.{run}"] = c.levels[run]
        metrics[f"{head}.readable.{run}"] = c.readable[run]
    return metrics | {
        f"{head}.{c.reading}.{a.param}": c.constant[0],
        f"{head}.{c.reading}.{a.param}.lo": c.constant[1],
        f"{head}.{c.reading}.{a.param}.hi": c.constant[2],
        f"{head}.{c.reading}.{a.calibrate}": c.calibrated,
        f"{head}.{c.reading}.{a.predict}": c.predicted[0],
        f"{head}.{c.reading}.{a.predict}.lo": c.predicted[1],
        f"{head}.{c.reading}.{a.predict}.hi": c.predicted[2],
    }


def _over_the_encoders(
    a: Readings, metrics: dict[str, float], papers: dict[str, float]
) -> dict[str, float]:
    """How many encoders read both paper values, the coarsest that does, the predictions' range."""
    both = [
        n for n in a.encoder_counts if all(metrics[f"encoder.{n}.readable.{run}"] for run in papers)
    ]
    out = {
        "encoder.both_readable": float(len(both)),
        "encoder.coarsest_both": float(min(both)) if both else math.nan,
    }
    for reading in READINGS:
        key = f"{reading}.{a.predict}"
        out[f"encoder.{key}.lowest"] = min(
            metrics[f"encoder.{n}.{key}.lo"] for n in a.encoder_counts
        )
        out[f"encoder.{key}.highest"] = max(
            metrics[f"encoder.{n}.{key}.hi"] for n in a.encoder_counts
        )
    return out
