"""The fixed-structure solver of Sec. 3.5, paper A: the canonical boundary-value problem of a
sequence of arcs (bang +1, bang -1, interior) with its junction conditions, by collocation.

``servo_cli.papers.gorczyca.mse.quadratic`` evolves the structure; the Hamiltonian and the
adjoint equations are derived there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_bvp

from servo_cli.errors import SolverError
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.mse.lq import Model, QuadraticIndex
from servo_cli.papers.gorczyca.mse.solution import (
    INTERIOR,
    Arc,
)

Array = NDArray[np.float64]

_NY = 5  # per arc: x1, x2, psi1, psi2 and the running cost S(t)
X2_SIGN_TOL = 1e-9  # relative to max |x2|: smaller wrong-sign velocities are rounding
T_CONTINUATION = 10.0  # horizon [s] of the alpha homotopy (free end)
TOL_CONTINUATION = 1e-6  # collocation tolerance of the homotopy levels
_MAX_NODES = 40_000  # per stacked system; memory grows as nodes x (5 arcs)^2
_NO_P = np.zeros(0)  # solve_bvp calls fun(x, y) without p when no junction time is free


def _control(arc: Arc, am: AffineModel, index: QuadraticIndex, psi2: Array) -> tuple[Array, float]:
    """u on an arc and du/dpsi2: the bound on a bang arc, (gain / R) psi2 on an interior arc."""
    if arc.control == INTERIOR:
        return am.gain * psi2 / index.R, am.gain / index.R
    return np.full_like(psi2, arc.u_bang), 0.0


def _canonical(arc: Arc, am: AffineModel, index: QuadraticIndex, y: Array) -> tuple[Array, Array]:
    """Right-hand side F (5, N) of the state, adjoint and cost equations and dF/dy (5, 5, N)."""
    x1, x2, p1, p2 = y[0], y[1], y[2], y[3]
    u, du = _control(arc, am, index, p2)
    drag, ddrag, d2drag = am.drag(x2, arc.branch)
    e = x1 - index.x1f
    F = np.vstack(
        (
            x2,
            am.gain * u - drag,
            index.q1 * e,
            -p1 + ddrag * p2 + index.q2 * x2,
            index.L(x1, x2, u),
        )
    )
    J = np.zeros((_NY, _NY, y.shape[1]))
    J[0, 1] = 1.0
    J[1, 1], J[1, 3] = -ddrag, am.gain * du
    J[2, 0] = index.q1
    J[3, 1], J[3, 2], J[3, 3] = d2drag * p2 + index.q2, -1.0, ddrag
    J[4, 0], J[4, 1], J[4, 3] = index.q1 * e, index.q2 * x2, index.R * u * du
    return F, J


def _junction_condition(
    left: Arc, right: Arc, am: AffineModel, index: QuadraticIndex, y: Array
) -> float:
    """The condition that fixes a free junction time, at the junction state y (5,).

    dS/dt_j = H(t_j+) - H(t_j-) (the exact adjoint gradient) must vanish. Between a bang arc u_b
    and an interior arc the jump is (R/2) (u_I - u_b)^2, a double root, so the equivalent simple
    condition (gain / R) psi2 = u_b (u continuous) is used; between two opposite bang arcs the
    jump is 2 gain psi2 u^-, so psi2 = 0. Where the control is the same on both sides the junction
    is a crossing of x2 = 0 (branch change of g): x2 = 0.
    """
    if left.control == right.control:
        return y[1]
    if INTERIOR in (left.control, right.control):
        bang = right if left.control == INTERIOR else left
        return am.gain * y[3] / index.R - bang.u_bang
    return y[3]


def hamiltonian(arc: Arc, am: AffineModel, index: QuadraticIndex, y: Array) -> Array:
    """H = psi1 x2 + psi2 (gain u - drag(x2)) - L on an arc, for y rows (x1, x2, psi1, psi2)."""
    u, _ = _control(arc, am, index, y[3])
    return (
        y[2] * y[1] + y[3] * (am.gain * u - am.drag(y[1], arc.branch)[0]) - index.L(y[0], y[1], u)
    )


@dataclass(frozen=True)
class FixedSolution:
    """Solution of the canonical BVP of one structure.

    Attributes
    ----------
    arcs : tuple of Arc
    junctions : numpy.ndarray
        0, t_1, ..., T.
    S : float
        Eq. (10) on [0, T].
    evaluate : callable
        ``evaluate(t)`` -> (y of shape (5, N), u of shape (N,), arc index (N,)) at times t.
    t_mesh : numpy.ndarray
        Times of the final collocation mesh (all arcs).
    rms_residual : float
        Largest relative collocation residual of solve_bvp.
    jumps : numpy.ndarray
        H(t_j+) - H(t_j-) at each junction: the exact gradient dS/dt_j of S with respect to the
        junction time (with the interior arcs re-optimised, i.e. the BVP re-solved).
    """

    arcs: tuple[Arc, ...]
    junctions: Array
    S: float
    evaluate: Callable[[Array], tuple[Array, Array, NDArray[np.intp]]]
    t_mesh: Array
    rms_residual: float
    jumps: Array


def solve_structure(
    model: Model,
    index: QuadraticIndex,
    arcs: Sequence[Arc],
    junctions: Sequence[float],
    guess: Callable[[Array], Array],
    T: float,
    x0: Sequence[float] = (0.0, 0.0),
    free: Sequence[bool] | None = None,
    tol: float = 1e-7,
    P_T: Array | None = None,
) -> FixedSolution:
    """Solve the canonical equations of a fixed structure of arcs (Sec. 3.5, paper A).

    Arc k runs on [t_k, t_{k+1}] (t_0 = 0, t_m = T) and is mapped to s in [0, 1]; the arcs are
    stacked into one system for ``scipy.integrate.solve_bvp`` with the free junction times as
    unknown parameters. Boundary conditions: x(0) = x0, S(0) = 0, continuity of x, psi and S at the
    junctions, psi(T) = 0 (free end state), and for each free junction its optimality condition
    (``_junction_condition``: the exact adjoint gradient H(t_j+) - H(t_j-) = 0). Junctions with
    ``free[j] = False`` stay at the given time; ``jumps`` then gives the gradient there.

    Parameters
    ----------
    guess : callable
        ``guess(t)`` -> array (5, N) of x1, x2, psi1, psi2, S at times t.
    """
    am = AffineModel.of(model)
    arcs = tuple(arcs)
    m = len(arcs)
    tj0 = np.asarray(junctions, dtype=float)
    free_mask = np.ones(m - 1, dtype=bool) if free is None else np.asarray(free, dtype=bool)
    free_idx = np.flatnonzero(free_mask)

    def times(p: Array) -> Array:
        tj = tj0.copy()
        tj[free_idx] = p
        return np.concatenate(([0.0], tj, [T]))

    def fun(s: Array, Y: Array, p: Array = _NO_P) -> Array:
        tau = times(p)
        return np.vstack(
            [
                (tau[k + 1] - tau[k])
                * _canonical(arcs[k], am, index, Y[_NY * k : _NY * (k + 1)])[0]
                for k in range(m)
            ]
        )

    def fun_jac(s: Array, Y: Array, p: Array = _NO_P) -> Array | tuple[Array, Array]:
        tau = times(p)
        n = s.size
        dfdy = np.zeros((_NY * m, _NY * m, n))
        dfdp = np.zeros((_NY * m, free_idx.size, n))
        for k in range(m):
            blk = slice(_NY * k, _NY * (k + 1))
            F, J = _canonical(arcs[k], am, index, Y[blk])
            dfdy[blk, blk] = (tau[k + 1] - tau[k]) * J
            for col, j in enumerate(free_idx):  # junction j + 1 is the end of arc j
                if k == j:
                    dfdp[blk, col] = F
                elif k == j + 1:
                    dfdp[blk, col] = -F
        return (dfdy, dfdp) if free_idx.size else dfdy

    def bc(ya: Array, yb: Array, p: Array = _NO_P) -> Array:
        res = [ya[0] - x0[0], ya[1] - x0[1], ya[4]]
        for k in range(1, m):
            res.extend(ya[_NY * k : _NY * (k + 1)] - yb[_NY * (k - 1) : _NY * k])
        yT = yb[_NY * (m - 1) : _NY * m]
        zT = yT[:2] - np.array([index.x1f, 0.0])
        res.extend(yT[2:4] + (P_T @ zT if P_T is not None else 0.0))
        for j in free_idx:
            res.append(
                _junction_condition(arcs[j], arcs[j + 1], am, index, yb[_NY * j : _NY * (j + 1)])
            )
        return np.asarray(res)

    tau0 = np.concatenate(([0.0], tj0, [T]))
    s_mesh = _initial_mesh(tau0)
    Y0 = np.vstack([guess(tau0[k] + (tau0[k + 1] - tau0[k]) * s_mesh) for k in range(m)])
    sol = solve_bvp(
        fun,
        bc,
        s_mesh,
        Y0,
        p=tj0[free_idx] if free_idx.size else None,
        fun_jac=fun_jac,
        tol=tol,
        max_nodes=_MAX_NODES,
    )
    if sol.status != 0:
        raise SolverError(
            f"canonical BVP of structure {structure_label(arcs)} failed: {sol.message}"
        )
    tau = times(sol.p if free_idx.size else _NO_P)

    def evaluate(t: Array) -> tuple[Array, Array, NDArray[np.intp]]:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        k = np.clip(np.searchsorted(tau, t, side="right") - 1, 0, m - 1)
        y = np.empty((_NY, t.size))
        u = np.empty(t.size)
        for j in range(m):
            sel = k == j
            if np.any(sel):
                s = (t[sel] - tau[j]) / (tau[j + 1] - tau[j])
                y[:, sel] = sol.sol(s)[_NY * j : _NY * (j + 1)]
                u[sel] = _control(arcs[j], am, index, y[3, sel])[0]
        return y, u, k

    jumps = []
    for j in range(m - 1):
        yj = sol.sol(np.array([1.0]))[_NY * j : _NY * (j + 1)]
        jumps.append(
            float(
                hamiltonian(arcs[j + 1], am, index, yj)[0] - hamiltonian(arcs[j], am, index, yj)[0]
            )
        )
    t_mesh = np.unique(np.concatenate([tau[k] + (tau[k + 1] - tau[k]) * sol.x for k in range(m)]))
    return FixedSolution(
        arcs=arcs,
        junctions=tau,
        S=float(sol.sol(np.array([1.0]))[_NY * (m - 1) + 4, 0]),
        evaluate=evaluate,
        t_mesh=t_mesh,
        rms_residual=float(np.max(sol.rms_residuals)),
        jumps=np.asarray(jumps),
    )


def _initial_mesh(tau: Array) -> Array:
    """A mesh on s in [0, 1] fine enough for every arc: uniform, plus each arc's graded times.

    In time, nodes are 0.02 s apart up to 10 s and geometric beyond (the creeping tail).
    """
    T = tau[-1]
    t_nodes = np.concatenate(
        (np.linspace(0.0, min(T, 10.0), 501), np.geomspace(min(T, 10.0), T, 200))
    )
    parts = [np.linspace(0.0, 1.0, 41)]
    for k in range(len(tau) - 1):
        inside = t_nodes[(t_nodes > tau[k]) & (t_nodes < tau[k + 1])]
        parts.append((inside - tau[k]) / (tau[k + 1] - tau[k]))
    s = np.unique(np.concatenate(parts))
    return s[np.concatenate(([True], np.diff(s) > 1e-9))]


def structure_label(arcs: Sequence[Arc]) -> str:
    """A short text form of a structure, e.g. '(+1, interior x2>0, interior x2<0)'."""
    sign = {1: "x2>0", -1: "x2<0"}
    return "(" + ", ".join(f"{a.control} {sign[a.branch]}" for a in arcs) + ")"
