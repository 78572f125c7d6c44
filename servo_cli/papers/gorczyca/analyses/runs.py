"""Paper A's analyses of its runs (``servo_cli.kinds.registry``): each returns a ``context.Output``.

* ``time_optimal``: t1 and T of the linear model in closed form and of the nonlinear model by
  phase-plane quadrature (Secs. 3.1-3.2).
* ``time_optimal_inverse``: the linear model whose closed form gives a (t1, T) (Sec. 3.1).
* ``suboptimal_band``: where the time-suboptimal regulator's band begins, how far the motor
  coasts in it, the control its runs hold at the end (Secs. 3.1, 3.4).
* ``model_error``: eps = nominal model minus rig (Fig. 5).

The analyses on the rig of Sec. 3.3 (switching-time search, calibration, readings, braking
bound) are in ``rig_analyses``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd

from servo_cli.errors import SolverError, SpecError
from servo_cli.kinds.context import AnalysisContext, Output
from servo_cli.papers.gorczyca.kinds.controllers import SwitchingCurveOptions
from servo_cli.papers.gorczyca.kinds.time_optimal import (
    ModelError,
    SuboptimalBand,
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
    return Output(
        metrics={f"{name}.t1": sol.t1, f"{name}.T": sol.T, f"{name}.x2_peak": sol.x2_peak}
    )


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
        coef_a, coef_b, miss = linear_time_optimal_inverse(
            a.t1, a.T, ctx.params["x1f"], lin.a, lin.b
        )
    except ValueError as exc:
        raise SolverError(f"analysis {name!r}: {exc}") from None
    values = {
        "a": coef_a,
        "b": coef_b,
        "Ts": -1.0 / coef_a,
        "v_inf": -coef_b / coef_a,
        "residual": miss,
    }
    return Output(metrics={f"{name}.{k}": v for k, v in values.items()})


def suboptimal_band(a: SuboptimalBand, ctx: AnalysisContext) -> Output:
    """The band |z1| < M of the time-suboptimal regulator (Sec. 3.1) and its runs (Sec. 3.4).

    Metrics as in ``kinds.SuboptimalBand``: from M and the models, where the switching curve of
    the linear model enters the band, and how far the nominal nonlinear model (Eq. 16) coasts
    from there with u = 0; per run, the true velocity on entering the band and the command
    and applied control at the end of the run.

    Raises
    ------
    SpecError
        A run is not a time-suboptimal regulator, or the runs' M differ.
    """
    runs = [ctx.spec.run(name) for name in a.runs]
    bounds = [
        r.controller.M if isinstance(r.controller, SwitchingCurveOptions) else None for r in runs
    ]
    M = bounds[0]
    if M is None or any(m != M for m in bounds):
        raise SpecError(
            f"suboptimal_band: runs {a.runs} must be switching_curve runs with one M "
            f"(got M = {bounds})"
        )
    x1f = ctx.params["x1f"]
    lin, nl = linear_model(ctx.params), nonlinear_model(ctx.params)
    x2_curve = switching_curve_entry(M, lin.a, lin.b)

    def decel(x2: float) -> float:
        return float(-nl.rhs(np.array([[0.0, x2]]), np.array([0.0]))[0, 1])

    metrics = {
        "band.M_rel": 100.0 * M / x1f,
        "band.x2_curve": x2_curve,
        "band.coast": coasting_angle(decel, x2_curve),
    }
    for r in runs:
        tr = ctx.trajectories[r.name]
        inside = np.flatnonzero(np.abs(tr.y[0, :, 0] - x1f) < M)
        metrics |= {
            f"band.{r.name}.x2_entry": float(tr.x[0, inside[0], 1]) if inside.size else math.nan,
            f"band.{r.name}.u_cmd_final": float(abs(tr.u_cmd[0, -1])),
            f"band.{r.name}.u_final": float(abs(tr.u[0, -1])),
        }
    return Output(metrics=metrics)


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
