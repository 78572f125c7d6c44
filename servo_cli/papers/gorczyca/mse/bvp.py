"""The fixed-structure solver of Sec. 3.5, paper A: the canonical boundary-value problem of a
sequence of arcs (bang +1, bang -1, interior) with its junction conditions, by collocation
(``servo_cli.numerics.collocation``).

``servo_cli.papers.gorczyca.mse.quadratic`` evolves the structure; the Hamiltonian and the
adjoint equations are derived there.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from servo_cli.errors import SolverError
from servo_cli.numerics import portable
from servo_cli.numerics.collocation import ArcRhs, JunctionCondition, solve_multiarc
from servo_cli.papers.gorczyca.mse.canonical_kernel import canonical, constants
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
TOL_CONTINUATION = 1e-4
"""Collocation tolerance of the homotopy levels, whose solutions are only the next level's start
(1e-6 before: 1.4x slower on exp5, and it lost c = 3.05 where Newton left the last level's
basin; the final level's tolerance sets the accuracy, and S is the same to 1e-15 either way)."""
STEP_CONTINUATION = 0.1
"""First-mesh spacing [s] of the homotopy levels (``_initial_meshes``). At 0.02 s, the spacing of
the requested level, these levels took 0.14 s of exp5's 0.29 s solve for solutions that are only
the next level's start; at 0.1 s they take 0.09 s (refinement adds the nodes their tolerance
needs), exp5's S moved by 3e-14 relative, and R = 60 no longer needs a halved homotopy step."""
STEP_REQUESTED = 0.02  # s: first-mesh spacing at tolerances below TOL_CONTINUATION
_MAX_NODES = 40_000  # all arcs together


class ArcCollapsedError(SolverError):
    """Newton drove an arc's length to zero: the structure has that arc too many."""

    def __init__(self, arcs: Sequence[Arc], arc: int) -> None:
        super().__init__(f"canonical BVP of structure {structure_label(arcs)}: arc {arc} "
                         "shrank to zero length")  # fmt: skip
        self.arc = arc


def _control(arc: Arc, am: AffineModel, index: QuadraticIndex, psi2: Array) -> tuple[Array, float]:
    """u on an arc and du/dpsi2: the bound on a bang arc, (gain / R) psi2 on an interior arc."""
    if arc.control == INTERIOR:
        return am.gain * psi2 / index.R, am.gain / index.R
    return np.full_like(psi2, arc.u_bang), 0.0


def _arc_rhs(arc: Arc, am: AffineModel, index: QuadraticIndex) -> ArcRhs:
    """The canonical equations of one arc (``canonical_kernel``), as ``solve_multiarc`` takes
    them."""
    c = constants(am.gain, index.x1f, index.q1, index.q2, index.R, arc.control == INTERIOR,
                  arc.u_bang if arc.control != INTERIOR else 0.0, arc.branch,
                  not am.has_branches, am.p)  # fmt: skip
    return lambda y, jacobian=True: canonical(y, c, jacobian)


def _junction_condition(
    left: Arc, right: Arc, am: AffineModel, index: QuadraticIndex
) -> JunctionCondition:
    """The condition c . y = d that fixes a free junction time, y = (x1, x2, psi1, psi2, S).

    dS/dt_j = H(t_j+) - H(t_j-) (the exact adjoint gradient) must vanish. Between a bang arc u_b
    and an interior arc the jump is (R/2) (u_I - u_b)^2, a double root, so the equivalent simple
    condition (gain / R) psi2 = u_b (u continuous) is used; between two opposite bang arcs the
    jump is 2 gain psi2 u^-, so psi2 = 0. Where the control is the same on both sides the junction
    is a crossing of x2 = 0 (branch change of g): x2 = 0.
    """
    c = np.zeros(_NY)
    if left.control == right.control:
        c[1] = 1.0
        return JunctionCondition(c, 0.0)
    c[3] = 1.0
    if INTERIOR in (left.control, right.control):
        bang = right if left.control == INTERIOR else left
        return JunctionCondition(am.gain / index.R * c, bang.u_bang)
    return JunctionCondition(c, 0.0)


def hamiltonian(arc: Arc, am: AffineModel, index: QuadraticIndex, y: Array) -> Array:
    """H = psi1 x2 + psi2 (gain u - drag(x2)) - L on an arc, for y rows (x1, x2, psi1, psi2)."""
    u, _ = _control(arc, am, index, y[3])
    return (
        y[2] * y[1] + y[3] * (am.gain * u - am.drag(y[1], arc.branch)[0]) - index.L(y[0], y[1], u)
    )


def hamiltonian_scale(arc: Arc, am: AffineModel, index: QuadraticIndex, y: Array) -> Array:
    """|psi1 x2| + |psi2| (|gain u| + |drag(x2)|) + L: the sum of the magnitudes of H's terms,
    to which the rounding of a computed H is relative (H itself is 0 on the infinite horizon,
    its terms are not: about 800 at exp5's first junction)."""
    u, _ = _control(arc, am, index, y[3])
    drag = am.drag(y[1], arc.branch)[0]
    return (
        np.abs(y[2] * y[1])
        + np.abs(y[3]) * (np.abs(am.gain * u) + np.abs(drag))
        + index.L(y[0], y[1], u)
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
        Largest rms relative collocation residual of an interval.
    jumps : numpy.ndarray
        H(t_j+) - H(t_j-) at each junction: the exact gradient dS/dt_j of S with respect to the
        junction time (with the interior arcs re-optimised, i.e. the BVP re-solved).
    jump_scales : numpy.ndarray
        ``hamiltonian_scale`` at each junction, the larger of its two sides: the magnitude the
        rounding of each jump is relative to.
    """

    arcs: tuple[Arc, ...]
    junctions: Array
    S: float
    evaluate: Callable[[Array], tuple[Array, Array, NDArray[np.intp]]]
    t_mesh: Array
    rms_residual: float
    jumps: Array
    jump_scales: Array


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

    Arc k runs on [t_k, t_{k+1}] (t_0 = 0, t_m = T), on a mesh of its own; the free junction
    times are unknowns (``collocation.solve_multiarc``: solve_bvp's collocation with a banded
    Newton matrix). Boundary conditions: x(0) = x0, S(0) = 0, continuity of x, psi and S at the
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
    free_mask = np.ones(m - 1, dtype=bool) if free is None else np.asarray(free, dtype=bool)
    eye = np.eye(_NY)
    start = (eye[[0, 1, 4]], np.array([x0[0], x0[1], 0.0]))  # x(0) = x0, S(0) = 0
    A_end = eye[[2, 3]].copy()  # psi(T) + P_T (x(T) - xf) = 0
    b_end = np.zeros(2)
    if P_T is not None:
        A_end[:, :2] = P_T
        b_end = P_T @ np.array([index.x1f, 0.0])
    conditions = [
        _junction_condition(arcs[j], arcs[j + 1], am, index) if free_mask[j] else None
        for j in range(m - 1)
    ]
    tau0 = np.concatenate(([0.0], np.asarray(junctions, dtype=float), [T]))
    sol = solve_multiarc(
        [_arc_rhs(arc, am, index) for arc in arcs],
        start,
        (A_end, b_end),
        conditions,
        tau0[1:-1],
        T,
        guess,
        _initial_meshes(tau0, STEP_CONTINUATION if tol >= TOL_CONTINUATION else STEP_REQUESTED),
        tol=tol,
        max_nodes=_MAX_NODES,
    )
    if sol.status == 5:
        raise ArcCollapsedError(arcs, sol.collapsed if sol.collapsed is not None else 0)
    if sol.status != 0:
        raise SolverError(
            f"canonical BVP of structure {structure_label(arcs)} failed: {sol.message}"
        )
    tau = sol.times

    def evaluate(t: Array) -> tuple[Array, Array, NDArray[np.intp]]:
        y, k = sol.evaluate(t)
        u = np.empty(y.shape[1])
        for j in range(m):
            sel = k == j
            if np.any(sel):
                u[sel] = _control(arcs[j], am, index, y[3, sel])[0]
        return y, u, k

    jumps, jump_scales = [], []
    for j in range(m - 1):
        yj = sol.splines[j](np.array([1.0]))
        jumps.append(
            float(
                hamiltonian(arcs[j + 1], am, index, yj)[0] - hamiltonian(arcs[j], am, index, yj)[0]
            )
        )
        jump_scales.append(
            max(float(hamiltonian_scale(arc, am, index, yj)[0]) for arc in arcs[j : j + 2])
        )
    t_mesh = np.unique(
        np.concatenate([tau[k] + (tau[k + 1] - tau[k]) * s for k, s in enumerate(sol.meshes)])
    )
    return FixedSolution(
        arcs=arcs,
        junctions=tau,
        S=float(sol.splines[-1](1.0)[4]),
        evaluate=evaluate,
        t_mesh=t_mesh,
        rms_residual=sol.max_residual,
        jumps=np.asarray(jumps),
        jump_scales=np.asarray(jump_scales),
    )


def _initial_meshes(tau: Array, step: float) -> list[Array]:
    """Each arc's first mesh on s in [0, 1]: 40 uniform intervals plus graded times of its own.

    In time, nodes are ``step`` apart up to 10 s and 200 geometric ones beyond (the creeping
    tail).
    """
    T = tau[-1]
    t_nodes = np.concatenate(
        (np.linspace(0.0, min(T, 10.0), round(min(T, 10.0) / step) + 1),
         portable.geomspace(min(T, 10.0), T, 200))
    )  # fmt: skip
    meshes = []
    for k in range(len(tau) - 1):
        inside = t_nodes[(t_nodes > tau[k]) & (t_nodes < tau[k + 1])]
        s = (inside - tau[k]) / (tau[k + 1] - tau[k])
        s = np.unique(np.concatenate((np.linspace(0.0, 1.0, 41), s)))
        meshes.append(s[np.concatenate(([True], np.diff(s) > 1e-9))])
    return meshes


def structure_label(arcs: Sequence[Arc]) -> str:
    """A short text form of a structure, e.g. '(+1, interior x2>0, interior x2<0)'."""
    sign = {1: "x2>0", -1: "x2<0"}
    return "(" + ", ".join(f"{a.control} {sign[a.branch]}" for a in arcs) + ")"
