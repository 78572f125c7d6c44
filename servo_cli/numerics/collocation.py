"""Collocation of a boundary-value problem on consecutive arcs of free length, banded.

The method is the one of ``scipy.integrate.solve_bvp`` (Kierzenka and Shampine, ACM TOMS 27(3),
2001): a C1 cubic spline whose derivative equals the right-hand side at the mesh nodes and at
the interval midpoints (4th-order Lobatto IIIA), Newton's method with the affine-invariant
backtracking of Ascher, Mattheij and Russell, and mesh refinement on the rms of the relative
residual estimated by 5-point Lobatto quadrature. What differs is the layout of the unknowns.

Arc k (k = 0 .. m - 1) carries an autonomous ODE dy/dt = f_k(y), y in R^n, on [t_k, t_{k+1}].
It is mapped to s in [0, 1] on a mesh of its own and augmented with its duration h and the time
t, which turns the free junction times into states and keeps the Newton matrix banded:

    z = (y, h, t),   dz/ds = (h f_k(y), 0, h).

Unknowns are z at the nodes of arc 0, then of arc 1, and so on; equations follow the same order
(the start conditions, each arc's collocation equations, the conditions at each junction, the end
conditions), so every equation involves two neighbouring nodes and the matrix is banded with
half-bandwidths below 2 (n + 2). It is factorised by LAPACK's banded LU (dgbtrf).
Stacking the arcs on one common mesh of [0, 1], the form ``solve_bvp`` needs, couples the first
node of an arc with the last node of the one before: the sparse LU then fills in and every mesh
refinement refines all arcs at once.

Conditions, all linear in y (the canonical equations of a
quadratic index with fixed end states need no more):
``A_start y(0) = b_start`` (r rows), ``A_end y(T) = b_end`` (n - r rows), t(0) = 0, t = T at the
end; at each junction y and t are continuous, and either ``c . y = d`` (a free junction time) or
t = t_j (a fixed one).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline
from scipy.linalg import lapack

from servo_cli.numerics.collocation_mesh import (
    ArcRhs,
    JunctionCondition,
    Mesh,
    Problem,
    refined,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]

# Newton's method, as in scipy.integrate.solve_bvp (``solve_newton``).
_MAX_NJEV = 4
_MAX_ITER = 8
_SIGMA = 0.2
_TAU = 0.5
_N_TRIAL = 4
_MAX_ITERATIONS_AT_REST = 10  # mesh iterations, counted while no node is added
_COLLAPSED = 1e-9  # an arc shorter than this fraction of the horizon has collapsed (status 5)


@dataclass(frozen=True)
class MultiArcSolution:
    """Result of ``solve_multiarc``.

    Attributes
    ----------
    times : numpy.ndarray
        0, t_1, ..., T.
    splines : tuple of scipy.interpolate.CubicHermiteSpline
        y of arc k as a function of s in [0, 1] (the collocation spline); none if the Newton
        iterates failed (status 2, 4 or 5).
    meshes : tuple of numpy.ndarray
        Each arc's final mesh in s.
    max_residual : float
        Largest rms relative residual of an interval (the quantity ``solve_bvp`` reports).
    status : int
        0 converged, 1 the node limit was reached, 2 a singular Newton matrix, 3 no convergence
        in the allowed mesh iterations (the codes of ``solve_bvp``), 4 non-finite residuals, 5 an
        arc whose length Newton drives to zero (``collapsed``: which; the structure has one arc
        too many).
    collapsed : int or None
        The arc of status 5.
    """

    times: Array
    splines: tuple[CubicHermiteSpline, ...]
    meshes: tuple[Array, ...]
    max_residual: float
    status: int
    collapsed: int | None = None

    @property
    def message(self) -> str:
        """The reason for ``status``."""
        return {
            0: "converged",
            1: "the maximum number of mesh nodes was exceeded",
            2: "a singular Jacobian was encountered",
            3: "the maximum number of mesh iterations was exceeded",
            4: "the Newton iterates diverged (a residual is not finite)",
            5: f"arc {self.collapsed} shrank to zero length",
        }[self.status]

    def evaluate(self, t: Array) -> tuple[Array, NDArray[np.intp]]:
        """y (n, N) at times t, and the arc each time lies on."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        tau = self.times
        m = len(self.splines)
        k = np.clip(np.searchsorted(tau, t, side="right") - 1, 0, m - 1)
        y = np.empty((self.splines[0].c.shape[2], t.size))
        for j in range(m):
            sel = k == j
            if np.any(sel):
                y[:, sel] = self.splines[j]((t[sel] - tau[j]) / (tau[j + 1] - tau[j]))
        return y, k


def solve_multiarc(
    rhs: Sequence[ArcRhs],
    start: tuple[Array, Array],
    end: tuple[Array, Array],
    junctions: Sequence[JunctionCondition | None],
    t_junctions: Sequence[float] | Array,
    T: float,
    guess: Callable[[Array], Array],
    meshes: Sequence[Array],
    tol: float = 1e-6,
    max_nodes: int = 40_000,
) -> MultiArcSolution:
    """Solve the multi-arc boundary-value problem of the module docstring.

    Parameters
    ----------
    rhs : sequence of callables
        f_k of each arc with its Jacobian.
    start, end : (A, b)
        Linear conditions A y = b at t = 0 (r rows) and at t = T (n - r rows).
    junctions : sequence
        For each of the m - 1 junctions, a ``JunctionCondition`` (free time) or None (fixed).
    t_junctions : sequence of float
        Junction times: the first guess of the free ones, the value of the fixed ones.
    guess : callable
        y(t) of shape (n, N) at times t, the Newton start.
    meshes : sequence of numpy.ndarray
        The initial mesh of each arc on [0, 1] (increasing, from 0 to 1).
    tol : float
        Bound on the rms relative residual of every interval, and on the condition residuals.
    """
    A0, A1 = np.atleast_2d(np.asarray(start[0], float)), np.atleast_2d(np.asarray(end[0], float))
    problem = Problem(
        rhs=tuple(rhs),
        A0=A0,
        b0=np.asarray(start[1], dtype=float).ravel(),
        A1=A1,
        b1=np.asarray(end[1], dtype=float).ravel(),
        junctions=tuple(junctions),
        tau=np.concatenate(([0.0], np.asarray(t_junctions, dtype=float), [T])),
    )
    mesh = Mesh(problem, meshes)
    Z = mesh.initial(guess)
    iteration = 0
    while True:
        iteration += 1
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging iterate: status 4
            Z, cond, failure = _newton(mesh, Z, tol)
        if failure:  # nothing to interpolate
            meshes = tuple(a.s for a in mesh.arcs)
            return MultiArcSolution(problem.tau, (), meshes, np.inf, failure, mesh.collapsed)
        rms = mesh.rms_residuals()
        max_res = max(float(np.max(r)) for r in rms)
        insert_1 = [np.flatnonzero((r > tol) & (r < 100 * tol)) for r in rms]
        insert_2 = [np.flatnonzero(r >= 100 * tol) for r in rms]
        added = sum(a.size + 2 * b.size for a, b in zip(insert_1, insert_2, strict=True))
        if mesh.nodes + added > max_nodes:
            status = 1
            break
        if added:
            finer = [
                refined(a, i1, i2) for a, i1, i2 in zip(mesh.arcs, insert_1, insert_2, strict=True)
            ]
            mesh = Mesh(problem, [s for s, _ in finer])
            Z = np.concatenate([z.T.ravel() for _, z in finer])
        elif np.max(np.abs(cond)) <= tol:
            status = 0
            break
        elif iteration >= _MAX_ITERATIONS_AT_REST:
            status = 3
            break
    n = problem.n
    return MultiArcSolution(
        times=np.concatenate(([0.0], [a.z[n + 1, -1] for a in mesh.arcs])),
        splines=tuple(mesh.splines(slice(0, n))),
        meshes=tuple(a.s for a in mesh.arcs),
        max_residual=max_res,
        status=status,
    )


def _newton(mesh: Mesh, Z: Array, tol: float) -> tuple[Array, Array, int]:
    """Damped Newton on one mesh (``solve_bvp``'s ``solve_newton``, the same constants).

    Returns the iterate, its condition residuals, and 0, or the status of a failure (2 a
    singular matrix, 4 a residual that is not finite, 5 an arc shrunk to zero: which one in
    ``mesh.collapsed``). The mesh holds the collocation quantities of the returned iterate.
    """
    res, cond = mesh.residual(Z)
    njev, recompute = 0, True
    step, cost = np.zeros(0), 0.0
    lu, piv = np.zeros((0, 0)), np.zeros(0, dtype=np.int32)
    for _ in range(_MAX_ITER):
        if recompute:
            if not np.all(np.isfinite(res)):
                return Z, cond, 4
            lu, piv, info = lapack.dgbtrf(mesh.jacobian(), mesh.kl, mesh.ku, overwrite_ab=1)
            njev += 1
            if info > 0:
                return Z, cond, 2
            step = lapack.dgbtrs(lu, mesh.kl, mesh.ku, res, piv)[0]
            cost = float(step @ step)
        alpha = 1.0
        for trial in range(_N_TRIAL + 1):
            Z_new = Z - alpha * step
            res, cond = mesh.residual(Z_new)
            step_new = lapack.dgbtrs(lu, mesh.kl, mesh.ku, res, piv)[0]
            cost_new = float(step_new @ step_new)
            if cost_new < (1.0 - 2.0 * alpha * _SIGMA) * cost:
                break
            if trial < _N_TRIAL:
                alpha *= _TAU
        Z = Z_new
        if not np.isfinite(cost_new):
            return Z, cond, 4
        h = Z[mesh.h_index]
        if np.min(h) < _COLLAPSED * mesh.p.tau[-1]:
            mesh.collapsed = int(mesh.h_arc[np.argmin(h)])
            return Z, cond, 5
        if njev == _MAX_NJEV or mesh.converged(cond, tol):
            break
        if alpha == 1.0:
            step, cost, recompute = step_new, cost_new, False
        else:
            recompute = True
    return Z, cond, 0
