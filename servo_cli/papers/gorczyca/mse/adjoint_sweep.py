"""The state and adjoint sweep of one bang-bang structure of paper A (Secs. 3.1-3.2).

One forward sweep of dx1 = x2, dx2 = gain u - drag(x2) (``servo_cli.papers.gorczyca.mse.dynamics``)
over the arcs of a bang-bang control with fixed durations carries the transition matrix Phi(t)
(Phi' = A Phi, Phi(0) = I, A = df/dx) and, on request, the sensitivities S_p = dx/dp of model
parameters; Lambda(t) = Phi(T, t)' = (Phi(T) Phi(t)^-1)' is then the 2 x 2 adjoint matrix (the
solution of Lambda' = -A' Lambda, Lambda(T) = I) without a backward sweep. The structural loop that
uses it is ``minimum_time``.

Each arc is integrated by the compiled DOP853 of ``servo_cli.numerics.dop853`` on the right-hand
sides of ``arc_rhs`` (portable arithmetic; a solve sweeps several thousand steps, which scipy's
Python step loop made the whole cost of exp2's solve). With parameter sensitivities, which one
analysis asks for once per experiment, the arcs go through scipy's DOP853 on the same equations
with d f2 / d p by complex step (``_sensitivity_rhs``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from servo_cli.errors import SolverError
from servo_cli.numerics.dop853 import Trajectory, integrate
from servo_cli.papers.gorczyca.mse.arc_rhs import arc_rhs
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

Array = NDArray[np.float64]

RTOL, ATOL = 1e-13, 1e-14  # DOP853 with the variational equations: H = 1 to 3e-12
_N_PLOT = 200  # stored points per arc besides the integrator's own steps


@dataclass(frozen=True)
class StateAdjointSweep:
    """State and adjoint sweeps of one bang-bang control (fixed durations).

    Attributes
    ----------
    junctions : numpy.ndarray
        Times 0, t_1, ..., T of the arc boundaries [s].
    x_end : numpy.ndarray
        x(T).
    jac : numpy.ndarray or None
        d x(T) / d tau, shape (2, number of arcs); None if the adjoint was not swept.
    dparam : dict of str to numpy.ndarray
        d x(T) / d p at fixed durations for each requested parameter p.
    t, x, lam : numpy.ndarray
        Stored times (K,), states (K, 2) and adjoint matrices Lambda (K, 2, 2), Lambda[:, :, i]
        the adjoint of the terminal component x_i(T).
    u : numpy.ndarray
        Control at the stored times.
    """

    junctions: Array
    x_end: Array
    jac: Array | None
    dparam: dict[str, Array]
    t: Array
    x: Array
    lam: Array
    u: Array


def branch(x2: Array) -> Array:
    """Branch of g for velocities x2: Eq. (6) below zero, Eq. (8) from zero up."""
    return np.where(x2 < 0.0, -1, 1)


def state_adjoint_sweep(
    model: LinearServo | NonlinearServo,
    x0: ArrayLike,
    controls: Sequence[float],
    durations: ArrayLike,
    adjoint: bool = True,
    params: Sequence[str] = (),
) -> StateAdjointSweep:
    """Integrate the state and its transition matrix forward for a bang-bang control.

    With ``adjoint``, the variational equation Phi' = A(x) Phi, Phi(0) = I (A = df/dx, the
    same on both controls) is integrated with the state in one pass, and the adjoint matrix
    follows without a second sweep: Lambda(t) = Phi(T, t)' = (Phi(T) Phi(t)^-1)', so nothing is
    integrated backward and the state's dense output is never evaluated inside a right-hand
    side. The sensitivities d x(T) / d p at fixed durations are integrated forward too,
    S_p' = A S_p + df/dp, S_p(0) = 0 (equal to int_0^T Lambda' df/dp dt).

    Parameters
    ----------
    model : LinearServo or NonlinearServo
        Eqs. (2)-(3) or (15)-(16), paper A.
    x0 : array_like
        Initial state (x1, x2).
    controls : sequence of float
        The bound +1 or -1 of each arc.
    durations : array_like
        Arc durations tau_k >= 0 [s].
    adjoint : bool
        Also integrate Phi and return Lambda and the gradient ``jac``.
    params : sequence of str
        Model parameters ("c", "a7+", ...) whose effect d x(T) / d p is integrated.
    """
    am = AffineModel.of(model)
    tau = np.maximum(np.asarray(durations, dtype=float), 0.0)
    junctions = np.concatenate(([0.0], np.cumsum(tau)))
    n_p = len(params) if adjoint else 0
    y = np.asarray(x0, dtype=float)
    if adjoint:
        y = np.concatenate((y, [1.0, 0.0, 0.0, 1.0], np.zeros(2 * n_p)))  # Phi(0) = I, S = 0
    y_at = [y]  # the augmented state at each junction
    arcs: list[_Arc | None] = []  # each arc's solution, None for an empty arc
    for u, ta, tb in zip(controls, junctions[:-1], junctions[1:], strict=True):
        if tb <= ta:
            arcs.append(None)
            y_at.append(y)
            continue
        arc = _integrate_arc(model, am, float(u), y, ta, tb, params if adjoint else ())
        y = arc.ys[-1]
        arcs.append(arc)
        y_at.append(y)
    x_end = y[:2].copy()
    ts, xs, lams, us = [], [], [], []
    jac, dparam = None, {}
    for solved, u in zip(arcs, controls, strict=True):
        if solved is None:
            continue
        t_arc = solved.ts
        tk = np.unique(np.concatenate((t_arc, np.linspace(t_arc[0], t_arc[-1], _N_PLOT))))
        yk = solved.at(tk) if adjoint else solved.ys
        ts.append(tk if adjoint else t_arc)
        xs.append(yk[:, :2])
        us.append(np.full(ts[-1].size, float(u)))
        if adjoint:
            lams.append(yk[:, 2:6].reshape(-1, 2, 2))  # Phi(t) for now, Lambda below
    if adjoint:
        phi_T = y[2:6].reshape(2, 2)
        m = len(tau)
        dxdt_switch = np.zeros((2, m + 1))  # d x(T) / d t_j for j = 1..m (t_m = T)
        dxdt_switch[:, m] = model.rhs(x_end[None, :], np.array([controls[-1]]))[0]
        for k in range(1, m):  # the jump of f at t_k, carried to T: Phi(T) Phi(t_k)^-1 df
            jump = np.array([0.0, am.gain * (controls[k - 1] - controls[k])])
            dxdt_switch[:, k] = phi_T @ np.linalg.solve(y_at[k][2:6].reshape(2, 2), jump)
        # d x(T) / d tau_k = sum over switching times t_j, j >= k, of d x(T) / d t_j
        jac = np.cumsum(dxdt_switch[:, :0:-1], axis=1)[:, ::-1]
        dparam = {p: y[6 + 2 * i : 8 + 2 * i].copy() for i, p in enumerate(params)}
        # Lambda(t) = (Phi(T) Phi(t)^-1)'
        lams = [np.swapaxes(phi_T @ np.linalg.inv(phi_t), 1, 2) for phi_t in lams]
    else:
        lams = [np.zeros((t.size, 2, 2)) for t in ts]
    if not ts:
        ts, xs, lams, us = [np.zeros(1)], [x_end[None, :]], [np.zeros((1, 2, 2))], [np.zeros(1)]
    return StateAdjointSweep(
        junctions=junctions,
        x_end=x_end,
        jac=jac,
        dparam=dparam,
        t=np.concatenate(ts),
        x=np.concatenate(xs),
        lam=np.concatenate(lams),
        u=np.concatenate(us),
    )


@dataclass(frozen=True)
class _SensitivityArc:
    """scipy's DOP853 solution of one arc with parameter sensitivities, read as a ``Trajectory``."""

    sol: Any

    @property
    def ts(self) -> Array:
        return np.asarray(self.sol.t)

    @property
    def ys(self) -> Array:
        return np.asarray(self.sol.y.T)

    def at(self, t: Array) -> Array:
        return np.asarray(self.sol.sol(t).T)


_Arc = Trajectory | _SensitivityArc


def _integrate_arc(
    model: LinearServo | NonlinearServo,
    am: AffineModel,
    u: float,
    y: Array,
    ta: float,
    tb: float,
    params: Sequence[str],
) -> _Arc:
    """One arc from (ta, y) to tb: compiled (``arc_rhs``) for the state and Phi; with parameter
    sensitivities, scipy's DOP853 on ``_sensitivity_rhs`` (a few calls per experiment)."""
    if not params:
        f, p = arc_rhs(model)
        try:
            return integrate(f, p, u, y, ta, tb, RTOL, ATOL)
        except ArithmeticError as exc:
            why = f"state integration failed on [{ta:.4g}, {tb:.4g}] s: {exc}"
            raise SolverError(why) from None
    sol = solve_ivp(
        _sensitivity_rhs(am, u, params),
        (ta, tb),
        y,
        method="DOP853",
        rtol=RTOL,
        atol=ATOL,
        dense_output=True,
    )
    if sol.status != 0:
        raise SolverError(f"state integration failed on [{ta:.4g}, {tb:.4g}] s: {sol.message}")
    return _SensitivityArc(sol)


def _sensitivity_rhs(am: AffineModel, u: float, params: Sequence[str]) -> Any:
    """The right-hand side of one bang arc with Phi and the sensitivities S_p (Python floats).

    Phi' = A Phi with A = [[0, 1], [0, -drag'(x2)]] (rows of Phi: (phi0, phi1), (phi2, phi3));
    S_p' = A S_p + (0, df2/dp). The branch of g is that of the direction of motion. The same
    equations as ``arc_rhs`` for the first six states.
    """
    gain = am.gain

    def augmented(_t: float, y: Array) -> list[float]:
        x2 = y[1]
        br = -1 if x2 < 0.0 else 1
        d, dd, _ = am.drag(x2, br)
        out = [x2, gain * u - d, y[4], y[5], -dd * y[4], -dd * y[5]]
        for i, p in enumerate(params):
            s1 = y[7 + 2 * i]
            out += [s1, -dd * s1 + float(_df2_dp(am, np.array([x2]), np.array([br]), u, p)[0])]
        return out

    return augmented


def _df2_dp(am: AffineModel, x2: Array, branch: Array, u: float, name: str) -> Array:
    """d f2 / d p of f2 = gain u - drag(x2) for a model parameter (gain = c depends on "c")."""
    ddrag = am.ddrag_dparam(x2, branch, name)
    return (u - ddrag) if name == "c" else -ddrag
