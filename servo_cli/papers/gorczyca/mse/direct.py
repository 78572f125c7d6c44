"""A plain direct method for the same two problems, as an independent cross-check.

Direct multiple shooting: the control is piecewise constant on N intervals, the states s_k at
the interval boundaries are decision variables, and each interval is integrated by M steps of
the two-stage Radau IIA method (order 3, L-stable, so the stiff friction of Eq. 16 near x2 = 0
needs no tiny steps); the interval maps and their exact derivatives (tangent-linear recursion of
the stage equations) are computed for all intervals at once. The nonlinear programme, with the
continuity conditions s_{k+1} = Phi(s_k, u_k) as equality constraints and |u_k| <= 1 as bounds,
is solved by SLSQP (``scipy.optimize.minimize``). Nothing is shared with the structural solver but
the model (``servo_cli.papers.gorczyca.plants`` through ``AffineModel``): no adjoint, no
structure, no BVP.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy.optimize import minimize

from servo_cli.errors import SolverError
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.mse.lq import QuadraticIndex, tail_riccati
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

Array = NDArray[np.float64]

# Two-stage Radau IIA: nodes c = (1/3, 1), A below, weights b = last row of A (stiffly accurate).
_A = np.array([[5.0 / 12.0, -1.0 / 12.0], [3.0 / 4.0, 1.0 / 4.0]])
X2_BOUND = 10.0
"""|x2| [rad/s] of the quadratic problem's shooting states: 2.6 times the motor's top speed at
|u| = 1 (3.88 rad/s, where Eq. 16 gives dx2/dt = 0). Unbounded, SLSQP's trial points left the
range of Table 1's fit (x2 = 31.5 rad/s on a grid of 120 intervals), where Newton on the Radau
stage equations found no solution and the solve failed; the optimum never comes near it."""
_B = _A[1]


@dataclass(frozen=True)
class DirectSolution:
    """Result of the direct method.

    Attributes
    ----------
    t : numpy.ndarray
        Interval boundaries, shape (N + 1,) [s].
    x : numpy.ndarray
        States at the boundaries, shape (N + 1, 2).
    u : numpy.ndarray
        Control on each interval, shape (N,).
    T : float
        Horizon [s] (the minimum time for the time-optimal problem).
    S : float
        Objective: T, or Eq. (10) on [0, T] plus the tail value at T.
    t1 : float
        First switching time. Time-optimal problem: the time spent at u = +1, int (1 + u) / 2 dt,
        exact for a (+1, -1) bang-bang control whose switch falls inside an interval (there u_k
        is the average). Quadratic problem: the start of the first interval where u < 1.
    iterations : int
        SLSQP iterations.
    solve_time : float
        Wall-clock time [s].
    """

    t: Array
    x: Array
    u: Array
    T: float
    S: float
    t1: float
    iterations: int
    solve_time: float

    def to_frame(self, name: str = "") -> pd.DataFrame:
        """Return the solution as ``OptimalControl.to_frame`` does (no adjoint: a direct method
        has none); the control of interval k is given at its start, the last value repeated."""
        return pd.DataFrame(
            {
                "solution": name,
                "t [s]": self.t,
                "x1 [rad]": self.x[:, 0],
                "x2 [rad/s]": self.x[:, 1],
                "u [-]": np.append(self.u, self.u[-1]),
            }
        )


def _radau_intervals(
    am: AffineModel, index: QuadraticIndex | None, s: Array, u: Array, h: Array, M: int
) -> tuple[Array, Array, Array]:
    """Integrate N intervals (rows) by M Radau IIA steps; return end states, costs, derivatives.

    Returns x_end (N, 2), cost (N,) (0 without ``index``), and the derivatives d(x1, x2, cost)
    / d(x1_0, x2_0, u, h) as an (N, 3, 4) array.
    """
    n = s.shape[0]
    x1, x2 = s[:, 0].copy(), s[:, 1].copy()
    cost = np.zeros(n)
    D = np.zeros((n, 3, 4))
    D[:, 0, 0] = D[:, 1, 1] = 1.0
    hs = h / M
    for _ in range(M):
        X = np.stack((x2, x2), axis=1)  # stage values of x2, Newton from the current value

        def residual(X: Array, x2: Array = x2) -> tuple[Array, Array]:
            drag, ddrag, _ = am.drag(X, np.where(X < 0.0, -1, 1))
            F = am.gain * u[:, None] - drag
            return X - x2[:, None] - hs[:, None] * (F @ _A.T), ddrag

        r, ddrag = residual(X)
        for _newton in range(50):
            J = np.eye(2)[None] + hs[:, None, None] * _A[None] * ddrag[:, None, :]
            step = -np.einsum("nij,nj->ni", _inv2(J), r)
            # backtracking per row: drag has a kink at x2 = 0 where a full step can cycle
            alpha = np.ones(n)
            for _ in range(30):
                X_new = X + alpha[:, None] * step
                r_new, ddrag_new = residual(X_new)
                worse = np.linalg.norm(r_new, axis=1) > (1 - 1e-4 * alpha) * np.linalg.norm(
                    r, axis=1
                )
                worse &= np.linalg.norm(r, axis=1) > 1e-15
                if not np.any(worse):
                    break
                alpha = np.where(worse, 0.5 * alpha, alpha)
            X, r, ddrag = X_new, r_new, ddrag_new
            if np.max(np.abs(r)) < 1e-14 * (1.0 + np.max(np.abs(X))):
                break
        else:
            raise SolverError("direct method: Radau stage equations did not converge")
        br = np.where(X < 0.0, -1, 1)
        drag, ddrag, _ = am.drag(X, br)
        F = am.gain * u[:, None] - drag
        J = np.eye(2)[None] + hs[:, None, None] * _A[None] * ddrag[:, None, :]
        Jinv = _inv2(J)
        # tangent-linear: d X = J^-1 [1 dx2 + hs gain A 1 du + A F dhs], dhs = dh / M
        g_x2 = Jinv @ np.ones(2)
        g_u = Jinv @ (hs[:, None] * am.gain * (_A @ np.ones(2)))[..., None]
        g_h = Jinv @ ((F @ _A.T) / M)[..., None]
        dX = np.zeros((n, 2, 4))  # d X_j / d(x1_0, x2_0, u, h) through the previous state
        dX += g_x2[..., None] * D[:, 1, None, :]
        dX[:, :, 2] += g_u[..., 0]
        dX[:, :, 3] += g_h[..., 0]
        X1 = x1[:, None] + hs[:, None] * (X @ _A.T)
        dX1 = D[:, 0, None, :] + hs[:, None, None] * np.einsum("jk,nkp->njp", _A, dX)
        dX1[:, :, 3] += (X @ _A.T) / M
        if index is not None:
            e = X1 - index.x1f
            L = 0.5 * (index.q1 * e**2 + index.q2 * X**2 + index.R * u[:, None] ** 2)
            dL = index.q1 * e[..., None] * dX1 + index.q2 * X[..., None] * dX
            dL[:, :, 2] += index.R * u[:, None]
            cost = cost + hs * (L @ _B)
            D[:, 2] += hs[:, None] * np.einsum("j,njp->np", _B, dL)
            D[:, 2, 3] += (L @ _B) / M
        x1, x2 = X1[:, 1], X[:, 1]
        D[:, 0], D[:, 1] = dX1[:, 1], dX[:, 1]
    return np.column_stack((x1, x2)), cost, D


def _inv2(J: Array) -> Array:
    """Inverses of a stack of 2 x 2 matrices (N, 2, 2) in closed form (no LAPACK per matrix)."""
    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
    inv = np.empty_like(J)
    inv[:, 0, 0], inv[:, 1, 1] = J[:, 1, 1] / det, J[:, 0, 0] / det
    inv[:, 0, 1], inv[:, 1, 0] = -J[:, 0, 1] / det, -J[:, 1, 0] / det
    return inv


def _unpack(w: Array, N: int) -> tuple[Array, Array]:
    """Split decision variables into controls (N,) and boundary states s_1..s_N (N, 2)."""
    return w[:N], w[N : 3 * N].reshape(N, 2)


def direct_quadratic(
    model: LinearServo | NonlinearServo,
    index: QuadraticIndex,
    t_grid: Sequence[float],
    x0: Sequence[float] = (0.0, 0.0),
    M: int = 8,
    u_guess: Sequence[float] | None = None,
) -> DirectSolution:
    """Eq. (10) by direct multiple shooting on the grid ``t_grid`` (0 = t_0 < ... < t_N = T).

    The same problem as ``solve_quadratic``: the integral on [0, T] plus the value of the
    linearised tail at the target, (1/2) z(T)' P_s z(T) (branch of g from the sign of x2(T)).
    """
    start = time.perf_counter()
    am = AffineModel.of(model)
    t = np.asarray(t_grid, dtype=float)
    h = np.diff(t)
    N = h.size
    x0a = np.asarray(x0, dtype=float)
    xf = np.array([index.x1f, 0.0])
    u0 = np.asarray(u_guess, dtype=float) if u_guess is not None else np.full(N, 0.5)
    # initial states: simulate the guess
    s = np.empty((N + 1, 2))
    s[0] = x0a
    for k in range(N):
        s[k + 1] = _radau_intervals(am, None, s[k : k + 1], u0[k : k + 1], h[k : k + 1], M)[0][0]
    w0 = np.concatenate((u0, s[1:].ravel()))
    cache: dict[bytes, tuple] = {}

    def evaluate(w: Array) -> tuple:
        key = w.tobytes()
        if key not in cache:
            u, sb = _unpack(w, N)
            starts = np.vstack((x0a, sb[:-1]))
            cache.clear()
            cache[key] = (*_radau_intervals(am, index, starts, u, h, M), u, sb)
        return cache[key]

    def P_T(sb: Array) -> Array:
        return tail_riccati(am, index, -1 if sb[-1, 1] < 0.0 else 1)

    def objective(w: Array) -> float:
        _, cost, _, _, sb = evaluate(w)
        z = sb[-1] - xf
        return float(np.sum(cost) + 0.5 * z @ P_T(sb) @ z)

    def gradient(w: Array) -> Array:
        _, _, D, _, sb = evaluate(w)
        g = np.zeros_like(w)
        g[:N] = D[:, 2, 2]
        gs = np.zeros((N, 2))
        gs[:-1] = D[1:, 2, :2]
        gs[-1] = P_T(sb) @ (sb[-1] - xf)
        g[N:] = gs.ravel()
        return g

    def constraints(w: Array) -> Array:
        x_end, _, _, _, sb = evaluate(w)
        return (sb - x_end).ravel()

    def constraints_jac(w: Array) -> Array:
        _, _, D, _, _ = evaluate(w)
        Jc = np.zeros((2 * N, 3 * N))
        for k in range(N):
            rows = slice(2 * k, 2 * k + 2)
            Jc[rows, N + 2 * k : N + 2 * k + 2] = np.eye(2)
            Jc[rows, k] = -D[k, :2, 2]
            if k > 0:
                Jc[rows, N + 2 * (k - 1) : N + 2 * k] = -D[k, :2, :2]
        return Jc

    res = minimize(
        objective,
        w0,
        jac=gradient,
        method="SLSQP",
        bounds=[(-1.0, 1.0)] * N + [(None, None), (-X2_BOUND, X2_BOUND)] * N,
        constraints=[{"type": "eq", "fun": constraints, "jac": constraints_jac}],
        options={"maxiter": 500, "ftol": 1e-12},
    )
    if not res.success:
        raise SolverError(f"direct quadratic (SLSQP) failed: {res.message}")
    u, sb = _unpack(res.x, N)
    return DirectSolution(
        t=t,
        x=np.vstack((x0a, sb)),
        u=u,
        T=float(t[-1]),
        S=float(res.fun),
        t1=_first_switch(t, u),
        iterations=int(res.nit),
        solve_time=time.perf_counter() - start,
    )


def direct_time_optimal(
    model: LinearServo | NonlinearServo,
    x1f: float,
    x2f: float = 0.0,
    x0: Sequence[float] = (0.0, 0.0),
    N: int = 40,
    M: int = 8,
    T_guess: float = 2.5,
) -> DirectSolution:
    """Minimum time from x0 to (x1f, x2f), |u| <= 1, by direct multiple shooting.

    N equal intervals of length T / N, T a decision variable; the objective is T.
    """
    start = time.perf_counter()
    am = AffineModel.of(model)
    x0a, xf = np.asarray(x0, dtype=float), np.array([x1f, x2f])
    k_half = N // 2
    u0 = np.where(np.arange(N) < k_half, 1.0, -1.0)
    h0 = np.full(N, T_guess / N)
    s = np.empty((N + 1, 2))
    s[0] = x0a
    for k in range(N):
        s[k + 1] = _radau_intervals(am, None, s[k : k + 1], u0[k : k + 1], h0[k : k + 1], M)[0][0]
    w0 = np.concatenate((u0, s[1:].ravel(), [T_guess]))
    cache: dict[bytes, tuple] = {}

    def evaluate(w: Array) -> tuple:
        key = w.tobytes()
        if key not in cache:
            u, sb = _unpack(w[:-1], N)
            starts = np.vstack((x0a, sb[:-1]))
            cache.clear()
            cache[key] = (*_radau_intervals(am, None, starts, u, np.full(N, w[-1] / N), M), u, sb)
        return cache[key]

    def constraints(w: Array) -> Array:
        x_end, _, _, _, sb = evaluate(w)
        return np.concatenate(((sb - x_end).ravel(), sb[-1] - xf))

    def constraints_jac(w: Array) -> Array:
        _, _, D, _, _ = evaluate(w)
        Jc = np.zeros((2 * N + 2, 3 * N + 1))
        for k in range(N):
            rows = slice(2 * k, 2 * k + 2)
            Jc[rows, N + 2 * k : N + 2 * k + 2] = np.eye(2)
            Jc[rows, k] = -D[k, :2, 2]
            Jc[rows, -1] = -D[k, :2, 3] / N
            if k > 0:
                Jc[rows, N + 2 * (k - 1) : N + 2 * k] = -D[k, :2, :2]
        Jc[2 * N :, 3 * N - 2 : 3 * N] = np.eye(2)
        return Jc

    grad = np.zeros_like(w0)
    grad[-1] = 1.0
    res = minimize(
        lambda w: float(w[-1]),
        w0,
        jac=lambda w: grad,
        method="SLSQP",
        bounds=[(-1.0, 1.0)] * N + [(None, None)] * (2 * N) + [(0.1, None)],
        constraints=[{"type": "eq", "fun": constraints, "jac": constraints_jac}],
        options={"maxiter": 500, "ftol": 1e-14},
    )
    if not res.success:
        raise SolverError(f"direct time-optimal (SLSQP) failed: {res.message}")
    u, sb = _unpack(res.x[:-1], N)
    T = float(res.x[-1])
    t = np.linspace(0.0, T, N + 1)
    return DirectSolution(
        t=t,
        x=np.vstack((x0a, sb)),
        u=u,
        T=T,
        S=T,
        t1=float(np.sum(np.diff(t) * (1.0 + u) / 2)),
        iterations=int(res.nit),
        solve_time=time.perf_counter() - start,
    )


def _first_switch(t: Array, u: Array) -> float:
    """Start of the first interval where u leaves its first bound (resolution: one interval)."""
    first = np.sign(u[0]) or 1.0
    k = int(np.argmax(np.abs(u - first) > 1e-6))
    return float(t[k])
