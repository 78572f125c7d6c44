"""Time-optimal control of paper A by switching-time optimisation and structural evolution.

Problem (Secs. 3.1-3.2, paper A): steer dx1 = x2, dx2 = gain u - drag(x2) (Eqs. 2-3 or 15-16, see
``servo_cli.papers.gorczyca.mse.dynamics``) from x0 to xf = (x1f, x2f) in minimum time with
|u| <= 1 (Eq. 1).

A structure is a sequence of bang arcs u = +1 / -1; the decision variables are the arc durations
tau_k (so the switching times t_j = tau_1 + ... + tau_j and the horizon T = sum tau_k). The
terminal map F(tau) = x(T) - xf and its exact gradient come from one forward sweep of the state
with its transition matrix Phi(t) (Phi' = A Phi, Phi(0) = I, A = df/dx), which gives the 2 x 2
adjoint matrix Lambda(t) = Phi(T, t)' = (Phi(T) Phi(t)^-1)' (the solution of Lambda' = -A' Lambda,
Lambda(T) = I) without a backward sweep. The derivative of x(T) with respect to a switching time
t_j is the jump of the Hamiltonian there, dx_i(T)/dt_j = lambda_i(t_j)' (f(x, u_j^-) -
f(x, u_j^+)), and dx(T)/dT = f(x(T), u_last).

Adjoint equations (maximum-principle convention, H = psi1 x2 + psi2 (gain u - drag(x2)),
u = sgn psi2): psi1' = -dH/dx1 = 0, psi2' = -dH/dx2 = -psi1 + drag'(x2) psi2. For Eq. (16),
drag' = c (2/pi) sgn(x2) [alpha g / (1 + alpha^2 x2^2) + arctan(alpha x2) g'(x2)]: this is the
adjoint system printed in Sec. 3.2 of paper A, which agrees with the derivation (no correction;
the printed sgn x2 and the bracket are d|arctan(alpha x2)|/dx2 and the product rule, checked against
finite differences in tests/test_optimal.py). At x2 = 0, where g jumps, drag' is undefined (the
one-sided limits c (2/pi) alpha g(0+-) are 195 and 130 1/s with Table 1): the sweep takes the
branch of the direction of motion (Eq. 8 for x2 >= 0, which holds on the whole (0, T) here).
The optimal psi is psi(t) = -Lambda(t) nu with nu the multiplier of x(T) = xf, normalised so that
H = psi' f = 1 along the solution (psi0 = -1 and H - 1 = 0 for a free final time).

The sweep is ``adjoint_sweep.state_adjoint_sweep``; this module holds the structural loop on it.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize, minimize_scalar

from servo_cli.errors import SolverError
from servo_cli.numerics.dop853 import Trajectory, integrate
from servo_cli.papers.gorczyca.mse.adjoint_sweep import (
    ATOL,
    RTOL,
    StateAdjointSweep,
    branch,
    state_adjoint_sweep,
)
from servo_cli.papers.gorczyca.mse.arc_rhs import arc_rhs
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.mse.solution import BANG_MINUS, BANG_PLUS, Arc, OptimalControl
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

Array = NDArray[np.float64]


Sweep = Callable[[Sequence[float], Array], StateAdjointSweep]
"""A (cached) sweep with the adjoint of a structure at given durations."""


def _newton(
    sweep: Sweep, xf: Array, controls: Sequence[float], tau: Array, tol: float, max_iter: int = 60
) -> Array:
    """Solve x(T; tau) = xf for as many durations as terminal conditions (damped Newton).

    The trial point of the line search is swept with the adjoint: it is the next iterate
    whenever the full step is taken (always, near the solution), so no sweep is repeated.
    """

    def miss(sw: StateAdjointSweep) -> float:
        return float(np.linalg.norm(sw.x_end - xf))

    sw = sweep(controls, tau)
    for _ in range(max_iter):
        F = sw.x_end - xf
        if np.linalg.norm(F) < tol:
            return tau
        assert sw.jac is not None  # swept with the adjoint
        try:
            step = np.linalg.solve(sw.jac, -F)
        except np.linalg.LinAlgError:
            raise SolverError("time-optimal Newton: singular switching-time Jacobian") from None
        alpha, base = 1.0, miss(sw)
        while alpha > 1e-6:
            trial = np.maximum(tau + alpha * step, 0.0)
            trial_sw = sweep(controls, trial)
            if miss(trial_sw) < (1 - 0.5 * alpha) * base:
                break
            alpha *= 0.5
        tau, sw = trial, trial_sw
    raise SolverError(f"time-optimal Newton did not reach the target (miss {miss(sw):.3g})")


def _fixed_structure(
    model: LinearServo | NonlinearServo,
    sweep: Sweep,
    x0: Array,
    xf: Array,
    controls: list[float],
    tau: Array,
    tol: float,
) -> Array:
    """Minimise T = sum tau subject to x(T) = xf for a fixed structure of bang arcs.

    Fewer arcs than terminal conditions: the structure cannot reach xf in general; the squared
    miss 0.5 |x(T) - xf|^2 is minimised instead (the phase-1 problem, whose adjoint tells where an
    arc must be inserted). As many: Newton on x(T) = xf. More: SLSQP with the adjoint gradients.
    """
    m = len(controls)
    if m < 2:
        return np.array([_closest_approach(model, x0, xf, controls[0], float(tau[0]))])
    if m == 2:
        return _newton(sweep, xf, controls, tau, tol)

    def sw(t: Array) -> StateAdjointSweep:
        return sweep(controls, t)

    res = minimize(
        lambda t: float(np.sum(t)),
        tau,
        jac=lambda t: np.ones_like(t),
        method="SLSQP",
        bounds=[(0.0, None)] * m,
        constraints=[{"type": "eq", "fun": lambda t: sw(t).x_end - xf, "jac": lambda t: sw(t).jac}],
        options={"ftol": 1e-15, "maxiter": 200},
    )
    if not res.success and np.linalg.norm(sw(res.x).x_end - xf) > 1e3 * tol:
        raise SolverError(f"time-optimal SLSQP failed on structure {controls}: {res.message}")
    return res.x


def _closest_approach(
    model: LinearServo | NonlinearServo, x0: Array, xf: Array, u: float, tau0: float
) -> float:
    """The duration of one arc at ``u`` that brings x(tau) closest to xf (phase 1, one arc).

    Every duration reads the same trajectory: it is integrated once, with dense output, over a
    horizon doubled from ``2 tau0`` until the distance has its minimum inside, and the minimum
    is refined by bounded Brent on the dense output.
    """
    f, p = arc_rhs(model)
    horizon = max(2.0 * tau0, 1e-3)
    for _ in range(12):
        try:
            arc = integrate(f, p, u, x0, 0.0, horizon, RTOL, ATOL)
        except ArithmeticError as exc:
            raise SolverError(f"state integration failed on [0, {horizon:.4g}] s: {exc}") from None
        grid = np.linspace(0.0, horizon, 2001)
        miss = np.sum((arc.at(grid) - xf) ** 2, axis=1)
        k = int(np.argmin(miss))
        if k < grid.size - 1:
            lo, hi = grid[max(k - 1, 0)], grid[k + 1]

            def distance(t: float, arc: Trajectory = arc) -> float:
                return float(np.sum((arc.at(np.array([t]))[0] - xf) ** 2))

            res = minimize_scalar(
                distance, bounds=(lo, hi), method="bounded", options={"xatol": 1e-13}
            )
            return float(res.x) if res.fun <= miss[k] else float(grid[k])
        horizon *= 2.0
    raise SolverError("time-optimal phase 1: the one-arc trajectory never turns back toward xf")


def _multiplier(sw: StateAdjointSweep, tau: Array, xf: Array, feasible: bool) -> Array:
    """Return psi(T) = -nu: the KKT multiplier of x(T) = xf, or -(x(T) - xf) in phase 1."""
    if not feasible:
        return -(sw.x_end - xf)
    active = tau > 0.0
    assert sw.jac is not None  # the sweeps of the structural loop include the adjoint
    nu = np.linalg.lstsq(sw.jac[:, active].T, -np.ones(int(active.sum())), rcond=None)[0]
    return cast(Array, -nu)  # float64 data give float64 (the stubs say only floating)


def _mp_check(sw: StateAdjointSweep, psi_T: Array) -> tuple[Array, float, int]:
    """Return psi(t), the worst relative violation of u = sgn psi2 and where it occurs."""
    psi = np.einsum("kij,j->ki", sw.lam, psi_T)
    scale = np.max(np.abs(psi[:, 1])) or 1.0
    violation = -sw.u * psi[:, 1] / scale
    k = int(np.argmax(violation))
    return psi, max(float(violation[k]), 0.0) + 0.0, k


def _simplify(controls: list[float], tau: Array, eps: float) -> tuple[list[float], Array]:
    """Drop arcs shorter than eps and merge neighbours with the same control."""
    keep = [(u, d) for u, d in zip(controls, tau, strict=True) if d > eps]
    merged: list[list[float]] = []
    for u, d in keep:
        if merged and merged[-1][0] == u:
            merged[-1][1] += d
        else:
            merged.append([u, d])
    return [u for u, _ in merged], np.array([d for _, d in merged])


def solve_time_optimal(
    model: LinearServo | NonlinearServo,
    x1f: float,
    x2f: float = 0.0,
    x0: Sequence[float] = (0.0, 0.0),
    tol: float = 1e-9,
    max_iter: int = 10,
) -> OptimalControl:
    """Time-optimal control from x0 to (x1f, x2f), |u| <= 1, by structural evolution (Sec. 3.2).

    Starts from the simplest structure, one arc u = sgn(x1f - x1(0)) on a 1 s guess, and repeats:
    optimise the durations of the current structure (``_fixed_structure``), compute psi from the
    adjoint sweep, check the maximum principle u = sgn psi2 along the whole solution; where it is
    violated most, insert the opposite bang arc (a zero-length needle that the next optimisation
    grows); drop arcs whose duration went to zero. Stops when the structure reaches the target
    and the relative violation is below ``tol``.

    Residuals reported: ``terminal`` |x(T) - xf|_inf; ``max_condition`` max over t of
    max(0, -u psi2) / max |psi2| (u = sgn psi2); ``switching`` max |psi2(t_j)| / max |psi2| at
    the switching times; ``hamiltonian`` max |H(t) - 1| with H = psi' f (constant for this
    autonomous problem, so a check of the adjoint sweep as well).

    Raises
    ------
    SolverError
        If no structure satisfying the maximum principle is found in ``max_iter`` iterations.
    """
    start = time.perf_counter()
    x0a, xf = np.asarray(x0, dtype=float), np.array([x1f, x2f])
    cache: dict[tuple[tuple[float, ...], bytes], StateAdjointSweep] = {}

    def sweep(controls: Sequence[float], tau: Array) -> StateAdjointSweep:
        """The sweep with the adjoint, computed once per structure and durations."""
        key = (tuple(controls), np.asarray(tau, dtype=float).tobytes())
        if key not in cache:
            cache[key] = state_adjoint_sweep(model, x0a, controls, tau)
        return cache[key]

    controls = [1.0 if x1f >= x0a[0] else -1.0]
    tau = np.array([1.0])
    history = []
    for it in range(1, max_iter + 1):
        feasible = len(controls) >= 2
        tau = _fixed_structure(model, sweep, x0a, xf, controls, tau, tol)
        controls, tau = _simplify(controls, tau, 1e-12)
        feasible = feasible and len(controls) >= 2
        sw = sweep(controls, tau)
        psi, violation, k = _mp_check(sw, _multiplier(sw, tau, xf, feasible))
        label = ", ".join(f"{u:+.0f}" for u in controls)
        miss = float(np.max(np.abs(sw.x_end - xf)))
        if feasible and violation < tol and miss < 1e3 * tol:
            history.append(f"{it}. ({label}): maximum principle holds (violation {violation:.1e})")
            break
        t_star = float(sw.t[k])
        history.append(
            f"{it}. ({label}): u = sgn psi2 violated by {violation:.2e} at t = {t_star:.4f} s; "
            f"insert {-sw.u[k]:+.0f}"
        )
        j = int(np.clip(np.searchsorted(sw.junctions, t_star, side="right") - 1, 0, len(tau) - 1))
        before, after = t_star - sw.junctions[j], sw.junctions[j + 1] - t_star
        controls = [*controls[:j], controls[j], -controls[j], controls[j], *controls[j + 1 :]]
        tau = np.concatenate((tau[:j], [before, 0.0, after], tau[j + 1 :]))
        controls, tau = _drop_empty_except(controls, tau, j + 1)
    else:
        raise SolverError(
            f"time-optimal structural loop: no structure satisfied the maximum principle in "
            f"{max_iter} iterations (last: {history[-1]})"
        )
    am = AffineModel.of(model)
    f2 = am.gain * sw.u - am.drag(sw.x[:, 1], branch(sw.x[:, 1]))[0]
    H = psi[:, 0] * sw.x[:, 1] + psi[:, 1] * f2
    scale = np.max(np.abs(psi[:, 1]))
    psi2_switch = [np.interp(tj, sw.t, psi[:, 1]) for tj in sw.junctions[1:-1]]
    residuals = {
        "terminal": miss,
        "max_condition": violation,
        "switching": max((abs(p) / scale for p in psi2_switch), default=0.0),
        "hamiltonian": float(np.max(np.abs(H - 1.0))),
    }
    return OptimalControl(
        problem="time",
        arcs=tuple(Arc(BANG_PLUS if u > 0 else BANG_MINUS) for u in controls),
        switching_times=tuple(float(v) for v in sw.junctions[1:-1]),
        T=float(sw.junctions[-1]),
        S=float(sw.junctions[-1]),
        t=sw.t,
        x=sw.x,
        u=sw.u,
        psi=psi,
        residuals=residuals,
        iterations=it,
        history=tuple(history),
        solve_time=time.perf_counter() - start,
    )


def _drop_empty_except(controls: list[float], tau: Array, keep: int) -> tuple[list[float], Array]:
    """Remove zero-length arcs other than the newly inserted one at index ``keep``."""
    idx = [i for i, d in enumerate(tau) if d > 0.0 or i == keep]
    return [controls[i] for i in idx], tau[idx]


def time_optimal_sensitivities(
    model: LinearServo | NonlinearServo,
    result: OptimalControl,
    params: Sequence[str],
    x0: Sequence[float] = (0.0, 0.0),
) -> dict[str, dict[str, float]]:
    """Return dt_j/dp and dT/dp of a time-optimal solution by the implicit-function theorem.

    The durations solve F(tau, p) = x(T) - xf = 0 (as many arcs as terminal conditions), so
    d tau / dp = -(dF/dtau)^-1 dF/dp, with both Jacobians from one adjoint sweep
    (dF/dp = int_0^T Lambda' df/dp dt). Keys of each entry: ``"t1"``, ``"t2"``, ... and ``"T"``.
    """
    controls = [a.u_bang for a in result.arcs]
    tau = np.diff(np.concatenate(([0.0], result.switching_times, [result.T])))
    if len(controls) != 2:
        raise SolverError("sensitivities need a structure with as many arcs as terminal conditions")
    sw = state_adjoint_sweep(model, x0, controls, tau, params=params)
    assert sw.jac is not None  # swept with the adjoint
    out = {}
    for p in params:
        dtau = np.linalg.solve(sw.jac, -sw.dparam[p])
        times = np.cumsum(dtau)
        out[p] = {
            **{f"t{j + 1}": float(v) for j, v in enumerate(times[:-1])},
            "T": float(times[-1]),
        }
    return out
