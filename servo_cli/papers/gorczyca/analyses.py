"""Paper A's analyses of its runs (``servo_cli.registry``): each returns a ``context.Output``.

* ``time_optimal``: t1 and T of the linear model in closed form and of the nonlinear model by
  phase-plane quadrature (Secs. 3.1-3.2).
* ``time_optimal_inverse``: the linear model whose closed form gives a (t1, T) (Sec. 3.1).
* ``suboptimal_band``: where the time-suboptimal regulator's band begins, how far the motor
  coasts in it, the control its runs hold at the end (Secs. 3.1, 3.4).
* ``switching_time_search``: the switching time that zeroes the rig's angle error (Sec. 3.3).
* ``calibration``, ``readings``: the dead zone that gives a run's angle error, in both
  readings of the error, and the prediction of another run (exp3).
* ``model_error``: eps = nominal model minus rig (Fig. 5).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pandas as pd

from servo_cli.build import build_plant, initial_state, stack
from servo_cli.context import AnalysisContext, Output
from servo_cli.errors import SolverError, SpecError
from servo_cli.papers.gorczyca.controllers import OpenLoopBangBang
from servo_cli.papers.gorczyca.kinds import (
    Calibration,
    ModelError,
    Reading,
    Readings,
    SuboptimalBand,
    SwitchingTimeSearch,
    TimeOptimalAnalysis,
    TimeOptimalInverse,
)
from servo_cli.papers.gorczyca.phase_plane import (
    BangBang,
    coasting_angle,
    linear_time_optimal,
    linear_time_optimal_inverse,
    nonlinear_time_optimal,
    switching_curve_entry,
)
from servo_cli.papers.gorczyca.plants import linear_model, nonlinear_model
from servo_cli.simulate import simulate
from servo_cli.spec import ExperimentSpec, RunSpec


def solve_time_optimal_phase_plane(p: Mapping[str, float], model: str) -> BangBang:
    """Return the rest-to-rest time-optimal solution of the linear or nonlinear model.

    Closed form for the linear model (Sec. 3.1), phase-plane quadrature for the nonlinear one
    (Sec. 3.2, ``phase_plane.nonlinear_time_optimal``).

    Raises
    ------
    SolverError
        The quadrature found no solution.
    """
    x1f = p["x1f"]
    if model == "linear":
        lin = linear_model(p)
        return linear_time_optimal(lin.a, lin.b, x1f)
    nl = nonlinear_model(p)

    def accel(x2: float, u: float) -> float:
        return float(nl.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    try:
        return nonlinear_time_optimal(accel, x1f)
    except ValueError as exc:
        raise SolverError(f"nonlinear time-optimal quadrature found no solution: {exc}") from None


def time_optimal(a: TimeOptimalAnalysis, ctx: AnalysisContext) -> Output:
    """Metrics ``NAME.t1``, ``NAME.T``, ``NAME.x2_peak`` (``solve_time_optimal_phase_plane``).

    With ``a.a`` and ``a.b`` the closed form of Sec. 3.1 on those coefficients of Eq. (3).
    """
    if a.a is not None and a.b is not None:
        sol = linear_time_optimal(a.a, a.b, ctx.params["x1f"])
    else:
        sol = solve_time_optimal_phase_plane({**ctx.params, **a.params}, a.model)
    name = a.name or a.model
    return Output(metrics={f"{name}.t1": sol.t1, f"{name}.T": sol.T,
                           f"{name}.x2_peak": sol.x2_peak})  # fmt: skip


def time_optimal_inverse(a: TimeOptimalInverse, ctx: AnalysisContext) -> Output:
    """Metrics ``NAME.{a, b, Ts, v_inf, residual}``: the linear model with the given (t1, T).

    Solves t1(a, b) = a.t1, T(a, b) = a.T for the closed form of Sec. 3.1
    (``phase_plane.linear_time_optimal_inverse``) from the spec's model (Eq. 3); Ts = -1/a and
    the top speed v_inf = -b/a (Eq. 11 with u = 1, t -> infinity).

    Raises
    ------
    SolverError
        The inversion did not converge.
    """
    lin = linear_model(ctx.params)
    name = a.name or "inverse"
    try:
        coef_a, coef_b, miss = linear_time_optimal_inverse(a.t1, a.T, ctx.params["x1f"],
                                                           lin.a, lin.b)  # fmt: skip
    except ValueError as exc:
        raise SolverError(f"analysis {name!r}: {exc}") from None
    values = {"a": coef_a, "b": coef_b, "Ts": -1.0 / coef_a, "v_inf": -coef_b / coef_a,
              "residual": miss}  # fmt: skip
    return Output(metrics={f"{name}.{k}": v for k, v in values.items()})


def suboptimal_band(a: SuboptimalBand, ctx: AnalysisContext) -> Output:
    """The band |z1| < M of the time-suboptimal regulator (Sec. 3.1) and its runs (Sec. 3.4).

    Metrics as in ``kinds.SuboptimalBand``: from M and the models, where the switching curve of
    the linear model enters the band, and how far the nominal nonlinear model (Eq. 16) coasts
    from there with u = 0; per run, the measured velocity on entering the band and the command
    and applied control at the end of the run.

    Raises
    ------
    SpecError
        A run is not a time-suboptimal regulator, or the runs' M differ.
    """
    runs = [_run(ctx.spec, name) for name in a.runs]
    bounds = [getattr(r.controller, "M", None) for r in runs]
    M = bounds[0]
    if M is None or any(m != M for m in bounds):
        raise SpecError(f"suboptimal_band: runs {a.runs} must be switching_curve runs with one M "
                        f"(got M = {bounds})")  # fmt: skip
    x1f = ctx.params["x1f"]
    lin, nl = linear_model(ctx.params), nonlinear_model(ctx.params)
    x2_curve = switching_curve_entry(M, lin.a, lin.b)

    def decel(x2: float) -> float:
        return float(-nl.rhs(np.array([[0.0, x2]]), np.array([0.0]))[0, 1])

    metrics = {"band.M_rel": 100.0 * M / x1f, "band.x2_curve": x2_curve,
               "band.coast": coasting_angle(decel, x2_curve)}  # fmt: skip
    for r in runs:
        tr = ctx.trajectories[r.name]
        inside = np.flatnonzero(np.abs(tr.y[0, :, 0] - x1f) < M)
        metrics |= {
            f"band.{r.name}.x2_entry": float(tr.y[0, inside[0], 1]) if inside.size else math.nan,
            f"band.{r.name}.u_cmd_final": float(abs(tr.u_cmd[0, -1])),
            f"band.{r.name}.u_final": float(abs(tr.u[0, -1])),
        }
    return Output(metrics=metrics)


def _run(spec: ExperimentSpec, name: str) -> RunSpec:
    return next(r for r in spec.runs if r.name == name)


def rel_err(
    spec: ExperimentSpec, run: RunSpec, t1s: np.ndarray, reading: Reading = "at_T"
) -> np.ndarray:
    """Simulate the bang-bang ``run`` once per switching time in ``t1s`` (one batch).

    Returns the relative angle error [%] of each variant (``metrics``): at the horizon T
    (``reading = "at_T"``, metric ``rel_err_T``) or at the end of the run, once the motor has
    come to rest (``"at_rest"``, metric ``rel_err_rest``).
    """
    plant, rig = build_plant(spec, run)
    T = run.controller.T
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(spec.seed).spawn(len(t1s))]
    tr = simulate(plant, OpenLoopBangBang(t1=np.asarray(t1s), T=T), rig, initial_state(run, plant),
                  spec.ts, run.t_final or spec.t_final, rngs, spec.substeps)  # fmt: skip
    k = round(T / spec.ts) if reading == "at_T" else -1
    x1f = spec.param("x1f")
    return 100.0 * (tr.y[:, k, 0] - x1f) / x1f


def rel_errors(
    variants: list[tuple[ExperimentSpec, RunSpec, Reading]],
) -> list[float]:
    """``rel_err`` of several (spec, bang-bang run, reading) variants at their runs' own t1.

    Variants of one run length share one simulation (their rigs and schedules stacked, one
    lane each); lane i draws from the generator the variant has alone (child 0 of its spec's
    seed), so each value equals its own ``rel_err``.
    """
    out: dict[int, float] = {}
    groups: dict[float, list[int]] = {}
    for i, (spec, run, _) in enumerate(variants):
        groups.setdefault(run.t_final or spec.t_final, []).append(i)
    for t_final, members in groups.items():
        built = [build_plant(variants[i][0], variants[i][1]) for i in members]
        spec0 = variants[members[0]][0]
        runs = [variants[i][1] for i in members]
        schedule = OpenLoopBangBang(t1=np.array([r.controller.t1 for r in runs]),
                                    T=np.array([r.controller.T for r in runs]))  # fmt: skip
        rngs = [np.random.default_rng(np.random.SeedSequence(variants[i][0].seed).spawn(1)[0])
                for i in members]  # fmt: skip
        x0 = np.stack([initial_state(r, b[0]) for r, b in zip(runs, built, strict=True)])
        tr = simulate(stack([b[0] for b in built]), schedule, stack([b[1] for b in built]), x0,
                      spec0.ts, t_final, rngs, spec0.substeps)  # fmt: skip
        for lane, i in enumerate(members):
            spec, run, reading = variants[i]
            k = round(run.controller.T / spec.ts) if reading == "at_T" else -1
            x1f = spec.param("x1f")
            out[i] = float(100.0 * (tr.y[lane, k, 0] - x1f) / x1f)
    return [out[i] for i in range(len(variants))]


def ideal_sensors(spec: ExperimentSpec) -> ExperimentSpec:
    """Return the spec with an ideal encoder and no tachogenerator noise (smooth metrics)."""
    return spec.model_copy(
        update={"rig": spec.rig.model_copy(update={"encoder_counts": 0, "tach_noise": 0.0})}
    )


def with_rig(spec: ExperimentSpec, **changes: float) -> ExperimentSpec:
    """Return the spec with some ``[rig]`` constants changed."""
    return spec.model_copy(update={"rig": spec.rig.model_copy(update=changes)})


def switching_time_search(a: SwitchingTimeSearch, ctx: AnalysisContext) -> Output:
    """Find the switching time that zeroes the rig's angle error at T (after Sec. 3.3).

    The rig switches at a sample, so t1 lives on the grid k ts: every grid value in
    ``bracket`` is simulated (true angle, no sensor effects, so the error varies smoothly
    with t1) and the one with the smallest |error| is returned, with the zero of the error
    interpolated between grid values (the t1 a faster sampler would use) and the measured
    error at the grid t1.
    """
    spec, run = ctx.spec, _run(ctx.spec, a.run)
    grid = np.arange(math.ceil(a.bracket[0] / spec.ts), math.floor(a.bracket[1] / spec.ts) + 1)
    t1s = grid * spec.ts
    errs = rel_err(ideal_sensors(spec), run, t1s)
    sign_change = np.flatnonzero(np.sign(errs[:-1]) != np.sign(errs[1:]))
    if sign_change.size == 0:
        raise SolverError(
            f"switching-time search on run {run.name!r}: the error at T does not change sign "
            f"for t1 in [{t1s[0]:.2f}, {t1s[-1]:.2f}] s (from {errs[0]:.3g} % to {errs[-1]:.3g} %)"
        )
    j = sign_change[0]
    t1_zero = t1s[j] - errs[j] * (t1s[j + 1] - t1s[j]) / (errs[j + 1] - errs[j])
    best = float(t1s[np.argmin(np.abs(errs))])
    return Output(
        metrics={
            f"search.{run.name}.t1": best,
            f"search.{run.name}.t1_interpolated": float(t1_zero),
            f"search.{run.name}.rel_err_T": float(rel_err(spec, run, np.array([best]))[0]),
        }
    )


def calibrate(spec: ExperimentSpec, run: RunSpec, a: Calibration) -> float:
    """Return the value of rig constant ``a.param`` giving the run's error ``a.target`` [%].

    The root is found on the true angle (no encoder, no noise), where the error is a smooth
    function of the constant; the encoder then reads it to within one increment. Every round
    simulates a grid of candidate values in one batch (``batched_roots``).
    """
    return calibrate_all(spec, run, [a])[0]


def calibrate_all(spec: ExperimentSpec, run: RunSpec, calibs: list[Calibration]) -> list[float]:
    """``calibrate`` for several calibrations of one run (readings, targets), in one batch.

    Each round simulates every calibration's grid side by side (a lane's trajectory depends
    only on its own constant), so k calibrations cost the simulations of one.
    """
    exact = ideal_sensors(spec)
    plant, rig = build_plant(exact, run)
    c = run.controller
    x1f = spec.param("x1f")
    ks = [round(c.T / spec.ts) if a.reading == "at_T" else -1 for a in calibs]
    params = {a.param for a in calibs}
    if len(params) != 1:
        raise SolverError(f"calibrations of one batch must fit one rig constant (got {params})")

    def miss(grids: list[np.ndarray]) -> list[np.ndarray]:
        values = np.concatenate(grids)
        changes: dict[str, Any] = {calibs[0].param: values}
        rigs = dataclasses.replace(rig, **changes)
        rngs = [np.random.default_rng(0) for _ in values]  # no noise: only the shape is used
        tr = simulate(plant, OpenLoopBangBang(t1=c.t1, T=c.T), rigs, initial_state(run, plant),
                      spec.ts, run.t_final or spec.t_final, rngs, spec.substeps)  # fmt: skip
        edges = np.cumsum([0, *(len(g) for g in grids)])
        spans = zip(calibs, ks, edges[:-1], edges[1:], strict=True)
        return [100.0 * (tr.x[lo:hi, k, 0] - x1f) / x1f - a.target for a, k, lo, hi in spans]

    what = f"calibration of rig.{calibs[0].param} on run {run.name!r}"
    return batched_roots(miss, [a.bracket for a in calibs], what)


def calibration(a: Calibration, ctx: AnalysisContext) -> Output:
    """Metric ``calibration.PARAM`` (``.at_rest`` for that reading): ``calibrate``."""
    suffix = "" if a.reading == "at_T" else f".{a.reading}"
    value = calibrate(ctx.spec, _run(ctx.spec, a.run), a)
    return Output(metrics={f"calibration.{a.param}{suffix}": value})


def batched_roots(
    f: Callable[[list[np.ndarray]], list[np.ndarray]],
    brackets: list[tuple[float, float]],
    what: str,
    points: int = 33,
    rounds: int = 3,
) -> list[float]:
    """Return the first zero of each problem in its bracket, all problems in one call per round.

    ``f`` takes one grid of ``points`` values per problem and returns the values of each. Each
    round narrows every bracket to its first sign change on a uniform grid (by a factor
    ``points - 1``); each zero is then interpolated linearly in its last bracket (3 rounds of 33:
    a bracket 3e-5 of the first, where the function is linear to far below the encoder's
    resolution).

    Raises
    ------
    SolverError
        A problem's values are not finite or do not change sign on its grid.
    """
    state = [(lo, hi, 0.0, 0.0) for lo, hi in brackets]
    for round_ in range(rounds):
        grids = [np.linspace(lo, hi, points) for lo, hi, _, _ in state]
        values = f(grids)
        new = []
        for (lo, hi, _, _), xs, fs, bracket in zip(state, grids, values, brackets, strict=True):
            change = np.flatnonzero(np.sign(fs[:-1]) != np.sign(fs[1:]))
            if not np.isfinite(fs).all() or change.size == 0:
                where = f"[{bracket[0]}, {bracket[1]}]" if round_ == 0 else f"[{lo:.6g}, {hi:.6g}]"
                raise SolverError(
                    f"{what}: no sign change on {where} (values {fs[0]:.4g} to {fs[-1]:.4g})"
                )
            j = int(change[0])
            new.append((xs[j], xs[j + 1], fs[j], fs[j + 1]))
        state = new
    return [float(lo - f_lo * (hi - lo) / (f_hi - f_lo)) for lo, hi, f_lo, f_hi in state]


def readings(a: Readings, ctx: AnalysisContext) -> Output:
    """Both readings of a bang-bang angle error: calibrate on one run, predict another (exp3).

    For each reading (``kinds.Reading``) the rig constant is calibrated on run ``a.calibrate``
    alone (``calibrate``), then both runs are simulated on the full rig (encoder, noise, the
    spec's seed) with that constant: the calibrated run hits the target to within an encoder
    increment by construction, the other run is a prediction.

    Metrics ``readings.READING.param`` (the calibrated constant) and ``readings.READING.RUN`` (the
    run's error in that reading [%]) for both runs and readings; the table ``readings``, one row
    per reading and run: the constant, the paper's value, the simulated value.
    """
    spec = ctx.spec
    metrics: dict[str, float] = {}
    rows = []
    calibs = [Calibration(kind="calibration", param=a.param, run=a.calibrate, target=a.target,
                          bracket=a.bracket, reading=reading)
              for reading in ("at_T", "at_rest")]  # fmt: skip
    fitted = calibrate_all(spec, _run(spec, a.calibrate), calibs)
    roles = ((a.calibrate, a.target, "calibrated"), (a.predict, a.paper_prediction, "predicted"))
    cases = [(calib.reading, value, role) for calib, value in zip(calibs, fitted, strict=True)
             for role in roles]  # fmt: skip
    errors = rel_errors([(with_rig(spec, **{a.param: value}), _run(spec, name), reading)
                         for reading, value, (name, _, _) in cases])  # fmt: skip
    for (reading, value, (name, paper, role)), error in zip(cases, errors, strict=True):
        metrics[f"readings.{reading}.{a.param}"] = value
        metrics[f"readings.{reading}.{name}"] = error
        rows.append({"reading": reading, f"rig.{a.param}": value, "run": name, "role": role,
                     "paper [%]": paper, "simulated [%]": error,
                     "deviation [%]": error - paper})  # fmt: skip
    return Output(metrics=metrics, tables={"readings": pd.DataFrame(rows)})


def model_error(a: ModelError, ctx: AnalysisContext) -> Output:
    """Table ``errors``: eps1, eps2 = nominal simulation minus rig for each pair (Fig. 5)."""
    frames = []
    for nominal, rig in a.pairs:
        tn, tr = ctx.trajectories[nominal], ctx.trajectories[rig]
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
    return Output(tables={"errors": pd.concat(frames, ignore_index=True)})
