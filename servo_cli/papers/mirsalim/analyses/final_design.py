"""The design a self-tuner run ends with, taken apart: its static model, where it rests, and the
loop frozen at it, as estimated and with some parameters put back to the prior's (exp10).

At rest (theta, Var and u_c constant) the law R(q) Var = T(q) u_c - S(q) y of
``selftuning`` reads R(1) Var = T(1) u_c - S(1) y, and with the feedback linearisation of
Eq. (33), Va = Var - kappa g sin y, a plant with an integrator rests only where the control it
receives is zero (behind a dead zone: anywhere |Va| is inside it, a band around that angle).
With Eq. (38) at q = 1, B(1) R(1) + A(1) S(1) = C(1), and T(1) = C(1) / A(1) (Eq. 40), the
rest angle y of the level u_c solves

    (C(1) - B(1) R(1)) y + R(1) (c1 + c2) g sin y = C(1) u_c,

so y = u_c exactly when the estimated model keeps the integrator (B(1) = 1 - a1 - a2 = 0) and
has no gravity term (c1 + c2 = 0), whatever b1 and b2 are. For small angles sin y = y, and a
model with B(1) = (c1 + c2) g rests at u_c too: the columns g sin theta and theta of the
regressor of Eq. (28a) are proportional up to g (theta - sin theta), about g theta^3 / 6, so RLS
can trade the integrator for a gravity term on a plant without gravity, and the trade shows only
at the levels, as an offset set by the remainder against C(1).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from servo_cli.errors import SpecError
from servo_cli.kinds.context import AnalysisContext, Output, context
from servo_cli.numerics import portable
from servo_cli.papers.mirsalim.analyses.tracking import (
    evaluation_window,
    prior,
    reference,
    self_tuner,
)
from servo_cli.papers.mirsalim.common import kappa_of
from servo_cli.papers.mirsalim.controllers.rls import NAMES
from servo_cli.papers.mirsalim.controllers.selftuning import Design, MinimumVarianceSelfTuner
from servo_cli.papers.mirsalim.kinds.analyses import FinalDesignOptions
from servo_cli.papers.mirsalim.kinds.controllers import SelfTunerOptions
from servo_cli.papers.mirsalim.metrics import pulse_metrics
from servo_cli.sim.batch import stack
from servo_cli.sim.resolve import build_plant, generators, initial_state, seed_sequences
from servo_cli.sim.simulate import simulate

Array = NDArray[np.float64]

_GRID = 2001
"""Points of the grid over [-pi, pi] on which ``rest_angle`` looks for sign changes."""


def rest_residual(d: Design, kappa: float, g: float, u_c: float, y: float) -> float:
    """Return Va at rest at angle ``y`` for the level ``u_c`` and the fixed design ``d`` (N = 1).

    Va = (T(1) u_c - S(1) y) / R(1) - kappa g sin y, Eq. (33) with R(1) Var = T(1) u_c - S(1) y;
    zero at a rest angle of a plant with an integrator.
    """
    R1 = 1.0 + float(d.r0[0])
    S1 = float(d.s1[0]) + float(d.s2[0])
    T1 = float(d.t[0, 0]) + float(d.t[0, 1]) + float(d.t[0, 2])
    return (T1 * u_c - S1 * y) / R1 - kappa * g * float(portable.sin(y))


def rest_angle(d: Design, kappa: float, g: float, u_c: float) -> float:
    """Return the rest angle of the level ``u_c`` nearest to it (``rest_residual`` = 0).

    The roots are bracketed by the sign changes of the residual on a grid over [-pi, pi] and
    refined by bisection to the last bit (IEEE arithmetic and ``portable.sin``: the same bits
    on every CPU). NaN if the residual has no sign change there.
    """
    grid = np.linspace(-math.pi, math.pi, _GRID)
    f = [rest_residual(d, kappa, g, u_c, float(y)) for y in grid]
    roots = []
    for i in range(_GRID - 1):
        lo, hi, f_lo = float(grid[i]), float(grid[i + 1]), f[i]
        if f_lo == 0.0:
            roots.append(lo)
            continue
        if f_lo * f[i + 1] > 0.0:
            continue
        while True:
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            f_mid = rest_residual(d, kappa, g, u_c, mid)
            if (f_mid > 0.0) == (f_lo > 0.0):
                lo, f_lo = mid, f_mid
            else:
                hi = mid
        roots.append(lo)
    return min(roots, key=lambda y: abs(y - u_c)) if roots else math.nan


def _static_model(q: Array, g: float, kappa: float, rest_offset: float) -> dict[str, float]:
    """The static model of the design ``q`` (Eq. 25 at rest) and its rest offset, by name."""
    static = {
        "B_at_1": float(1.0 - q[0] - q[1]),
        "gain": float(q[2] + q[3]),
        "gravity": float((q[4] + q[5]) * g),
        "kappa": kappa,
        "rest_offset": rest_offset,
    }
    static["static_slope"] = static["B_at_1"] - static["gravity"]
    return static


def final_design(options: FinalDesignOptions, ctx: AnalysisContext) -> Output:
    """The final estimate of a minimum-variance run (Eqs. 38-40), and variants of it, at rest
    and frozen in the loop.

    The designs: ``estimated``, the run's estimate q of Eq. (25) after its last sample, and one
    per entry of ``substitute``, the same estimate with the named parameters replaced by the
    run's prior (in exp10 the exact ZOH model of paper A's linear model, so "the true ones").
    For each design D, metrics ``NAME.D.*``: its static model, ``B_at_1`` = 1 - a1 - a2 (0: the
    integrator kept), ``gain`` = b1 + b2, ``gravity`` = (c1 + c2) g, ``static_slope`` =
    B(1) - (c1 + c2) g (what multiplies theta at rest for small angles: 0 when the gravity term
    stands in for the integrator), ``kappa`` (Eq. 33); ``rest_offset``, the level u_c =
    +amplitude minus its rest angle (``rest_angle``; positive: short of the level; by symmetry
    the same at -amplitude); and the tracking numbers of ``metrics.pulse_metrics`` of the run's
    plant and rig under the design frozen (RLS estimating nothing, the run's own noise draws),
    whose trajectories are ``NAME_D``. Also ``NAME.C_at_1``, C(1) of the run's design
    polynomial (Eq. 34), the static gain against which B(1) and (c1 + c2) g are large or small.
    Table ``NAME_design``: one row per design.

    Raises
    ------
    SpecError
        The run is not a minimum-variance self-tuner run.
    """
    spec = ctx.spec
    run = spec.run(options.run)
    if not isinstance(run.controller, SelfTunerOptions):
        raise SpecError(f"{spec.id}: final_design: run {options.run!r} is no self-tuner run")
    rc = context(spec, run)
    q_end = ctx.trajectories[options.run].signals["q"][0, -1]
    q_prior = prior(run.controller, rc.params)
    designs = {"estimated": q_end}
    for name, params in options.substitute.items():
        held = np.array([n in params for n in NAMES])
        designs[name] = np.where(held, q_prior, q_end)
    frozen = [
        run.controller.model_copy(update={"prior": tuple(map(float, q)), "estimate": ()})
        for q in designs.values()
    ]
    tuners = [self_tuner(f, rc) for f in frozen]
    first = tuners[0]
    if not isinstance(first, MinimumVarianceSelfTuner):
        raise SpecError(f"{spec.id}: final_design: run {options.run!r} is no MV run (law)")
    plant, rig = build_plant(spec, run)
    rngs = [generators(seed_sequences(spec, run))[0] for _ in designs]
    tr = simulate(
        plant,
        stack(tuners),
        rig,
        initial_state(run, plant),
        spec.ts,
        rc.t_final,
        rngs,
        spec.substeps,
    )
    g, u_c = first.g, float(reference(run.controller, rc.params).amplitude)
    t_from, band = evaluation_window(run.controller, rc)
    out = Output(metrics={f"{options.name}.C_at_1": float(first.C[0] + first.C[1] + first.C[2])})
    rows = []
    for i, (name, q) in enumerate(designs.items()):
        kappa = float(kappa_of(q))
        y_rest = rest_angle(first.design(q[None, :]), kappa, g, u_c)
        lane = tr.lane(i)
        numbers = _static_model(q, g, kappa, u_c - y_rest) | pulse_metrics(
            lane.t,
            lane.x[0, :, 0],
            lane.signals["u_c"][0],
            lane.u_cmd[0],
            rc.rig.u_bound,
            t_from,
            band,
            rise_fraction=rc.setting("rise_fraction"),
        )
        out.metrics |= {f"{options.name}.{name}.{k}": v for k, v in numbers.items()}
        out.trajectories[f"{options.name}_{name}"] = lane
        rows.append({"design": name, **dict(zip(NAMES, map(float, q), strict=True)), **numbers})
    out.tables[f"{options.name}_design"] = pd.DataFrame(rows)
    return out
