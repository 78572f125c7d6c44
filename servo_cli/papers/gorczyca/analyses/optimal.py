"""Paper A's optimal-control experiments as analysis plugins (exp2, exp5).

Each function takes its validated options and the analysis context and returns metrics, tables
and rig trajectories (``servo_cli.kinds.context.Output``); it neither prints nor writes files. Solve
times are not
metrics (the same spec must give the same CSV files); ``benchmarks/bench_optimal.py`` times them.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from servo_cli.kinds.context import AnalysisContext, Output
from servo_cli.papers.gorczyca.analyses.cost_readings import readings_table, standard_readings
from servo_cli.papers.gorczyca.analyses.runs import solve_time_optimal_phase_plane
from servo_cli.papers.gorczyca.controllers import OpenLoopSchedule, StateFeedback
from servo_cli.papers.gorczyca.kinds.optimal import QuadraticOptions, TimeOptimalOptions
from servo_cli.papers.gorczyca.mse.lq import QuadraticIndex, cost, lq_gain, simulate_lq
from servo_cli.papers.gorczyca.mse.minimum_time import (
    solve_time_optimal,
    time_optimal_sensitivities,
)
from servo_cli.papers.gorczyca.mse.quadratic import solve_quadratic
from servo_cli.papers.gorczyca.mse.solution import OptimalControl
from servo_cli.papers.gorczyca.plants import NonlinearServo, linear_model, nonlinear_model
from servo_cli.sim.batch import Stacked
from servo_cli.sim.effects import saturate
from servo_cli.sim.resolve import build_rig
from servo_cli.sim.simulate import Controller, sample_times, simulate
from servo_cli.spec.schema import ExperimentSpec

Array = NDArray[np.float64]


def _solver_metrics(prefix: str, sol: OptimalControl) -> dict[str, float]:
    out = {
        f"{prefix}.T": sol.T,
        f"{prefix}.S": sol.S,
        f"{prefix}.iterations": float(sol.iterations),
        f"{prefix}.n_arcs": float(len(sol.arcs)),
        f"{prefix}.n_switches": float(len(sol.switching_times)),
    }
    out |= {f"{prefix}.t{j + 1}": t for j, t in enumerate(sol.switching_times)}
    out |= {f"{prefix}.residual.{k}": float(v) for k, v in sol.residuals.items()}
    return out


def time_optimal_mse(options: TimeOptimalOptions, ctx: AnalysisContext) -> Output:
    """Sec. 3.2 of paper A: the nonlinear time-optimal control by the structural solver.

    Adds ``nonlinear.*`` and ``linear.*`` (switching times, horizon, residuals of the maximum
    principle, iterations), ``quadrature.*`` (the independent phase-plane quadrature of
    ``servo_cli.papers.gorczyca.phase_plane``) and ``sensitivity.<param>.T`` / ``.t1`` (dT/dp,
    dt1/dp by the
    implicit-function theorem), and the table ``optimal`` (states, control and adjoint).
    """
    p = ctx.params
    out = Output()
    x1f, x2f = p["x1f"], p["x2f"]
    nl = solve_time_optimal(nonlinear_model(p), x1f, x2f, tol=options.tol)
    lin = solve_time_optimal(linear_model(p), x1f, x2f, tol=options.tol)
    out.metrics |= _solver_metrics("nonlinear", nl) | _solver_metrics("linear", lin)
    quad = solve_time_optimal_phase_plane(p, "nonlinear")
    closed = solve_time_optimal_phase_plane(p, "linear")
    out.metrics |= {
        "quadrature.t1": quad.t1,
        "quadrature.T": quad.T,
        "closed_form.t1": closed.t1,
        "closed_form.T": closed.T,
    }
    sensitivities = time_optimal_sensitivities(nonlinear_model(p), nl, options.sensitivities)
    for name, d in sensitivities.items():
        out.metrics |= {f"sensitivity.{name}.{k}": v for k, v in d.items()}
    out.tables["optimal"] = pd.concat(
        [nl.to_frame("nonlinear"), lin.to_frame("linear")], ignore_index=True
    )
    return out


def quadratic_optimal(options: QuadraticOptions, ctx: AnalysisContext) -> Output:
    """Sec. 3.5 of paper A: LQ gain, saturated LQ control and optimal bounded control, Eq. (10).

    On the nominal nonlinear model (Fig. 7): ``lq.K1``, ``lq.K2``; ``lq.S`` and ``opt.S``, Eq.
    (10) on [0, T] plus the estimated remainder beyond T (``*.remainder``), and ``ratio``. The
    table ``readings`` gives S_lq, S_opt and their ratio under readings of units and weights
    (``volts_no_half.*`` the one nearest the paper's; with ``options.paper`` also their excess
    over the paper's, ``*_vs_paper`` [%]).

    On the rig (Fig. 8, ``options.rig``): the LQ law sampled at ts and the optimal control
    applied open loop. Their costs are Eq. (10) on [0, t_final] of the spec only (no tail: on
    the rig both runs come to rest short of the target, their true angle x1(t_final) - x1f is
    ``rig_lq.z1_end``, ``rig_opt.z1_end`` [rad], so the infinite integral would not converge),
    the true sampled states by the trapezoidal rule and the held control exactly. ``rig_lq.S``
    and ``rig_opt.S`` integrate the control that reaches the motor, u after saturation and dead
    zone; ``rig_lq.S_cmd`` and ``rig_opt.S_cmd`` the saturated command sat(u_cmd) the controller
    asks for; ``rig_ratio`` and ``rig_ratio_cmd`` are S_lq / S_opt of each.

    ``options.params`` overrides the parameters and ``options.name`` prefixes every metric
    (``NAME.lq.S``) and rig trajectory: a variant such as c = 3.05 beside the reference. A
    variant keeps its readings table (``NAME_readings``) but not the nominal trajectories
    (``nominal``), which only the reference's figure draws.
    """
    out = _quadratic(options, ctx.spec, {**ctx.params, **options.params})
    if not options.name:
        return out
    name = options.name
    return Output(
        metrics={f"{name}.{k}": v for k, v in out.metrics.items()},
        tables={f"{name}_readings": out.tables["readings"]},
        trajectories={f"{name}_{k}": v for k, v in out.trajectories.items()},
    )


def _quadratic(options: QuadraticOptions, spec: ExperimentSpec, p: dict[str, float]) -> Output:
    """``quadratic_optimal`` on the parameters ``p``, its names unprefixed."""
    out = Output()
    x1f = p["x1f"]
    index = QuadraticIndex(x1f=x1f, q1=p["q1"], q2=p["q2"], R=p["R"])
    lin, nl = linear_model(p), nonlinear_model(p)
    K, _ = lq_gain(lin.a, lin.b, index)
    lq = simulate_lq(nl, K, index, options.T_lq)
    opt = solve_quadratic(nl, index, options.T)
    S_lq, S_opt = lq.S + lq.remainder, opt.S + opt.remainder
    out.metrics |= {
        "lq.K1": float(K[0]),
        "lq.K2": float(K[1]),
        "lq.S": S_lq,
        "lq.remainder": lq.remainder,
        "opt.S": S_opt,
        "opt.remainder": opt.remainder,
        "ratio": S_lq / S_opt,
    } | {f"opt.{k}": v for k, v in _solver_metrics("s", opt).items() if "residual" in k}
    assert opt.integrals is not None  # solve_quadratic records them
    rows = readings_table(
        index, lq.integrals, opt.integrals, standard_readings(p["vmax"], p["n"]), options.paper
    )
    out.tables["readings"] = pd.DataFrame(rows)
    out.metrics["max_ratio"] = float(rows[0]["max_ratio"])
    for row in rows:
        if row["reading"] == "u in volts (v = 8 u), no factor 1/2":
            out.metrics |= {
                f"volts_no_half.{k}": float(v)
                for k, v in row.items()
                if k.startswith(("S_", "ratio"))
            }
    out.tables["nominal"] = pd.concat(
        [
            pd.DataFrame(
                {
                    "solution": "lq",
                    "t [s]": lq.t,
                    "x1 [rad]": lq.x[:, 0],
                    "x2 [rad/s]": lq.x[:, 1],
                    "u [-]": lq.u,
                }
            ),
            opt.to_frame("opt", adjoint=False),
        ],
        ignore_index=True,
    )
    if options.rig:
        _on_the_rig(out, spec, nl, K, opt, index)
    return out


def _on_the_rig(
    out: Output,
    spec: ExperimentSpec,
    nl: NonlinearServo,
    K: Array,
    opt: OptimalControl,
    index: QuadraticIndex,
) -> None:
    """The LQ feedback and the optimal control on the rig: trajectories and costs into ``out``."""
    x1f = index.x1f
    rig = build_rig(spec)
    children = np.random.SeedSequence(spec.seed).spawn(2)
    t_k = sample_times(spec.ts, spec.t_final)
    controllers: dict[str, Controller] = {
        "rig_lq": StateFeedback(K=(float(K[0]), float(K[1])), x1f=x1f),
        # the optimal control at the sampling instants (a table on the solver's own mesh would
        # hold each sample at the last mesh point before it: up to 3.5e-3 off on the first
        # interior arc, where u falls at about 2 1/s and the mesh is 1.7 ms apart)
        "rig_opt": OpenLoopSchedule(t=t_k, u=opt.control(t_k)),
    }
    # both rig runs in one batch (each its own generator): one pass of the integrator
    tr = simulate(
        nl,
        Stacked(list(controllers.values()), [1, 1]),
        rig,
        np.zeros(2),
        spec.ts,
        spec.t_final,
        [np.random.default_rng(c) for c in children],
        spec.substeps,
    )
    for i, name in enumerate(controllers):
        out.trajectories[name] = tr.lane(i)
        out.metrics[f"{name}.S"] = cost(tr.t, tr.x[i], tr.u[i], index)
        out.metrics[f"{name}.S_cmd"] = cost(
            tr.t, tr.x[i], saturate(tr.u_cmd[i], rig.u_bound), index
        )
        out.metrics[f"{name}.z1_end"] = float(tr.x[i, -1, 0] - x1f)
    for suffix in ("", "_cmd"):
        out.metrics[f"rig_ratio{suffix}"] = (
            out.metrics[f"rig_lq.S{suffix}"] / out.metrics[f"rig_opt.S{suffix}"]
        )
