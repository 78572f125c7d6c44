"""Analyses on the rig of Sec. 3.3 (exp3, exp4): the rig's angle errors and what they read.

* ``switching_time_search``: the switching time that zeroes the rig's angle error (Sec. 3.3).
* ``calibration``: the dead zone that gives a run's angle error, in either reading of the error
  (at T or at rest; the sensor question, ``readings``, is in ``sensor_readings``).
* ``braking_bound``: how far ``u = -1`` can lower the angle between two horizons (exp3).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from servo_cli.errors import SolverError
from servo_cli.kinds.context import AnalysisContext, Output
from servo_cli.papers.gorczyca.controllers import OpenLoopBangBang
from servo_cli.papers.gorczyca.kinds.controllers import bang_bang_of
from servo_cli.papers.gorczyca.kinds.rig import (
    ROOT_POINTS,
    BrakingBound,
    Calibration,
    Reading,
    SwitchingTimeSearch,
)
from servo_cli.papers.gorczyca.plants import g_static, nonlinear_model
from servo_cli.sim.batch import stack
from servo_cli.sim.effects import Rig
from servo_cli.sim.resolve import build_plant, initial_state
from servo_cli.sim.simulate import simulate
from servo_cli.spec.schema import ExperimentSpec, RunSpec


def rel_err(
    spec: ExperimentSpec, run: RunSpec, t1s: np.ndarray, reading: Reading = "at_T"
) -> np.ndarray:
    """Simulate the bang-bang ``run`` once per switching time in ``t1s`` (one batch).

    Returns the relative angle error [%] of each variant (``metrics``): at the horizon T
    (``reading = "at_T"``, metric ``rel_err_T``) or at the end of the run, once the motor has
    come to rest (``"at_rest"``, metric ``rel_err_rest``).
    """
    plant, rig = build_plant(spec, run)
    T = bang_bang_of(run).T
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(spec.seed).spawn(len(t1s))]
    tr = simulate(
        plant,
        OpenLoopBangBang(t1=np.asarray(t1s), T=T),
        rig,
        initial_state(run, plant),
        spec.ts,
        run.t_final or spec.t_final,
        rngs,
        spec.substeps,
    )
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
        schedule = OpenLoopBangBang(
            t1=np.array([bang_bang_of(r).t1 for r in runs]),
            T=np.array([bang_bang_of(r).T for r in runs]),
        )
        rngs = [
            np.random.default_rng(np.random.SeedSequence(variants[i][0].seed).spawn(1)[0])
            for i in members
        ]
        x0 = np.stack([initial_state(r, b[0]) for r, b in zip(runs, built, strict=True)])
        tr = simulate(
            stack([b[0] for b in built]),
            schedule,
            stack([b[1] for b in built]),
            x0,
            spec0.ts,
            t_final,
            rngs,
            spec0.substeps,
        )
        for lane, i in enumerate(members):
            spec, run, reading = variants[i]
            k = round(bang_bang_of(run).T / spec.ts) if reading == "at_T" else -1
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
    spec, run = ctx.spec, ctx.spec.run(a.run)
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
    function of the constant: the constant is fitted on the true angle (``readings`` fits it on
    an encoder's reading through the edges of the encoder's levels). Every round simulates a
    grid of candidate values in one batch (``batched_roots``).
    """
    return calibrate_all(spec, run, [a])[0]


def calibrate_all(spec: ExperimentSpec, run: RunSpec, calibs: list[Calibration]) -> list[float]:
    """``calibrate`` for several calibrations of one run (readings, targets), in one batch.

    Each round simulates every calibration's grid side by side (a lane's trajectory depends
    only on its own constant), each distinct value once, so k calibrations cost the
    simulations of one.
    """
    exact = ideal_sensors(spec)
    plant, rig = build_plant(exact, run)
    c = bang_bang_of(run)
    x1f = spec.param("x1f")
    ks = [round(c.T / spec.ts) if a.reading == "at_T" else -1 for a in calibs]
    params = {a.param for a in calibs}
    if len(params) != 1:
        raise SolverError(f"calibrations of one batch must fit one rig constant (got {params})")

    def miss(grids: list[np.ndarray]) -> list[np.ndarray]:
        # each distinct value once: calibrations on one grid (the first round) share its lanes
        values, lane = np.unique(np.concatenate(grids), return_inverse=True)
        changes: dict[str, Any] = {calibs[0].param: values}
        rigs = dataclasses.replace(rig, **changes)
        rngs = [np.random.default_rng(0) for _ in values]  # no noise: only the shape is used
        tr = simulate(
            plant,
            OpenLoopBangBang(t1=c.t1, T=c.T),
            rigs,
            initial_state(run, plant),
            spec.ts,
            run.t_final or spec.t_final,
            rngs,
            spec.substeps,
        )
        edges = np.cumsum([0, *(len(g) for g in grids)])
        spans = zip(calibs, ks, edges[:-1], edges[1:], strict=True)
        return [100.0 * (tr.x[lane[lo:hi], k, 0] - x1f) / x1f - a.target for a, k, lo, hi in spans]

    what = f"calibration of rig.{calibs[0].param} on run {run.name!r}"
    return batched_roots(miss, [a.bracket for a in calibs], what)


def calibration(a: Calibration, ctx: AnalysisContext) -> Output:
    """Metric ``calibration.PARAM`` (``.at_rest`` for that reading): ``calibrate``."""
    suffix = "" if a.reading == "at_T" else f".{a.reading}"
    value = calibrate(ctx.spec, ctx.spec.run(a.run), a)
    return Output(metrics={f"calibration.{a.param}{suffix}": value})


def batched_roots(
    f: Callable[[list[np.ndarray]], list[np.ndarray]],
    brackets: list[tuple[float, float]],
    what: str,
    points: int = ROOT_POINTS,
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


def braking_bound(a: BrakingBound, ctx: AnalysisContext) -> Output:
    """How far braking can lower the angle between two horizons (Eqs. 15-16, paper A).

    The runs share the schedule up to the earlier horizon T0, where the velocity v0 = x2(T0) is
    still >= 0; the later run then brakes with ``u = -1`` for tau = T1 - T0. By Eq. (16) the
    velocity of ``dx2 = c (u - (2 / pi) g(x2) |arctan(alpha x2)|)`` depends monotonically on
    its initial value, so of all v0 >= 0 starting at rest lowers the angle most. Once moving
    backwards (x2 < 0) the friction term opposes the motion: ``g(x2) <= g(0-) < 0`` (Eq. 6),
    so the deceleration is at most ``c (1 + g(0-))`` away from the arctan's band around 0
    (|x2| of order 1 / alpha), and the drop over tau is about ``c (1 + g(0-)) tau^2 / 2``.
    ``drop`` simulates the nominal model (no dead zone: the rig's dead zone brakes with only
    1 - dead_zone and lowers it less) from rest with ``u = -1`` for tau; ``drop_closed_form`` is
    the formula. The angle the paper's error at T1 needs is held against it, from where the rig
    calibrated on the paper's error at T0 puts the earlier run: x1f (1 + paper_earlier / 100)
    (exp3's calibrated dead zone, 0.02286, not the spec's rounded 0.0229 of the runs).

    Metrics ``braking.*``: ``tau`` [s], ``g_0m`` (g(0-), Eq. 6 at x2 -> 0-), ``decel``
    (c (1 + g(0-)) [rad/s^2]), ``drop`` and ``drop_closed_form`` [rad], ``drop_pct`` (drop as
    % of x1f), ``needed`` (the calibrated rig's true angle of the earlier run at T0,
    x1f (1 + paper_earlier / 100), minus x1f (1 + paper_later / 100) [rad]) and ``needed_pct``
    [%], ``t_stop`` (the later run's true velocity crosses zero
    after T0, interpolated between samples [s]) and ``x2_true.RUN`` (each run's true velocity at
    its horizon [rad/s]; the tachogenerator's ``RUN.x2_T`` is noisy).
    """
    spec, p = ctx.spec, ctx.params
    early, late = spec.run(a.earlier), spec.run(a.later)
    T0, T1 = bang_bang_of(early).T, bang_bang_of(late).T
    tau = T1 - T0
    nl = nonlinear_model(p)
    g_0m = float(g_static(-np.finfo(float).tiny, nl.a_minus, nl.a_plus))
    decel = nl.c * (1.0 + g_0m)
    rest = simulate(
        nl,
        OpenLoopBangBang(t1=0.0, T=tau),
        Rig(u_bound=1.0),
        np.zeros(nl.nx),
        spec.ts,
        tau,
        [np.random.default_rng(0)],
        spec.substeps,
    )
    drop = float(-rest.x[0, -1, 0])
    x1f = p["x1f"]
    tr_early, tr_late = ctx.trajectories[a.earlier], ctx.trajectories[a.later]
    k0, k1 = round(T0 / spec.ts), round(T1 / spec.ts)
    needed = x1f * (a.paper_earlier - a.paper_later) / 100.0
    v = tr_late.x[0, :, 1]
    after = np.flatnonzero((tr_late.t >= T0 - 1e-9)[:-1] & (v[:-1] > 0.0) & (v[1:] <= 0.0))
    if after.size:
        j = int(after[0])
        t_stop = float(tr_late.t[j] - v[j] * (tr_late.t[j + 1] - tr_late.t[j]) / (v[j + 1] - v[j]))
    else:
        t_stop = math.nan
    return Output(
        metrics={
            "braking.tau": tau,
            "braking.g_0m": g_0m,
            "braking.decel": decel,
            "braking.drop": drop,
            "braking.drop_closed_form": 0.5 * decel * tau**2,
            "braking.drop_pct": 100.0 * drop / x1f,
            "braking.needed": needed,
            "braking.needed_pct": 100.0 * needed / x1f,
            "braking.t_stop": t_stop,
            f"braking.x2_true.{a.earlier}": float(tr_early.x[0, k0, 1]),
            f"braking.x2_true.{a.later}": float(tr_late.x[0, k1, 1]),
        }
    )
