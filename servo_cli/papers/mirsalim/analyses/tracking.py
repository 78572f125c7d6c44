"""exp8 (paper B, Secs. 5-6, Fig. 2): the self-tuner as a controller kind, its per-run metrics
and the claims of Sec. 6.

``self_tuner`` builds the minimum-variance or pole-placement self-tuner of a run
(``kinds.SelfTunerOptions``); ``tracking_metrics`` measures a run on the true angle; the analysis
``tracking_claims`` tests the claims of Sec. 6 on the runs' metrics and writes the table the
figures draw the command and kappa from.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from servo_cli.kinds.context import AnalysisContext, Output, RunContext
from servo_cli.papers.mirsalim import common
from servo_cli.papers.mirsalim.common import kappa_of, kappa_unit
from servo_cli.papers.mirsalim.controllers.rls import NAMES, parameters_of, prior_without_arm
from servo_cli.papers.mirsalim.controllers.selftuning import PulseReference, SelfTuner
from servo_cli.papers.mirsalim.kinds.analyses import TrackingClaimsOptions
from servo_cli.papers.mirsalim.kinds.controllers import SelfTunerOptions
from servo_cli.papers.mirsalim.metrics import mean_or_nan, pulse_metrics
from servo_cli.papers.mirsalim.params import design_coefficients
from servo_cli.sim.resolve import build_rig
from servo_cli.sim.simulate import Trajectory

Array = NDArray[np.float64]


def variant_priors(p: Mapping[str, float]) -> dict[str, Array]:
    """Return the two diagnostic initial estimates of exp8 (``SelfTunerOptions.prior``).

    ``gravity_known``: the motor-only prior (``prior_without_arm``) with c_i = (gamma m l / beta)
    b_i (Eq. 26 gives c_i / b_i = gamma m l / beta), so that the feedback linearisation of
    Eq. (33) starts exact and only the linear part (J without the arm) has to be learnt.
    ``linear_known``: the true a's and b's of Eq. (26) with c1 = c2 = 0, so that only the
    nonlinear part has to be learnt.
    """
    d = design_coefficients(p)
    gravity = prior_without_arm(p)
    gravity[4:6] = d.gamma * p["m"] * p["l"] / d.beta * gravity[2:4]
    linear = parameters_of(p)
    linear[4:6] = 0.0
    return {"gravity_known": gravity, "linear_known": linear}


def pulse_and_first_step(
    t: Array,
    theta: Array,
    u_c: Array,
    u_cmd: Array,
    V_max: float,
    t_from: float,
    band: float,
    theta0: float,
    rise_fraction: float,
) -> dict[str, float]:
    """Return ``pulse_metrics`` after ``t_from`` and ``first.*`` of the first step from theta0."""
    out = pulse_metrics(t, theta, u_c, u_cmd, V_max, t_from, band, rise_fraction=rise_fraction)
    first = np.flatnonzero(np.diff(u_c) != 0.0)
    end = first[0] + 1 if first.size else len(t)
    head = pulse_metrics(
        t[:end], theta[:end], u_c[:end], u_cmd[:end], V_max, 0.0, band, theta0, rise_fraction
    )
    for key in ("settling", "rise", "overshoot"):
        out[f"first.{key}"] = head[f"{key}_max"]
    return out


def prior(options: SelfTunerOptions, p: Mapping[str, float]) -> Array:
    """Return the initial estimate q0 a run's options name (``SelfTunerOptions.prior``)."""
    if isinstance(options.prior, tuple):
        return np.asarray(options.prior, dtype=float)
    if options.prior == "motor_only":
        return prior_without_arm(p)
    return variant_priors(p)[options.prior]


def reference(options: SelfTunerOptions, p: Mapping[str, float]) -> PulseReference:
    """Return the pulse reference of a run: its own period and amplitude, else the table's."""
    return PulseReference(
        options.amplitude or p["pulse_amplitude"], options.period or p["pulse_period"]
    )


def self_tuner(options: SelfTunerOptions, ctx: RunContext) -> SelfTuner:
    """Controller kind ``self_tuner``: MV (Eqs. 38-40) or PP, feedback linearisation (Eq. 33).

    The supply bound is the run's ``rig.u_bound`` [V]; the estimator and design constants come
    from paper B's table (``common.self_tuner``), the design poles from the options if given;
    RLS estimates the parameters ``options.estimate`` names and holds the others at the prior.
    The sampling period of the design is the spec's ``ts``, which must equal ``params.Delta`` in
    a paper B spec (``common.parameters``).
    """
    p = dict(ctx.params)
    if ctx.spec.paper == "B":
        common.parameters(ctx.spec)
    else:
        p["Delta"] = ctx.spec.ts
    poles = {"omega_c": options.omega_c, "omega_m": options.omega_m}
    p |= {k: v for k, v in poles.items() if v is not None}
    estimated = np.array([float(name in options.estimate) for name in NAMES])
    return common.self_tuner(
        options.law, p, reference(options, p), prior(options, p), ctx.rig.u_bound, estimated
    )


def evaluation_window(options: SelfTunerOptions, ctx: RunContext) -> tuple[float, float]:
    """Return ``t_from`` [s] (``[metrics]``; one pulse period by default) and the settling band."""
    t_from = ctx.settings["t_from"]
    if t_from is None:
        t_from = float(reference(options, ctx.params).period)
    return t_from, ctx.setting("band")


def tracking_metrics(
    options: SelfTunerOptions, ctx: RunContext, tr: Trajectory
) -> dict[str, float]:
    """Per-run metrics of a pulse-tracking run, on the true angle (``metrics.pulse_metrics``).

    The steps after ``t_from`` (``[metrics]``; one pulse period by default): settling, rise and
    overshoot, RMS error, steady-state RMS error, share of samples with the command at the
    supply bound; the first step from rest: ``first.settling``, ``first.rise``,
    ``first.overshoot``. The final estimate q of Eq. (25): ``gain_final`` = b1 + b2 (the
    control-to-angle gain A(1) of Eq. 34) and ``gain_ratio``, its ratio to the prior's;
    ``B_at_1_final`` = 1 - a1 - a2, the pole polynomial B(q) of Eq. (34) at q = 1, which is 0
    for every model with the integrator theta' = omega (Eq. 26: a1 + a2 = 1);
    ``kappa_final`` = (c1 + c2) / (b1 + b2), the gravity coefficient of Eq. (33). On paper B's
    motor also the error of kappa against gamma m l / beta: final (``kappa_err``) and RMS over
    the first level and after ``t_from`` (NaN on another paper's plant, which has no arm to
    compare with).
    """
    p = ctx.params
    period = float(reference(options, p).period)
    t_from, band = evaluation_window(options, ctx)
    rise_fraction = ctx.setting("rise_fraction")
    theta, u_c, u_cmd = tr.x[0, :, 0], tr.signals["u_c"][0], tr.u_cmd[0]
    V_max = ctx.rig.u_bound
    out = pulse_and_first_step(
        tr.t, theta, u_c, u_cmd, V_max, t_from, band, float(theta[0]), rise_fraction
    )
    q_end, q0 = tr.signals["q"][0, -1], prior(options, p)
    out["gain_final"] = float(q_end[2] + q_end[3])  # b1 + b2: the static gain RLS ends with
    out["gain_ratio"] = out["gain_final"] / float(q0[2] + q0[3])
    out["B_at_1_final"] = float(1.0 - q_end[0] - q_end[1])
    out["kappa_final"] = float(kappa_of(q_end))
    nan = {"kappa_err": math.nan, "kappa_err_first": math.nan, "kappa_err_late": math.nan}
    if ctx.plant_paper != "B":
        return out | nan
    d = design_coefficients(p)
    kappa_err = kappa_of(tr.signals["q"][0]) / (d.gamma * p["m"] * p["l"] / d.beta) - 1.0
    first_level = tr.t < period / 2.0 - 1e-9
    late = tr.t >= t_from - 1e-9
    return out | {
        "kappa_err": float(kappa_err[-1]),
        "kappa_err_first": math.sqrt(mean_or_nan(kappa_err[first_level] ** 2)),
        "kappa_err_late": math.sqrt(mean_or_nan(kappa_err[late] ** 2)),
    }


def command_table(
    names: list[str], trajectories: Mapping[str, Trajectory], u_unit: str
) -> pd.DataFrame:
    """Return each run's command u_c and gravity coefficient kappa (first replicate) by time;
    ``u_unit`` is the unit of the control (the paper's ``u_unit``), which kappa's unit carries."""
    frames = []
    for name in names:
        tr = trajectories[name]
        frames.append(
            pd.DataFrame(
                {
                    "run": name,
                    "t [s]": tr.t,
                    "u_c [rad]": tr.signals["u_c"][0],
                    f"kappa [{kappa_unit(u_unit)}]": kappa_of(tr.signals["q"][0]),
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


def tracking_claims(options: TrackingClaimsOptions, ctx: AnalysisContext) -> Output:
    """The claims of Sec. 6 on the runs' metrics, and the table ``tracking`` of Fig. 2.

    "The output of the system follows the command signal after an initial transient process"
    (``claims.follows``: every step of ``run`` after ``t_from`` settles;
    ``claims.initial_transient``: its first step overshoots by more than
    ``transient_overshoot``, no later one does) and "this transient state occurs on the time
    that the nonlinear part of the system dynamics have not been compensated yet"
    (``claims.transient_is_gravity``: the transient is there when only the gravity coefficient
    is unknown, run ``linear_known``, and gone when it is known from the start,
    ``gravity_known``). ``claims.encoder_step`` [rad] is the angle increment of ``run``'s encoder
    (2 pi / ``rig.encoder_counts``, 0 without one), the resolution its errors are read against.
    """
    m, limit = ctx.metrics, options.transient_overshoot
    c, g, lin = options.run, options.gravity_known, options.linear_known
    first, rest = m[f"{c}.first.overshoot"], m[f"{c}.overshoot_max"]
    run = ctx.spec.run(c)
    metrics = {
        f"{options.name}.follows": float(m[f"{c}.unsettled"] == 0.0),
        f"{options.name}.initial_transient": float(first > limit >= rest),
        f"{options.name}.encoder_step": float(build_rig(ctx.spec, run).encoder_step),
    }
    if g is not None and lin is not None:
        metrics[f"{options.name}.transient_is_gravity"] = float(
            m[f"{lin}.first.overshoot"] > limit >= m[f"{g}.first.overshoot"]
        )
    runs = [r for r in (c, g, lin) if r is not None] + options.compare
    table = "tracking" if options.name == "claims" else f"tracking_{options.name}"
    return Output(
        metrics=metrics,
        tables={table: command_table(runs, ctx.trajectories, ctx.u_unit)},
    )
