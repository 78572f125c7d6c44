"""From a validated spec to results: the only place where names in a spec become objects.

``run(spec)`` simulates every run, computes the metrics and analyses and compares them with the
paper; it does no I/O (``servo_cli.report`` writes the files).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from servo_cli import plugins
from servo_cli.controllers import Controller, OpenLoopBangBang, SwitchingCurveRegulator
from servo_cli.defaults import MAX_SAMPLES
from servo_cli.effects import Rig
from servo_cli.errors import SolverError, SpecError
from servo_cli.metrics import compare, run_metrics
from servo_cli.params import A_MINUS, A_PLUS, linear_coefficients
from servo_cli.plants import LinearServo, NonlinearServo, Plant
from servo_cli.simulate import Trajectory, simulate
from servo_cli.spec import (
    BangBangSpec,
    Calibration,
    ExperimentSpec,
    ModelError,
    PluginAnalysis,
    Reading,
    Readings,
    RunSpec,
    SwitchingTimeSearch,
    TimeOptimalAnalysis,
)
from servo_cli.timeoptimal import BangBang, linear_time_optimal, nonlinear_time_optimal


@dataclass
class Result:
    """Everything an experiment produced, ready for ``servo_cli.report``.

    Attributes
    ----------
    spec : ExperimentSpec
        The resolved spec.
    trajectories : dict of str to Trajectory
        One single-run trajectory per run name.
    metrics : dict of str to float
        ``run.metric`` and ``analysis.metric`` values.
    comparison : pandas.DataFrame
        Paper versus reproduced (``servo_cli.metrics.COMPARISON_COLUMNS``).
    tables : dict of str to pandas.DataFrame
        Further tables written as CSV (e.g. ``errors`` for Fig. 5).
    """

    spec: ExperimentSpec
    trajectories: dict[str, Trajectory] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    comparison: pd.DataFrame | None = None
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)

    def trajectory_frame(self) -> pd.DataFrame:
        """Return all runs' trajectories in one long-format table."""
        u_unit = "-" if self.spec.paper == "A" else "V"
        frames = [tr.to_frame([name], u_unit) for name, tr in self.trajectories.items()]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def linear_model(spec: ExperimentSpec) -> LinearServo:
    """Return the linear model (Eqs. 2-3, paper A) with the spec's parameters."""
    a, b = linear_coefficients(
        spec.param("Ts"), spec.param("n"), spec.param("Ks"), spec.param("vmax")
    )
    return LinearServo(a=a, b=b)


def nonlinear_model(spec: ExperimentSpec) -> NonlinearServo:
    """Return the nonlinear model (Eqs. 15-16, corrected Table 1) with the spec's parameters.

    a7+ comes from the parameter table (``a7p``) so that a spec can vary the corrected
    coefficient; the rest of Table 1 is ``A_MINUS`` and ``A_PLUS``.
    """
    a_plus = (*A_PLUS[:6], spec.param("a7p"), *A_PLUS[7:])
    return NonlinearServo(
        c=spec.param("c"), alpha=spec.param("alpha"), a_minus=A_MINUS, a_plus=a_plus
    )


def build_rig(spec: ExperimentSpec, run: RunSpec | None = None) -> Rig:
    """Return the rig effects of the spec's ``[rig]`` section, with a run's own overrides."""
    r = spec.rig.model_copy(update=run.rig) if run is not None else spec.rig
    step = 2.0 * math.pi / r.encoder_counts if r.encoder_counts else 0.0
    return Rig(
        u_bound=r.u_bound,
        dead_zone=r.dead_zone,
        encoder_step=step,
        tach_noise_std=r.tach_noise * r.tach_full_scale,
        angle_noise_std=r.angle_noise,
    )


def build_plant(spec: ExperimentSpec, run: RunSpec) -> tuple[Plant, Rig]:
    """Return the plant and the effects of one run: the rig, or a nominal model with ideal I/O."""
    if run.plant == "linear":
        return linear_model(spec), Rig(u_bound=spec.rig.u_bound)
    plant = nonlinear_model(spec)
    return plant, build_rig(spec, run) if run.plant == "rig" else Rig(u_bound=spec.rig.u_bound)


def build_controller(spec: ExperimentSpec, run: RunSpec) -> Controller:
    """Return the controller of one run."""
    c = run.controller
    if isinstance(c, BangBangSpec):
        return OpenLoopBangBang(t1=c.t1, T=c.T)
    lin = linear_model(spec)
    return SwitchingCurveRegulator(
        a=lin.a, b=lin.b, x1f=spec.param("x1f"), x2f=spec.param("x2f"), M=c.M, decay=c.decay
    )


def seeds(spec: ExperimentSpec) -> list[np.random.Generator]:
    """Return one generator per run, spawned from the spec's seed in run order."""
    children = np.random.SeedSequence(spec.seed).spawn(len(spec.runs))
    return [np.random.default_rng(s) for s in children]


def simulate_run(spec: ExperimentSpec, run: RunSpec, rng: np.random.Generator) -> Trajectory:
    """Simulate one run of the spec."""
    plant, rig = build_plant(spec, run)
    return simulate(
        plant,
        build_controller(spec, run),
        rig,
        np.asarray(run.x0),
        spec.ts,
        run.t_final or spec.t_final,
        [rng],
        spec.substeps,
    )


def metrics_of(spec: ExperimentSpec, run: RunSpec, tr: Trajectory) -> dict[str, float]:
    """Return the per-run metrics (``servo_cli.metrics.run_metrics``) of one trajectory."""
    m = spec.metrics
    T = run.controller.T if isinstance(run.controller, BangBangSpec) else None
    return run_metrics(
        tr.t, tr.y[0], tr.u[0], spec.param("x1f"), spec.param("x2f"),
        m.u_off, m.band_x1, m.band_x2, T,
    )  # fmt: skip


def time_optimal(spec: ExperimentSpec, model: str) -> BangBang:
    """Return the time-optimal rest-to-rest solution of the linear or nonlinear model."""
    x1f = spec.param("x1f")
    if model == "linear":
        lin = linear_model(spec)
        return linear_time_optimal(lin.a, lin.b, x1f)
    nl = nonlinear_model(spec)

    def accel(x2: float, u: float) -> float:
        return float(nl.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    try:
        return nonlinear_time_optimal(accel, x1f)
    except ValueError as exc:
        raise SolverError(f"nonlinear time-optimal quadrature found no solution: {exc}") from None


def rel_err(
    spec: ExperimentSpec, run: RunSpec, t1s: np.ndarray, reading: Reading = "at_T"
) -> np.ndarray:
    """Simulate the bang-bang ``run`` once per switching time in ``t1s`` (one batch).

    Returns the relative angle error [%] of each variant (``servo_cli.metrics``): at the horizon
    T (``reading = "at_T"``, metric ``rel_err_T``) or at the end of the run, once the motor has
    come to rest (``"at_rest"``, metric ``rel_err_rest``).
    """
    plant, rig = build_plant(spec, run)
    T = run.controller.T
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(spec.seed).spawn(len(t1s))]
    tr = simulate(plant, OpenLoopBangBang(t1=np.asarray(t1s), T=T), rig, np.asarray(run.x0),
                  spec.ts, run.t_final or spec.t_final, rngs, spec.substeps)  # fmt: skip
    k = round(T / spec.ts) if reading == "at_T" else -1
    x1f = spec.param("x1f")
    return 100.0 * (tr.y[:, k, 0] - x1f) / x1f


def analyse(spec: ExperimentSpec, result: Result) -> None:
    """Run the spec's analyses, adding their metrics and tables to ``result``."""
    runs = {r.name: r for r in spec.runs}
    for a in spec.analyses:
        if isinstance(a, TimeOptimalAnalysis):
            variant = spec.model_copy(update={"params": spec.params | a.params})
            sol = time_optimal(variant, a.model)
            name = a.name or a.model
            result.metrics |= {f"{name}.t1": sol.t1, f"{name}.T": sol.T,
                               f"{name}.x2_peak": sol.x2_peak}  # fmt: skip
        elif isinstance(a, SwitchingTimeSearch):
            result.metrics |= switching_time_search(spec, runs[a.run], a.bracket)
        elif isinstance(a, Calibration):
            suffix = "" if a.reading == "at_T" else f".{a.reading}"
            result.metrics[f"calibration.{a.param}{suffix}"] = calibrate(spec, runs[a.run], a)
        elif isinstance(a, Readings):
            metrics, table = readings(spec, a)
            result.metrics |= metrics
            result.tables["readings"] = table
        elif isinstance(a, ModelError):
            result.tables["errors"] = model_errors(result, a)
        elif isinstance(a, PluginAnalysis):
            plugins.analysis_function(a.kind)(spec, a.validated_options(), result)


def switching_time_search(
    spec: ExperimentSpec, run: RunSpec, bracket: tuple[float, float]
) -> dict[str, float]:
    """Find the switching time that zeroes the rig's angle error at T (after Sec. 3.3).

    The rig switches at a sample, so t1 lives on the grid k ts: every grid value in
    ``bracket`` is simulated (true angle, no sensor effects, so the error varies smoothly
    with t1) and the one with the smallest |error| is returned, with the zero of the error
    interpolated between grid values (the t1 a faster sampler would use) and the measured
    error at the grid t1.
    """
    grid = np.arange(math.ceil(bracket[0] / spec.ts), math.floor(bracket[1] / spec.ts) + 1)
    t1s = grid * spec.ts
    errs = rel_err(replace_encoder(spec), run, t1s)
    sign_change = np.flatnonzero(np.sign(errs[:-1]) != np.sign(errs[1:]))
    if sign_change.size == 0:
        raise SolverError(
            f"switching-time search on run {run.name!r}: the error at T does not change sign "
            f"for t1 in [{t1s[0]:.2f}, {t1s[-1]:.2f}] s (from {errs[0]:.3g} % to {errs[-1]:.3g} %)"
        )
    j = sign_change[0]
    t1_zero = t1s[j] - errs[j] * (t1s[j + 1] - t1s[j]) / (errs[j + 1] - errs[j])
    best = float(t1s[np.argmin(np.abs(errs))])
    return {
        f"search.{run.name}.t1": best,
        f"search.{run.name}.t1_interpolated": float(t1_zero),
        f"search.{run.name}.rel_err_T": float(rel_err(spec, run, np.array([best]))[0]),
    }


def calibrate(spec: ExperimentSpec, run: RunSpec, a: Calibration) -> float:
    """Return the value of rig constant ``a.param`` giving the run's error ``a.target`` [%].

    The root is found on the true angle (no encoder, no noise), where the error is a smooth
    function of the constant; the encoder then reads it to within one increment. Every round
    simulates a grid of candidate values in one batch (``batched_root``).
    """
    exact = replace_encoder(spec)
    plant, rig = build_plant(exact, run)
    c = run.controller
    k = round(c.T / spec.ts) if a.reading == "at_T" else -1
    x1f = spec.param("x1f")

    def miss(values: np.ndarray) -> np.ndarray:
        rigs = dataclasses.replace(rig, **{a.param: values})
        rngs = [np.random.default_rng(0) for _ in values]  # no noise: only the shape is used
        tr = simulate(plant, OpenLoopBangBang(t1=c.t1, T=c.T), rigs, np.asarray(run.x0),
                      spec.ts, run.t_final or spec.t_final, rngs, spec.substeps)  # fmt: skip
        return 100.0 * (tr.x[:, k, 0] - x1f) / x1f - a.target

    return batched_root(miss, a.bracket, f"calibration of rig.{a.param} on run {run.name!r}")


def batched_root(
    f: Callable[[np.ndarray], np.ndarray],
    bracket: tuple[float, float],
    what: str,
    points: int = 33,
    rounds: int = 3,
) -> float:
    """Return the first zero of ``f`` in ``bracket``, evaluating ``points`` values per call.

    Each round narrows the bracket to the first sign change on a uniform grid (by a factor
    ``points - 1``); the zero is then interpolated linearly in the last bracket (3 rounds of 33:
    a bracket 3e-5 of the first, where the function is linear to far below the encoder's
    resolution).

    Raises
    ------
    SolverError
        ``f`` is not finite or does not change sign on the grid.
    """
    lo, hi = bracket
    for round_ in range(rounds):
        xs = np.linspace(lo, hi, points)
        fs = f(xs)
        change = np.flatnonzero(np.sign(fs[:-1]) != np.sign(fs[1:]))
        if not np.isfinite(fs).all() or change.size == 0:
            where = f"[{bracket[0]}, {bracket[1]}]" if round_ == 0 else f"[{lo:.6g}, {hi:.6g}]"
            raise SolverError(
                f"{what}: no sign change on {where} (values {fs[0]:.4g} to {fs[-1]:.4g})"
            )
        j = int(change[0])
        lo, hi, f_lo, f_hi = xs[j], xs[j + 1], fs[j], fs[j + 1]
    return float(lo - f_lo * (hi - lo) / (f_hi - f_lo))


def with_rig(spec: ExperimentSpec, **changes: float) -> ExperimentSpec:
    """Return the spec with some ``[rig]`` constants changed."""
    return spec.model_copy(update={"rig": spec.rig.model_copy(update=changes)})


def readings(spec: ExperimentSpec, a: Readings) -> tuple[dict[str, float], pd.DataFrame]:
    """Both readings of a bang-bang angle error: calibrate on one run, predict another (exp3).

    For each reading (``servo_cli.spec.Reading``) the rig constant is calibrated on run
    ``a.calibrate`` alone (``calibrate``), then both runs are simulated on the full rig
    (encoder, noise, the spec's seed) with that constant: the calibrated run hits the target to
    within an encoder increment by construction, the other run is a prediction.

    Returns
    -------
    metrics : dict
        ``readings.READING.param`` (the calibrated constant) and ``readings.READING.RUN`` (the
        run's error in that reading [%]) for both runs and readings.
    table : pandas.DataFrame
        One row per reading and run: the constant, the paper's value, the simulated value.
    """
    runs = {r.name: r for r in spec.runs}
    metrics: dict[str, float] = {}
    rows = []
    for reading in ("at_T", "at_rest"):
        calib = Calibration(kind="calibration", param=a.param, run=a.calibrate, target=a.target,
                            bracket=a.bracket, reading=reading)  # fmt: skip
        value = calibrate(spec, runs[a.calibrate], calib)
        rig = with_rig(spec, **{a.param: value})
        metrics[f"readings.{reading}.{a.param}"] = value
        for name, paper, role in ((a.calibrate, a.target, "calibrated"),
                                  (a.predict, a.paper_prediction, "predicted")):  # fmt: skip
            run_spec = runs[name]
            error = float(rel_err(rig, run_spec, np.array([run_spec.controller.t1]), reading)[0])
            metrics[f"readings.{reading}.{name}"] = error
            rows.append({"reading": reading, f"rig.{a.param}": value, "run": name, "role": role,
                         "paper [%]": paper, "simulated [%]": error,
                         "deviation [%]": error - paper})  # fmt: skip
    return metrics, pd.DataFrame(rows)


def replace_encoder(spec: ExperimentSpec) -> ExperimentSpec:
    """Return the spec with an ideal encoder and no tachogenerator noise (smooth metrics)."""
    return spec.model_copy(
        update={"rig": spec.rig.model_copy(update={"encoder_counts": 0, "tach_noise": 0.0})}
    )


def model_errors(result: Result, a: ModelError) -> pd.DataFrame:
    """Return eps1, eps2 = nominal simulation minus rig for each pair (Fig. 5, paper A)."""
    frames = []
    for nominal, rig in a.pairs:
        tn, tr = result.trajectories[nominal], result.trajectories[rig]
        keep = tn.t >= a.t_from - 1e-9
        frames.append(
            pd.DataFrame(
                {
                    "pair": f"{nominal} - {rig}",
                    "t [s]": tn.t[keep],
                    "eps1 [rad]": (tn.y[0, :, 0] - tr.y[0, :, 0])[keep],
                    "eps2 [rad/s]": (tn.y[0, :, 1] - tr.y[0, :, 1])[keep],
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


def check_size(spec: ExperimentSpec, max_samples: int = MAX_SAMPLES) -> None:
    """Refuse, before anything is allocated, a spec whose trajectories would not fit.

    Raises
    ------
    SpecError
        Some run (or, for a spec without runs, ``t_final``) needs more than ``max_samples``
        samples; the message gives the estimate in samples and bytes.
    """
    lengths = [r.t_final or spec.t_final for r in spec.runs] or [spec.t_final]
    samples = [math.floor(t / spec.ts) + 1 for t in lengths]
    if max(samples) > max_samples:
        # x, y (2 each), u_cmd and u, float64, per sample and run; the CSV is about twice that
        bytes_ = 6 * 8 * sum(samples)
        raise SpecError(
            f"{spec.id}: t_final / ts = {max(samples):.3g} samples per trajectory x "
            f"{len(samples)} run(s), about {bytes_ / 2**30:.3g} GiB of arrays: over the limit of "
            f"{max_samples:.3g} samples (--max-samples)"
        )


def run(spec: ExperimentSpec, max_samples: int = MAX_SAMPLES) -> Result:
    """Execute an experiment: simulate its runs, compute metrics and analyses, compare.

    The spec's size is checked first (``check_size``).
    """
    check_size(spec, max_samples)
    result = Result(spec=spec)
    for run_spec, rng in zip(spec.runs, seeds(spec), strict=True):
        tr = simulate_run(spec, run_spec, rng)
        bad = ~np.isfinite(tr.x[0]).all(axis=1)
        if bad.any():  # a diverged simulation is never a result: no metric, no figure
            raise SolverError(
                f"{spec.id}: run {run_spec.name!r}: the simulation diverged (state not finite "
                f"from t = {tr.t[np.argmax(bad)]:.4g} s); a smaller ts or more substeps may help"
            )
        result.trajectories[run_spec.name] = tr
        for key, value in metrics_of(spec, run_spec, tr).items():
            result.metrics[f"{run_spec.name}.{key}"] = value
    analyse(spec, result)
    params = {f"params.{k}": v for k, v in spec.param_values().items()}
    result.comparison = compare(result.metrics | params, spec.reported)
    return result
