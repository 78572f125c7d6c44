"""exp7 (paper B, Sec. 4, Fig. 4): the RLS estimates of Eq. (29) in the self-tuning loop."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from servo_cli.kinds.context import AnalysisContext, Output
from servo_cli.numerics import portable
from servo_cli.papers.mirsalim.analyses.discrete import eq24
from servo_cli.papers.mirsalim.common import UNITS, kappa_of, metric_name, parameters, self_tuner
from servo_cli.papers.mirsalim.controllers.rls import (
    COMBINATIONS,
    NAMES,
    identifiability,
    parameters_of,
    prior_without_arm,
    regressor,
    samples_to_within,
)
from servo_cli.papers.mirsalim.controllers.selftuning import PulseReference, SelfTuner
from servo_cli.papers.mirsalim.kinds.analyses import RLSOptions
from servo_cli.papers.mirsalim.plants import MotorArm2, MotorArm3
from servo_cli.sim.resolve import build_rig, generators
from servo_cli.sim.simulate import Trajectory, simulate
from servo_cli.spec.schema import ExperimentSpec

Array = NDArray[np.float64]


def combination_history(q: Array, Delta: float) -> dict[str, Array]:
    """Return every quantity of the identifiability table along an estimate history (..., 6).

    The six parameters, the sums of ``COMBINATIONS``, kappa (Eq. 33) and the physics they hold:
    alpha = ln(-a2) / Delta, beta = (b1 + b2) / (n1 + n0), gamma m l = (c1 + c2) / (n1 + n0)
    with n1, n0 of Eq. (24)
    (``servo_cli.papers.mirsalim.controllers.rls.physical_from_regression``); NaN where
    -a2 <= 0.
    """
    # elementwise products and a sum, not a BLAS product: the same bits on every CPU
    out = {name: (q * np.asarray(w)).sum(axis=-1) for name, w in COMBINATIONS.items()}
    out["kappa"] = kappa_of(q)
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = portable.log(-q[..., 1]) / Delta
        d = eq24(alpha, Delta)
        n = d.n1 + d.n0
    out["alpha"] = alpha
    out["beta"] = out["b1+b2"] / n
    out["gamma_ml"] = out["c1+c2"] / n
    return out


def _ideal_and_rig(
    options: RLSOptions, spec: ExperimentSpec, p: Mapping[str, float]
) -> tuple[Trajectory, SelfTuner]:
    """The self-tuning loop from the motor-only prior: lane 0 ideal sensors, lane 1 the rig's."""
    plant = (MotorArm3 if options.plant == "third_order" else MotorArm2).from_params(p)
    rig = build_rig(spec)
    rig = dataclasses.replace(
        rig,
        encoder_step=np.array([0.0, rig.encoder_step]),
        angle_noise_std=np.array([0.0, rig.angle_noise_std]),
        tach_noise_std=0.0,
    )
    reference = PulseReference(p["pulse_amplitude"], p["pulse_period"])
    ctrl = self_tuner(options.controller, p, reference, prior_without_arm(p), spec.rig.u_bound)
    rngs = generators(np.random.SeedSequence(spec.seed).spawn(2))
    tr = simulate(
        plant, ctrl, rig, np.zeros(plant.nx), p["Delta"], spec.t_final, rngs, spec.substeps
    )
    return tr, ctrl


def rls_convergence(options: RLSOptions, ctx: AnalysisContext) -> Output:
    """Run the self-tuning loop with ideal and with the rig's sensors and study its RLS estimates.

    Two runs in one batch: ``ideal`` (true angle) and ``rig`` (the spec's encoder and angle
    noise), both tracking the pulse of Sec. 6 from the motor-only prior
    (``prior_without_arm``). The true parameters are Eq. (26) corrected (``parameters_of``).
    Per quantity of ``combination_history`` and run: the final relative error, the samples from
    which it stays within ``tol`` (``samples_to_within``; NaN: not at the end) and the relative
    standard error of least squares on the run's regressors with the equation-error spread of the
    true parameters (``identifiability``, for the six and their sums).

    Identifiable: "separately" if RLS brings the parameter itself within ``tol`` and keeps it
    there; "only as SUM" if not but its pair sum is; the six enter only through alpha, beta and
    gamma m l, so Ra, Ka, Kb, J, B, m and l are not identifiable from angle and voltage at all.

    Returns tables ``rls_estimates`` (history) and ``identifiability``, metrics
    ``rls.RUN.QUANTITY.{final_err, samples, rel_se}``, ``rls.RUN.separately`` (how many of the
    six), ``rls.RUN.all_six``, ``rls.RUN.kappa_within`` (0/1), ``rls.RUN.sigma``, ``rls.RUN.cond``,
    ``rls.true.QUANTITY`` and the trajectories ``ideal`` and ``rig``.
    """
    spec = ctx.spec
    p = parameters(spec)
    result = Output()
    tr, ctrl = _ideal_and_rig(options, spec, p)
    q_true = parameters_of(p)
    truth = combination_history(q_true, p["Delta"])
    hist = ctrl.estimates
    runs = ("ideal", "rig")
    m = result.metrics
    for name, value in truth.items():
        m[f"rls.true.{metric_name(name)}"] = float(value)
    rows = {
        name: {"quantity": name, "unit": UNITS[name], "true": float(v)} for name, v in truth.items()
    }
    frames = []
    for i, run in enumerate(runs):
        result.trajectories[run] = tr.lane(i)
        est = combination_history(hist[i], p["Delta"])
        y, V = tr.y[i, :, 0], tr.u[i]
        phi = regressor(y[1:-1], y[:-2], V[1:-1], V[:-2], p["g"])
        sigma = float(np.std(y[2:] - phi @ q_true))
        se = identifiability(phi, q_true, sigma)
        m[f"rls.{run}.sigma"] = sigma
        m[f"rls.{run}.cond"] = se["cond"]
        for name, series in est.items():
            final_err = float(series[-1] / truth[name] - 1.0)
            n = float(samples_to_within(series[:, None], np.array([truth[name]]), options.tol)[0])
            key = f"rls.{run}.{metric_name(name)}"
            m[f"{key}.final_err"] = final_err
            m[f"{key}.samples"] = n
            m[f"{key}.rel_se"] = se.get(name, math.nan)
            rows[name] |= {
                f"estimate, {run}": float(series[-1]),
                f"rel. error, {run} [-]": final_err,
                f"samples to {100 * options.tol:g} %, {run}": n,
                f"rel. std. error, {run} [-]": se.get(name, math.nan),
            }
        for name in rows:
            rows[name][f"identified, {run}"] = _verdict(name, m, run)
        separately = [rows[name][f"identified, {run}"] == "separately" for name in NAMES]
        m[f"rls.{run}.separately"] = float(sum(separately))
        m[f"rls.{run}.all_six"] = float(all(separately))
        m[f"rls.{run}.kappa_within"] = float(math.isfinite(m[f"rls.{run}.kappa.samples"]))
        frames.append(
            pd.DataFrame(
                {"run": run, "t [s]": tr.t}
                | {f"{q} [{UNITS[q]}]": hist[i, :, j] for j, q in enumerate(NAMES)}
                | {f"kappa [{UNITS['kappa']}]": est["kappa"]}
            )
        )
    result.tables["rls_estimates"] = pd.concat(frames, ignore_index=True)
    result.tables["identifiability"] = pd.DataFrame(list(rows.values()))
    return result


_PAIR = {"a1": "a1+a2", "a2": "a1+a2", "b1": "b1+b2", "b2": "b1+b2", "c1": "c1+c2", "c2": "c1+c2"}


def _verdict(name: str, m: Mapping[str, float], run: str) -> str:
    """Return whether RLS identified a quantity in one run (``rls_convergence``).

    For the six parameters "separately", "only as SUM" (its pair sum is identified) or "no";
    for the other quantities "yes" or "no".
    """
    if math.isfinite(m[f"rls.{run}.{metric_name(name)}.samples"]):
        return "separately" if name in _PAIR else "yes"
    if name not in _PAIR:
        return "no"
    pair = _PAIR[name]
    return f"only as {pair}" if math.isfinite(m[f"rls.{run}.{metric_name(pair)}.samples"]) else "no"
