"""Quadratic-optimal control of paper A, Sec. 3.5: LQ gain, saturated LQ, optimal bounded control.

Index, Eq. (10): S = (1/2) int_0^inf (q1 (x1 - x1f)^2 + q2 x2^2 + R u^2) dt, q1 = 50, q2 = 1,
R = 240, x0 = 0. Models: dx1 = x2, dx2 = beta u - phi(x2)
(``servo_cli.papers.gorczyca.mse.dynamics``).

Hamiltonian and adjoint (derived here; u maximises H):
H = psi1 x2 + psi2 (beta u - phi(x2)) - (q1/2) (x1 - x1f)^2 - (1/2) (q2 x2^2 + R u^2),
psi1' = -dH/dx1 = q1 (x1 - x1f), psi2' = -dH/dx2 = -psi1 + phi'(x2) psi2 + q2 x2, and
u = sat((beta / R) psi2). With beta = c, q1 = 50, q2 = 1 these are the equations printed in
Sec. 3.5 of paper A, with one difference: the printed H has ``psi2 c (u - g(x2))`` with the
discontinuous g of Eqs. (6)-(8), whereas the model is Eq. (16) and the printed adjoint
differentiates the smoothed (2/pi) g |arctan(alpha x2)|; H must carry the smoothed form for the
two to agree (it is used so here). The printed psi1' = 50 (x1 - x1f) (sign) and the "+ x2" term of
psi2' both check out against -dH/dx; -25 (x1 - x1f)^2 - (1/2)(x2^2 + R u^2) in H is -L of Eq. (10)
with its factor 1/2, and dH/du = c psi2 - R u = 0 gives the printed interior control (c/R) psi2.

The infinite integral is split at a horizon T: [0, T] is integrated along the solution, the rest
is the value of the linearisation at the target on the branch of g the solution ends on
(``tail_integrals``, ``tail_value``); ``solve_quadratic`` imposes it as psi(T) = -P_s (x(T) - xf).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_bvp, solve_ivp
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from servo_cli.errors import SolverError
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.mse.solution import (
    BANG_MINUS,
    BANG_PLUS,
    INTERIOR,
    Arc,
    OptimalControl,
)
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

Array = NDArray[np.float64]
Model = LinearServo | NonlinearServo


@dataclass(frozen=True)
class QuadraticIndex:
    """The weights of S = (1/2) int (q1 (x1 - x1f)^2 + q2 x2^2 + R u^2) dt, Eq. (10), paper A.

    Attributes
    ----------
    x1f : float
        Target angle [rad], Eq. (9).
    q1, q2, R : float
        Weights of the angle error, the velocity and the control (50, 1 and 240 in paper A).
    """

    x1f: float
    q1: float
    q2: float
    R: float

    def S_of(self, integrals: ArrayLike) -> float:
        """Return S from the integrals (int (x1 - x1f)^2, int x2^2, int u^2) dt."""
        ie, iv, iu = np.asarray(integrals, dtype=float)
        return float(0.5 * (self.q1 * ie + self.q2 * iv + self.R * iu))

    def L(self, x1: ArrayLike, x2: ArrayLike, u: ArrayLike) -> Array:
        """Return the integrand (1/2)(q1 (x1 - x1f)^2 + q2 x2^2 + R u^2) of Eq. (10)."""
        x1, x2, u = (np.asarray(v, dtype=float) for v in (x1, x2, u))
        return 0.5 * (self.q1 * (x1 - self.x1f) ** 2 + self.q2 * x2**2 + self.R * u**2)


def lq_gain(a: float, b: float, index: QuadraticIndex) -> tuple[Array, Array]:
    """LQ gain of the linear model, Eqs. (2)-(3), for Eq. (10) with the bounds neglected.

    Solves A'P + PA - P B R^-1 B' P + Q = 0 (``scipy.linalg.solve_continuous_are``) for
    A = [[0, 1], [0, a]], B = [0, b]', Q = diag(q1, q2); K = R^-1 B' P and u = -K (x - xf)
    (the factor 1/2 of Eq. 10 scales P's cost but not K). Paper A: K = [0.4564 0.3569].

    Returns
    -------
    K : numpy.ndarray
        Gain, shape (2,).
    P : numpy.ndarray
        Riccati solution, shape (2, 2); the LQ cost from z0 = x0 - xf is (1/2) z0' P z0.
    """
    A = np.array([[0.0, 1.0], [0.0, a]])
    B = np.array([[0.0], [b]])
    P = solve_continuous_are(A, B, np.diag([index.q1, index.q2]), np.array([[index.R]]))
    return (B.T @ P / index.R).ravel(), P


def tail_integrals(
    am: AffineModel, index: QuadraticIndex, z: Array, branch: int, K: Array | None = None
) -> Array:
    """Integrals (int e^2, int x2^2, int u^2) dt of the tail from the state error z = x - xf.

    The model is linearised at the target on the given branch of g (phi'(0+) and phi'(0-)
    differ), A = [[0, 1], [0, -phi'(0)]], B = [0, beta]', and closed by u = -K z (``K``, or the
    optimal gain of the linearisation from the Riccati equation). With the Gramian W of
    A_K W + W A_K' + z z' = 0 (A_K = A - B K): int e^2 = W11, int x2^2 = W22, int u^2 = K W K'.
    The linearisation holds once alpha |x2| << 1.
    """
    d = float(am.phi(0.0, branch)[1])
    A = np.array([[0.0, 1.0], [0.0, -d]])
    B = np.array([[0.0], [am.beta]])
    if K is None:
        K = (B.T @ tail_riccati(am, index, branch) / index.R).ravel()
    Kr = np.asarray(K, dtype=float).reshape(1, 2)
    W = solve_continuous_lyapunov(A - B @ Kr, -np.outer(z, z))
    return np.array([W[0, 0], W[1, 1], (Kr @ W @ Kr.T)[0, 0]])


def tail_value(
    am: AffineModel, index: QuadraticIndex, z: Array, branch: int, K: Array | None = None
) -> float:
    """Estimate of the cost of Eq. (10) beyond the horizon, from ``tail_integrals``."""
    return index.S_of(tail_integrals(am, index, z, branch, K))


@dataclass(frozen=True)
class ClosedLoop:
    """A continuous-time closed-loop trajectory and its cost.

    Attributes
    ----------
    t, x, u : numpy.ndarray
        Times (K,), states (K, 2) and controls (K,).
    S : float
        Eq. (10) integrated on [0, T].
    remainder : float
        ``tail_value`` estimate of the integral beyond T.
    T : float
        Horizon [s].
    integrals : numpy.ndarray
        (int (x1 - x1f)^2, int x2^2, int u^2) dt on [0, infinity): on [0, T] plus the tail.
    """

    t: Array
    x: Array
    u: Array
    S: float
    remainder: float
    T: float
    integrals: Array


def simulate_lq(
    model: Model, K: Sequence[float], index: QuadraticIndex, T: float, x0: Sequence[float] = (0, 0)
) -> ClosedLoop:
    """Simulate u = sat(-K (x - xf)) on a model (Sec. 3.5, paper A) and integrate Eq. (10).

    Continuous time (no sampling), LSODA with rtol 1e-11 (the friction of Eq. 16 makes the
    creeping tail near the target stiff); the integrals of Eq. (10) are extra states.
    """
    am = AffineModel.of(model)
    k1, k2 = float(K[0]), float(K[1])

    def ctrl(x1: Array, x2: Array) -> Array:
        return np.clip(-(k1 * (x1 - index.x1f) + k2 * x2), -1.0, 1.0)

    def rhs(_t: float, y: Array) -> list[float]:
        u = float(ctrl(y[0], y[1]))
        f = model.rhs(y[None, :2], np.array([u]))[0]
        return [f[0], f[1], (y[0] - index.x1f) ** 2, y[1] ** 2, u * u]

    sol = solve_ivp(rhs, (0.0, T), [*x0, 0.0, 0.0, 0.0], method="LSODA", rtol=1e-11, atol=1e-13)
    if sol.status != 0:
        raise SolverError(f"saturated-LQ simulation failed: {sol.message}")
    x = sol.y[:2].T
    z = x[-1] - np.array([index.x1f, 0.0])
    tail = tail_integrals(am, index, z, -1 if x[-1, 1] < 0.0 else 1, K=np.array([k1, k2]))
    return ClosedLoop(
        t=sol.t,
        x=x,
        u=ctrl(x[:, 0], x[:, 1]),
        S=index.S_of(sol.y[2:, -1]),
        remainder=index.S_of(tail),
        T=T,
        integrals=sol.y[2:, -1] + tail,
    )


def cost(
    t: ArrayLike, x: ArrayLike, u: ArrayLike, index: QuadraticIndex, hold: bool = True
) -> float:
    """Eq. (10) on a sampled trajectory: trapezoidal rule for the states, u held or trapezoidal.

    With ``hold`` the control is the zero-order hold of the samples (u[k] on [t[k], t[k+1]), as the
    rig applies it), so its term is exact; otherwise all terms use the trapezoidal rule.
    """
    t, x, u = (np.asarray(v, dtype=float) for v in (t, x, u))
    h = np.diff(t)
    state = 0.5 * (index.q1 * (x[:, 0] - index.x1f) ** 2 + index.q2 * x[:, 1] ** 2)
    ctrl = 0.5 * index.R * u**2
    s = np.sum(h * 0.5 * (state[1:] + state[:-1]))
    s += np.sum(h * ctrl[:-1]) if hold else np.sum(h * 0.5 * (ctrl[1:] + ctrl[:-1]))
    return float(s)


# ---------------------------------------------------------------------------------------------
# Fixed-structure solver: the canonical boundary-value problem of a structure of arcs.
# ---------------------------------------------------------------------------------------------

_NY = 5  # per arc: x1, x2, psi1, psi2 and the running cost S(t)
_X2_SIGN_TOL = 1e-9  # relative to max |x2|: smaller wrong-sign velocities are rounding
_T_CONTINUATION = 10.0  # horizon [s] of the alpha homotopy (free end)
_TOL_CONTINUATION = 1e-6  # collocation tolerance of the homotopy levels
_MAX_NODES = 40_000  # per stacked system; memory grows as nodes x (5 arcs)^2
_NO_P = np.zeros(0)  # solve_bvp calls fun(x, y) without p when no junction time is free


def _control(arc: Arc, am: AffineModel, index: QuadraticIndex, psi2: Array) -> tuple[Array, float]:
    """u on an arc and du/dpsi2: the bound on a bang arc, (beta / R) psi2 on an interior arc."""
    if arc.control == INTERIOR:
        return am.beta * psi2 / index.R, am.beta / index.R
    return np.full_like(psi2, arc.u_bang), 0.0


def _canonical(arc: Arc, am: AffineModel, index: QuadraticIndex, y: Array) -> tuple[Array, Array]:
    """Right-hand side F (5, N) of the state, adjoint and cost equations and dF/dy (5, 5, N)."""
    x1, x2, p1, p2 = y[0], y[1], y[2], y[3]
    u, du = _control(arc, am, index, p2)
    phi, dphi, d2phi = am.phi(x2, arc.branch)
    e = x1 - index.x1f
    F = np.vstack(
        (
            x2,
            am.beta * u - phi,
            index.q1 * e,
            -p1 + dphi * p2 + index.q2 * x2,
            index.L(x1, x2, u),
        )
    )
    J = np.zeros((_NY, _NY, y.shape[1]))
    J[0, 1] = 1.0
    J[1, 1], J[1, 3] = -dphi, am.beta * du
    J[2, 0] = index.q1
    J[3, 1], J[3, 2], J[3, 3] = d2phi * p2 + index.q2, -1.0, dphi
    J[4, 0], J[4, 1], J[4, 3] = index.q1 * e, index.q2 * x2, index.R * u * du
    return F, J


def _junction_condition(
    left: Arc, right: Arc, am: AffineModel, index: QuadraticIndex, y: Array
) -> float:
    """The condition that fixes a free junction time, at the junction state y (5,).

    dS/dt_j = H(t_j+) - H(t_j-) (the exact adjoint gradient) must vanish. Between a bang arc u_b
    and an interior arc the jump is (R/2) (u_I - u_b)^2, a double root, so the equivalent simple
    condition (beta / R) psi2 = u_b (u continuous) is used; between two opposite bang arcs the
    jump is 2 beta psi2 u^-, so psi2 = 0. Where the control is the same on both sides the junction
    is a crossing of x2 = 0 (branch change of g): x2 = 0.
    """
    if left.control == right.control:
        return y[1]
    if INTERIOR in (left.control, right.control):
        bang = right if left.control == INTERIOR else left
        return am.beta * y[3] / index.R - bang.u_bang
    return y[3]


def hamiltonian(arc: Arc, am: AffineModel, index: QuadraticIndex, y: Array) -> Array:
    """H = psi1 x2 + psi2 (beta u - phi(x2)) - L on an arc, for y rows (x1, x2, psi1, psi2)."""
    u, _ = _control(arc, am, index, y[3])
    return y[2] * y[1] + y[3] * (am.beta * u - am.phi(y[1], arc.branch)[0]) - index.L(y[0], y[1], u)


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
    evaluate: Callable[[Array], tuple[Array, Array, Array]]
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
        raise SolverError(f"canonical BVP of structure {_label(arcs)} failed: {sol.message}")
    tau = times(sol.p if free_idx.size else _NO_P)

    def evaluate(t: Array) -> tuple[Array, Array, Array]:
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


def _label(arcs: Sequence[Arc]) -> str:
    """A short text form of a structure, e.g. '(+1, interior x2>0, interior x2<0)'."""
    sign = {1: "x2>0", -1: "x2<0"}
    return "(" + ", ".join(f"{a.control} {sign[a.branch]}" for a in arcs) + ")"


# ---------------------------------------------------------------------------------------------
# Structural loop.
# ---------------------------------------------------------------------------------------------


def solve_quadratic(
    model: Model,
    index: QuadraticIndex,
    T: float = 30.0,
    x0: Sequence[float] = (0.0, 0.0),
    tol_u: float = 1e-6,
    tol_bvp: float = 1e-7,
    max_iter: int = 12,
    alpha_path: Sequence[float] = (10.0, 30.0, 100.0, 300.0),
) -> OptimalControl:
    """Optimal bounded control for Eq. (10) by structural evolution (Sec. 3.5, paper A).

    The infinite horizon of Eq. (10) is split at T: the integral on [0, T] is computed exactly,
    the rest is the value of the linearisation at the target on the branch of g the solution ends
    on (``tail_value``), through the terminal condition psi(T) = -P_s (x(T) - xf). Near the target
    the motor creeps at |x2| ~ 1e-5 rad/s, far inside the linear range of the arctan smoothing
    (alpha |x2| << 1), so the split is harmless: S + remainder changes by < 1e-8 between T = 20 s
    and T = 100 s (tests/test_optimal.py). A free end psi(T) = 0 instead would need T ~ 1000 s, the
    time constant of the creep being ~100 s.

    Starts from the structure of the saturated LQ control (``_lq_start``) and repeats: solve the
    canonical BVP of the structure (``solve_structure``; its junction times satisfy dS/dt_j = 0),
    then check along the solution the maximum condition u = sat((beta / R) psi2) and, on the
    nonlinear model, that x2 keeps the sign of each arc's branch of g. The worst violation of the
    maximum condition is repaired first: where (beta / R) |psi2| > 1 on an interior arc a bang arc
    sgn(psi2) is inserted over that interval; where it is < 1 on a bang arc, that part becomes
    interior. Then a velocity-sign violation: the arc is split where x2 crosses zero. The previous
    solution is the next guess.

    On the nonlinear model the loop runs first for the smoother models alpha in ``alpha_path``
    (those below the model's alpha, Eq. 16), then for the model itself, on a 10 s horizon with a
    free end, and last on the requested problem; each level starts from the previous level's
    structure and solution. Newton's method on the canonical equations does not converge from the
    LQ guess at alpha = 1000, where friction switches within |x2| ~ 1e-3 rad/s, but follows this
    homotopy. Only the last level is the result.

    Residuals reported: ``max_condition`` max |u - sat((beta / R) psi2)|; ``collocation`` the
    largest relative collocation residual; ``hamiltonian`` max |H(t) - H(0)| (H is constant on an
    optimal solution of this autonomous problem, and 0 for the infinite horizon); ``H_0`` = H(0);
    ``junction_jump`` max |H(t_j+) - H(t_j-)|; ``branch`` max over arcs of -(branch) x2 (> 0 if x2
    has the wrong sign).

    Raises
    ------
    SolverError
        If the BVP fails or the maximum principle is not met in ``max_iter`` iterations.
    """
    start = time.perf_counter()
    am = AffineModel.of(model)
    levels: list[tuple[Model, float, bool]] = [(model, T, True)]
    if isinstance(model, NonlinearServo):
        T0 = min(T, _T_CONTINUATION)
        path = [replace(model, alpha=a) for a in alpha_path if a < model.alpha] + [model]
        levels = [(m, T0, False) for m in path] + levels
    guess, arcs, junctions = _lq_start(levels[0][0], index, levels[0][1], x0)
    history: list[str] = []
    it = 0
    T_prev = levels[0][1]
    for level, T_level, tail in levels:
        prefix = (
            ""
            if len(levels) == 1
            else (f"alpha = {level.alpha:g}, T = {T_level:g} s{' + tail' if tail else ''}: ")
        )
        if T_level > T_prev:
            guess = _extend_guess(guess, AffineModel.of(level), index, arcs[-1].branch, T_prev)
        T_prev = T_level
        for _ in range(max_iter):
            it += 1
            P_T = tail_riccati(AffineModel.of(level), index, arcs[-1].branch) if tail else None
            sol = solve_structure(
                level,
                index,
                arcs,
                junctions,
                guess,
                T_level,
                x0,
                tol=tol_bvp if tail else _TOL_CONTINUATION,
                P_T=P_T,
            )
            guess = _as_guess(sol)
            durations = np.diff(sol.junctions)
            if np.any(durations <= 1e-9 * T_level):
                j = int(np.argmin(durations))
                history.append(f"{prefix}{_label(arcs)}: arc {j} shrank to zero; dropped")
                keep = [i for i in range(len(arcs)) if i != j]
                arcs, junctions = _merge(
                    [arcs[i] for i in keep],
                    [float(v) for v in np.delete(sol.junctions[1:-1], min(j, len(arcs) - 2))],
                )
                continue
            t_chk = _check_grid(sol)
            y, u, k = sol.evaluate(t_chk)
            u_mp = np.clip(am.beta * y[3] / index.R, -1.0, 1.0)
            viol = np.abs(u - u_mp)
            branch = np.array([arcs[j].branch for j in k]) if am.has_branches else np.zeros(k.size)
            wrong_sign = -branch * y[1]
            sign_tol = _X2_SIGN_TOL * np.max(np.abs(y[1]))
            label = _label(arcs)
            change = None
            if viol.max() > tol_u:
                change = _repair_maximum_condition(
                    arcs,
                    sol.junctions,
                    t_chk,
                    viol > tol_u,
                    k,
                    int(np.argmax(viol)),
                    am.beta * y[3] / index.R,
                )
                what = f"max |u - sat(beta psi2 / R)| = {viol.max():.2e}"
            elif wrong_sign.max() > sign_tol:
                i = int(np.argmax(wrong_sign > sign_tol))
                change = _split_at_crossing(arcs, sol.junctions, t_chk, y[1], i, int(k[i]))
                what = f"x2 changes sign inside arc {k[i]} near t = {t_chk[i]:.4f} s"
            if change is None:
                history.append(
                    f"{prefix}{label}: maximum principle holds (max violation {viol.max():.1e})"
                )
                break
            arcs, junctions = change
            history.append(f"{prefix}{label}: {what}; next {_label(arcs)}")
        else:
            raise SolverError(
                f"quadratic structural loop: maximum principle not met in {max_iter} iterations "
                f"(last: {history[-1]})"
            )
        junctions = list(sol.junctions[1:-1])
    return _result(model, index, sol, t_chk, y, u, u_mp, wrong_sign, it, history, start)


def tail_riccati(am: AffineModel, index: QuadraticIndex, branch: int) -> Array:
    """Riccati solution of the linearisation at the target on a branch (see ``tail_value``)."""
    d = float(am.phi(0.0, branch)[1])
    A = np.array([[0.0, 1.0], [0.0, -d]])
    B = np.array([[0.0], [am.beta]])
    return solve_continuous_are(A, B, np.diag([index.q1, index.q2]), np.array([[index.R]]))


def _extend_guess(
    guess: Callable[[Array], Array],
    am: AffineModel,
    index: QuadraticIndex,
    branch: int,
    T_prev: float,
) -> Callable[[Array], Array]:
    """Extend a guess beyond T_prev by the optimal linearised tail z' = (A - B K) z, psi = -P z."""
    P = tail_riccati(am, index, branch)
    d = float(am.phi(0.0, branch)[1])
    A_cl = np.array(
        [[0.0, 1.0], [-(am.beta**2) * P[0, 1] / index.R, -d - am.beta**2 * P[1, 1] / index.R]]
    )
    xf = np.array([index.x1f, 0.0])
    y_end = guess(np.array([T_prev]))[:, 0]
    w, V = np.linalg.eig(A_cl)
    c0 = np.linalg.solve(V, y_end[:2] - xf)

    def extended(t: Array) -> Array:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        y = guess(np.minimum(t, T_prev)).copy()
        late = t > T_prev
        z = np.real(V @ (c0[:, None] * np.exp(np.outer(w, t[late] - T_prev))))
        y[0, late], y[1, late] = z[0] + xf[0], z[1]
        y[2:4, late] = -(P @ z)
        y[4, late] = y_end[4]
        return y

    return extended


def _lq_start(
    model: Model, index: QuadraticIndex, T: float, x0: Sequence[float]
) -> tuple[Callable[[Array], Array], list[Arc], list[float]]:
    """Initial structure and guess from the saturated LQ control u = sat(-K z), psi = -P z.

    K and P are those of a linear model: the linear model itself, or for Eq. (16) the model
    dx2 = a x2 + c u with a the slope of the least-squares line through phi on [0.05, 3] rad/s.
    The first structure is that of the saturated LQ control (bang arcs where it saturates,
    interior arcs elsewhere), the simplest one compatible with the bounds; its switching times
    and the trajectory are only a starting point for the Newton iterations of the BVP.
    """
    am = AffineModel.of(model)
    if isinstance(model, LinearServo):
        a = model.a
    else:
        v = np.linspace(0.05, 3.0, 60)
        a = -float(np.polyfit(v, am.phi(v, 1)[0], 1)[0])
    K, P = lq_gain(a, am.beta, index)
    xf = np.array([index.x1f, 0.0])

    def u_sat(y: Array) -> Array:
        return np.clip(-(K @ (y[:2] - xf.reshape(2, *([1] * (y.ndim - 1))))), -1.0, 1.0)

    def rhs(_t: float, y: Array) -> list[float]:
        u = float(u_sat(y))
        f = model.rhs(y[None, :2], np.array([u]))[0]
        return [f[0], f[1], float(index.L(y[0], y[1], u))]

    sol = solve_ivp(
        rhs, (0.0, T), [*x0, 0.0], method="LSODA", rtol=1e-8, atol=1e-10, dense_output=True
    )
    t = np.linspace(0.0, min(T, 20.0), 20_001)
    kind = np.round(u_sat(sol.sol(t))).astype(int) * (np.abs(u_sat(sol.sol(t))) >= 1.0)
    change = np.flatnonzero(np.diff(kind)) + 1
    branch = 1 if index.x1f >= x0[0] or not am.has_branches else -1
    label = {1: BANG_PLUS, -1: BANG_MINUS, 0: INTERIOR}
    arcs = [Arc(label[int(kind[i])], branch) for i in np.concatenate(([0], change))]
    if arcs[-1].control != INTERIOR:
        arcs.append(Arc(INTERIOR, branch))
        change = np.append(change, t.size - 1)

    def guess(tt: Array) -> Array:
        y = sol.sol(tt)
        psi = -(P @ (y[:2] - xf[:, None]))
        return np.vstack((y[0], y[1], psi[0], psi[1], y[2]))

    return guess, arcs, [float(t[i]) for i in change]


def _as_guess(sol: FixedSolution) -> Callable[[Array], Array]:
    """A guess function from a previous fixed-structure solution."""
    return lambda t: sol.evaluate(t)[0]


def _check_grid(sol: FixedSolution) -> Array:
    """Times at which the maximum principle is checked: the mesh and its midpoints."""
    t = sol.t_mesh
    return np.unique(np.concatenate((t, 0.5 * (t[1:] + t[:-1]))))


def _repair_maximum_condition(arcs, junctions, t, bad, k, i_worst, w):
    """Insert a bang arc (or an interior one) over the violating interval around ``i_worst``."""
    j = int(k[i_worst])
    lo = hi = int(i_worst)
    while lo > 0 and bad[lo - 1] and k[lo - 1] == j:
        lo -= 1
    while hi < t.size - 1 and bad[hi + 1] and k[hi + 1] == j:
        hi += 1
    ta, tb = max(t[lo], junctions[j]), min(t[hi], junctions[j + 1])
    old = arcs[j]
    if old.control == INTERIOR:
        new = Arc(BANG_PLUS if w[i_worst] > 0 else BANG_MINUS, old.branch)
    else:
        new = Arc(INTERIOR, old.branch)
    pieces, cuts = [], []
    if ta > junctions[j] + 1e-9:
        pieces.append(old)
        cuts.append(ta)
    pieces.append(new)
    if tb < junctions[j + 1] - 1e-9:
        cuts.append(tb)
        pieces.append(old)
    new_arcs = [*arcs[:j], *pieces, *arcs[j + 1 :]]
    new_junctions = [*junctions[1 : j + 1], *cuts, *junctions[j + 1 : -1]]
    return _merge(new_arcs, new_junctions)


def _split_at_crossing(arcs, junctions, t, x2, i, j):
    """Split arc j where x2 crosses zero between samples i - 1 and i (the first of wrong sign)."""
    tc = t[i - 1] - x2[i - 1] * (t[i] - t[i - 1]) / (x2[i] - x2[i - 1])
    tc = float(np.clip(tc, junctions[j] + 1e-9, junctions[j + 1] - 1e-9))
    old = arcs[j]
    new_arcs = [*arcs[:j], old, Arc(old.control, -old.branch), *arcs[j + 1 :]]
    new_junctions = [*junctions[1 : j + 1], tc, *junctions[j + 1 : -1]]
    return new_arcs, new_junctions


def _merge(arcs, junctions):
    """Merge consecutive identical arcs and drop zero-length ones."""
    out_a, out_j = [arcs[0]], []
    for arc, tj in zip(arcs[1:], junctions, strict=True):
        if arc == out_a[-1]:
            continue
        if out_j and tj - out_j[-1] < 1e-9:
            out_a[-1] = arc
            out_j[-1] = tj
            continue
        out_a.append(arc)
        out_j.append(tj)
    return out_a, out_j


def _result(model, index, sol, t, y, u, u_mp, wrong_sign, it, history, start) -> OptimalControl:
    """Assemble the OptimalControl of a converged structure."""
    am = AffineModel.of(model)
    H = np.empty(t.size)
    _, _, k = sol.evaluate(t)
    for j, arc in enumerate(sol.arcs):
        sel = k == j
        H[sel] = hamiltonian(arc, am, index, y[:, sel])
    T = float(sol.junctions[-1])
    z = np.array([y[0, -1] - index.x1f, y[1, -1]])
    residuals = {
        "max_condition": float(np.max(np.abs(u - u_mp))),
        "collocation": sol.rms_residual,
        "hamiltonian": float(np.max(np.abs(H - H[0]))),
        "H_0": float(H[0]),
        "junction_jump": float(np.max(np.abs(sol.jumps), initial=0.0)),
        "branch": float(max(np.max(wrong_sign), 0.0)),
    }
    branch = sol.arcs[-1].branch
    integrals = _integrals(sol, index) + tail_integrals(am, index, z, branch)
    return OptimalControl(
        problem="quadratic",
        arcs=sol.arcs,
        switching_times=tuple(float(v) for v in sol.junctions[1:-1]),
        T=T,
        S=sol.S,
        t=t,
        x=y[:2].T.copy(),
        u=u,
        psi=y[2:4].T.copy(),
        residuals=residuals,
        iterations=it,
        history=tuple(history),
        solve_time=time.perf_counter() - start,
        remainder=tail_value(am, index, z, branch),
        integrals=tuple(float(v) for v in integrals),
        _u_of_t=lambda tt: sol.evaluate(tt)[1],
    )


def _integrals(sol: FixedSolution, index: QuadraticIndex) -> Array:
    """(int (x1 - x1f)^2, int x2^2, int u^2) dt on [0, T]: 4-point Gauss on each mesh interval.

    The collocation solution is a cubic spline on the mesh, so the integrands are polynomials of
    degree 6 per interval, integrated exactly by the 4-point rule.
    """
    nodes, weights = np.polynomial.legendre.leggauss(4)
    a, b = sol.t_mesh[:-1], sol.t_mesh[1:]
    t = (0.5 * (a + b))[:, None] + (0.5 * (b - a))[:, None] * nodes[None, :]
    y, u, _ = sol.evaluate(t.ravel())
    f = np.vstack(((y[0] - index.x1f) ** 2, y[1] ** 2, u**2)).reshape(3, *t.shape)
    return np.einsum("kij,j,i->k", f, weights, 0.5 * (b - a))


# ---------------------------------------------------------------------------------------------
# Readings of Eq. (10): which units or weights do the paper's S values correspond to?
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Reading:
    """A reading of the units and weights of Eq. (10).

    S = factor * int (q1 (k_x (x1 - x1f))^2 + q2 (k_x x2)^2 + R (k_u u)^2) dt: ``factor`` 1/2 as
    printed or 1, ``k_x`` converts the angles (1 for rad, 180/pi for degrees, n for the motor
    shaft), ``k_u`` the control (1 for the scaled u of Eq. 1, vmax for volts).
    """

    name: str
    factor: float = 0.5
    k_x: float = 1.0
    k_u: float = 1.0

    def S(self, index: QuadraticIndex, integrals: Sequence[float]) -> float:
        """Return S under this reading from (int e^2, int x2^2, int u^2) dt."""
        ie, iv, iu = integrals
        kx2 = self.k_x**2
        return self.factor * (
            index.q1 * kx2 * ie + index.q2 * kx2 * iv + index.R * self.k_u**2 * iu
        )


def standard_readings(vmax: float, n: float) -> tuple[Reading, ...]:
    """The readings compared with paper A's S_lq = 13341.2 and S_opt = 12465.24 (Sec. 3.5).

    ``vmax`` (8 V) and the gear ratio ``n`` (30) of Sec. 2.1 give the volt and motor-shaft units.
    Eq. (10) as printed gives S_lq = 435.67, S_opt = 423.27 (ratio 1.0293) with c = 2.99, 31 times
    less than the paper. Only "u in volts, no factor 1/2" reaches the paper's magnitude: 14413 and
    13619 (ratio 1.0584) with c = 2.99, 14512 and 13539 (ratio 1.0718 against the paper's 1.0703)
    with c = 3.05, the value that reproduces Sec. 3.2; both levels then sit 8 % above the paper's
    (factors 0.919 and 0.921), an unexplained common scale. Degrees or motor-shaft angles make
    S 70 to 2500 times too large and the ratio 1.020.
    """
    deg = 180.0 / np.pi
    return (
        Reading("Eq. (10) as printed"),
        Reading("no factor 1/2", factor=1.0),
        Reading(f"u in volts (v = {vmax:g} u)", k_u=vmax),
        Reading(f"u in volts (v = {vmax:g} u), no factor 1/2", factor=1.0, k_u=vmax),
        Reading("angles in degrees", k_x=deg),
        Reading("angles in degrees, no factor 1/2", factor=1.0, k_x=deg),
        Reading(f"motor-shaft angles (n = {n:g})", k_x=n),
        Reading(f"motor-shaft angles (n = {n:g}), u in volts, no factor 1/2", 1.0, n, vmax),
    )


def readings_table(
    index: QuadraticIndex,
    lq_integrals: Sequence[float],
    opt_integrals: Sequence[float],
    readings: Sequence[Reading],
) -> list[dict[str, float | str]]:
    """S_lq, S_opt and S_lq / S_opt under each reading, for the same two trajectories.

    The trajectories are those optimal for (and saturated-LQ under) Eq. (10) as printed; a
    reading that changes the relative weights would change the optimal control too, but the
    paper's K = [0.4564 0.3569] fixes the LQ design to the printed weights. Whatever the weights,
    S_lq / S_opt of the same two trajectories cannot exceed the largest ratio of their integrals,
    ``max_ratio`` (a sum of positive terms), returned in every row.
    """
    max_ratio = float(np.max(np.asarray(lq_integrals) / np.asarray(opt_integrals)))
    rows = []
    for r in readings:
        s_lq, s_opt = r.S(index, lq_integrals), r.S(index, opt_integrals)
        rows.append(
            {
                "reading": r.name,
                "S_lq": s_lq,
                "S_opt": s_opt,
                "ratio": s_lq / s_opt,
                "max_ratio": max_ratio,
            }
        )
    return rows
