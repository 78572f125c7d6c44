"""The quadratic index of Eq. (10), paper A, its LQ gain, tails and the saturated LQ control.

S = (1/2) int_0^inf (q1 (x1 - x1f)^2 + q2 x2^2 + R u^2) dt (``QuadraticIndex``); the LQ gain of
the linear model (``lq_gain``), the value of the linearisation at the target that closes the
infinite integral (``tail_integrals``, ``tail_value``), the saturated LQ law on a model
(``simulate_lq``) and the cost of a sampled trajectory (``cost``). The optimal bounded control
is ``servo_cli.papers.gorczyca.mse.quadratic``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_are, solve_continuous_lyapunov

from servo_cli.errors import SolverError
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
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

    The model is linearised at the target on the given branch of g (drag'(0+) and drag'(0-)
    differ), A = [[0, 1], [0, -drag'(0)]], B = [0, gain]', and closed by u = -K z (``K``, or the
    optimal gain of the linearisation from the Riccati equation). With the Gramian W of
    A_K W + W A_K' + z z' = 0 (A_K = A - B K): int e^2 = W11, int x2^2 = W22, int u^2 = K W K'.
    The linearisation holds once alpha |x2| << 1.
    """
    d = float(am.drag(0.0, branch)[1])
    A = np.array([[0.0, 1.0], [0.0, -d]])
    B = np.array([[0.0], [am.gain]])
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
    model: Model,
    K: Sequence[float] | Array,
    index: QuadraticIndex,
    T: float,
    x0: Sequence[float] = (0, 0),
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

    The integral runs over the samples given, [t[0], t[-1]], with no tail. ``u`` is whichever
    control is to be counted (on the rig: the control after the dead zone, or the command). With
    ``hold`` the control is the zero-order hold of the samples (u[k] on [t[k], t[k+1]), as the
    rig applies it), so its term is exact; otherwise all terms use the trapezoidal rule.
    """
    t, x, u = (np.asarray(v, dtype=float) for v in (t, x, u))
    h = np.diff(t)
    state = 0.5 * (index.q1 * (x[:, 0] - index.x1f) ** 2 + index.q2 * x[:, 1] ** 2)
    ctrl = 0.5 * index.R * u**2
    s = np.sum(h * 0.5 * (state[1:] + state[:-1]))
    s += np.sum(h * ctrl[:-1]) if hold else np.sum(h * 0.5 * (ctrl[1:] + ctrl[:-1]))
    return float(s)


def tail_riccati(am: AffineModel, index: QuadraticIndex, branch: int) -> Array:
    """Riccati solution of the linearisation at the target on a branch (see ``tail_value``)."""
    d = float(am.drag(0.0, branch)[1])
    A = np.array([[0.0, 1.0], [0.0, -d]])
    B = np.array([[0.0], [am.gain]])
    return solve_continuous_are(A, B, np.diag([index.q1, index.q2]), np.array([[index.R]]))
