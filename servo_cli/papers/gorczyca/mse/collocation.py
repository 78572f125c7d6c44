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

Conditions, all linear in y (the canonical equations of Sec. 3.5, paper A, need no more):
``A_start y(0) = b_start`` (r rows), ``A_end y(T) = b_end`` (n - r rows), t(0) = 0, t = T at the
end; at each junction y and t are continuous, and either ``c . y = d`` (a free junction time) or
t = t_j (a fixed one).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline
from scipy.linalg import lapack

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: f_k(y) for y of shape (n, N) -> (f of shape (n, N), df/dy of shape (n, n, N))
ArcRhs = Callable[[Array], tuple[Array, Array]]

_LOBATTO = (3.0 / 7.0) ** 0.5  # the two inner 5-point Lobatto nodes, at 0.5 +- this / 2
# Newton's method, as in scipy.integrate.solve_bvp (``solve_newton``).
_MAX_NJEV = 4
_MAX_ITER = 8
_SIGMA = 0.2
_TAU = 0.5
_N_TRIAL = 4
_MAX_ITERATIONS_AT_REST = 10  # mesh iterations, counted while no node is added
_COLLAPSED = 1e-9  # an arc shorter than this fraction of the horizon has collapsed (status 5)
# A collocation residual z_{i+1} - z_i - ... cannot fall below the rounding of its terms, nor a
# slope (z_{i+1} - z_i) / ds below that over ds: the Newton test of solve_bvp (1.5 orders below
# tol) and the residual estimate are floored at this many ulps of |z_i| + |z_{i+1}|. Without it,
# on paper A's quadratic problem at tol = 1e-7, the running cost S ~ 423 (whose slope near rest
# is ~1e-8) makes Newton spend its iterations on halved steps that rounding cannot tell apart,
# and makes the residual estimate grow as the mesh is refined (27,857 nodes, then the limit).
_ROUNDING = 16 * np.finfo(float).eps


@dataclass(frozen=True)
class JunctionCondition:
    """A free junction: ``c . y = d`` holds at it (its time is an unknown)."""

    c: Array
    d: float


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


@dataclass(frozen=True)
class _Problem:
    """What does not change with the mesh: the arcs' ODEs and the linear conditions."""

    rhs: tuple[ArcRhs, ...]
    A0: Array
    b0: Array
    A1: Array
    b1: Array
    junctions: tuple[JunctionCondition | None, ...]
    tau: Array  # 0, the junction times (the fixed ones' values), T

    @property
    def n(self) -> int:
        return self.A0.shape[1]

    def G(self, k: int, z: Array) -> Array:
        """dz/ds = (h f_k(y), 0, h) of arc k for z = (y, h, t) of shape (na, N)."""
        n = self.n
        G = np.zeros_like(z)
        G[:n] = z[n] * self.rhs[k](z[:n])[0]
        G[n + 1] = z[n]
        return G

    def dG(self, k: int, z: Array) -> Array:
        """The Jacobian d(dz/ds)/dz of arc k, shape (N, na, na)."""
        n = self.n
        F, J = self.rhs[k](z[:n])
        dG = np.zeros((z.shape[1], n + 2, n + 2))
        dG[:, :n, :n] = z[n][:, None, None] * J.transpose(2, 0, 1)
        dG[:, :n, n] = F.T
        dG[:, n + 1, n] = 1.0
        return dG


@dataclass
class _Arc:
    """One arc on its mesh: the collocation quantities of the last evaluation."""

    s: Array
    ds: Array
    z: Array = field(default_factory=lambda: np.zeros((0, 0)))
    G: Array = field(default_factory=lambda: np.zeros((0, 0)))
    z_mid: Array = field(default_factory=lambda: np.zeros((0, 0)))
    G_mid: Array = field(default_factory=lambda: np.zeros((0, 0)))
    res: Array = field(default_factory=lambda: np.zeros((0, 0)))


class _Mesh:
    """The unknowns, equations and banded Newton matrix of the problem on one set of meshes."""

    def __init__(self, problem: _Problem, meshes: Sequence[Array]) -> None:
        self.p = problem
        self.collapsed: int | None = None  # the arc of a status-5 failure
        n = problem.n
        self.na = na = n + 2
        self.arcs = [_Arc(s, np.diff(s)) for s in (np.asarray(m, dtype=float) for m in meshes)]
        sizes = np.array([a.s.size for a in self.arcs])
        self.offsets = np.concatenate(([0], np.cumsum(sizes)[:-1])) * na
        self.size = int(sizes.sum()) * na
        self.nodes = int(sizes.sum())
        self.h_index = np.arange(n, self.size, na)  # each node's copy of its arc's duration
        self.h_arc = np.repeat(np.arange(len(self.arcs)), sizes)
        r0 = problem.A0.shape[0]
        # the blocks: (first row, first column, values) with constant values, and the
        # collocation blocks' positions (their values change with every Newton iteration)
        fixed: list[tuple[IntArray, IntArray, Array]] = []
        first = np.zeros((r0 + 1, na))
        first[:r0, :n] = problem.A0
        first[r0, n + 1] = 1.0  # t(0) = 0
        fixed.append((np.array([0]), np.array([0]), first[None]))
        moving: list[tuple[IntArray, IntArray]] = []
        for k, arc in enumerate(self.arcs):
            r = self.row(k) + na * np.arange(arc.s.size - 1)
            c = self.offsets[k] + na * np.arange(arc.s.size - 1)
            moving.append((r, c))
            if k < len(self.arcs) - 1:
                lo = np.zeros((na, na))  # y and t continuous, then the junction's own condition
                lo[:n, :n] = np.eye(n)
                lo[n, n + 1] = 1.0
                cond = problem.junctions[k]
                if cond is not None:
                    lo[n + 1, :n] = cond.c
                else:
                    lo[n + 1, n + 1] = 1.0
                hi = np.zeros((na, na))
                hi[:n, :n] = -np.eye(n)
                hi[n, n + 1] = -1.0
                rj = np.array([self.row(k) + na * (arc.s.size - 1)])
                fixed.append((rj, np.array([self.offsets[k] + na * (arc.s.size - 1)]), lo[None]))
                fixed.append((rj, np.array([self.offsets[k + 1]]), hi[None]))
        last = np.zeros((problem.A1.shape[0] + 1, na))
        last[:-1, :n] = problem.A1
        last[-1, n + 1] = 1.0  # t = T
        fixed.append(
            (np.array([self.size - last.shape[0]]), np.array([self.size - na]), last[None])
        )
        # equation r of interval i involves nodes i and i + 1: r - column runs from
        # r0 + 2 - 2 na to r0 + na (the same at the junctions and at both ends)
        self.kl = r0 + na
        self.ku = 2 * na - r0 - 2
        self.ld = 2 * self.kl + self.ku + 1
        self.base = np.zeros((self.ld, self.size), order="F")
        flat = self.base.T.reshape(-1)  # F-ordered: .T is C-contiguous, so this is a view
        for r, c, v in fixed:
            pos = self._flat(r, c, v.shape[1:])
            flat[pos.ravel()] = np.broadcast_to(v, pos.shape).ravel()
        self.index = [
            (self._flat(r, c, (na, na)).ravel(), self._flat(r, c + na, (na, na)).ravel())
            for r, c in moving
        ]

    def _flat(self, r0: IntArray, c0: IntArray, shape: tuple[int, ...]) -> IntArray:
        """Positions in the F-ordered band array of blocks of ``shape`` at (r0, c0)."""
        rr = r0[:, None, None] + np.arange(shape[0])[None, :, None]
        cc = c0[:, None, None] + np.arange(shape[1])[None, None, :]
        band = self.kl + self.ku + rr - cc
        if np.any(band < self.kl) or np.any(band >= self.ld):
            raise AssertionError("block outside the band")  # a layout bug, not bad input
        return cc * self.ld + band

    def row(self, k: int) -> int:
        """First collocation equation of arc k (the start conditions come first)."""
        return int(self.offsets[k]) + self.p.A0.shape[0] + 1

    def view(self, Z: Array, k: int) -> Array:
        """The unknowns of arc k, shape (na, N_k)."""
        N = self.arcs[k].s.size
        return Z[self.offsets[k] : self.offsets[k] + N * self.na].reshape(N, self.na).T

    def initial(self, guess: Callable[[Array], Array]) -> Array:
        """The guess on the meshes, with each arc's duration and time."""
        tau = self.p.tau
        parts = []
        for k, arc in enumerate(self.arcs):
            h = tau[k + 1] - tau[k]
            t = tau[k] + h * arc.s
            parts.append(np.vstack((guess(t), np.full(arc.s.size, h), t)).T.ravel())
        return np.concatenate(parts)

    def residual(self, Z: Array) -> tuple[Array, Array]:
        """All equations in order, and the condition residuals alone (Lobatto IIIA, as
        ``solve_bvp``'s ``collocation_fun``)."""
        p, n = self.p, self.p.n
        parts: list[Array] = []
        conds: list[Array] = []
        for k, arc in enumerate(self.arcs):
            z = arc.z = self.view(Z, k)
            arc.G = p.G(k, z)
            ds = arc.ds
            arc.z_mid = 0.5 * (z[:, 1:] + z[:, :-1]) - 0.125 * ds * (arc.G[:, 1:] - arc.G[:, :-1])
            arc.G_mid = p.G(k, arc.z_mid)
            arc.res = (
                z[:, 1:] - z[:, :-1] - ds / 6.0 * (arc.G[:, :-1] + arc.G[:, 1:] + 4 * arc.G_mid)
            )
            if k == 0:
                conds.append(np.concatenate((p.A0 @ z[:n, 0] - p.b0, [z[n + 1, 0]])))
                parts.append(conds[-1])
            parts.append(arc.res.T.ravel())
            if k < len(self.arcs) - 1:
                lo, hi = z[:, -1], self.view(Z, k + 1)[:, 0]
                cond = p.junctions[k]
                extra = cond.c @ lo[:n] - cond.d if cond is not None else lo[n + 1] - p.tau[k + 1]
                conds.append(np.concatenate((lo[:n] - hi[:n], [lo[n + 1] - hi[n + 1], extra])))
                parts.append(conds[-1])
        z = self.arcs[-1].z
        conds.append(np.concatenate((p.A1 @ z[:n, -1] - p.b1, [z[n + 1, -1] - p.tau[-1]])))
        parts.append(conds[-1])
        return np.concatenate(parts), np.concatenate(conds)

    def jacobian(self) -> Array:
        """The Newton matrix at the last ``residual``, in LAPACK band storage (for dgbtrf)."""
        ab = self.base.copy(order="F")
        flat = ab.T.reshape(-1)
        eye = np.eye(self.na)
        for k, (arc, (i_left, i_right)) in enumerate(zip(self.arcs, self.index, strict=True)):
            dG, dM = self.p.dG(k, arc.z), self.p.dG(k, arc.z_mid)
            ds = arc.ds[:, None, None]
            left = -eye - ds / 6.0 * (dG[:-1] + 4.0 * dM @ (0.5 * eye + 0.125 * ds * dG[:-1]))
            right = eye - ds / 6.0 * (dG[1:] + 4.0 * dM @ (0.5 * eye - 0.125 * ds * dG[1:]))
            flat[i_left] = left.ravel()
            flat[i_right] = right.ravel()
        return ab

    def converged(self, cond: Array, tol: float) -> bool:
        """``solve_bvp``'s Newton test (1.5 orders below tol), floored at rounding."""
        for arc in self.arcs:
            tol_r = 2.0 / 3.0 * arc.ds * 5e-2 * tol
            scale = np.abs(arc.z[:, 1:]) + np.abs(arc.z[:, :-1])
            if np.any(np.abs(arc.res) >= tol_r * (1.0 + np.abs(arc.G_mid)) + _ROUNDING * scale):
                return False
        return bool(np.all(np.abs(cond) < tol))

    def rms_residuals(self) -> list[Array]:
        """rms relative residual of each interval at the last ``residual`` (``solve_bvp``'s
        ``estimate_rms_residuals``: 5-point Lobatto quadrature, residuals 0 at the nodes)."""
        out = []
        for k, arc in enumerate(self.arcs):
            ds = arc.ds
            # what rounding alone leaves in a slope (z_{i+1} - z_i) / ds: not counted
            floor = 1.5 * _ROUNDING * (np.abs(arc.z[:, 1:]) + np.abs(arc.z[:, :-1])) / ds

            def relative(r: Array, F: Array, floor: Array = floor) -> Array:
                return np.sum((np.maximum(np.abs(r) - floor, 0.0) / (1.0 + np.abs(F))) ** 2, 0)

            total = 32.0 / 45.0 * relative(1.5 * arc.res / ds, arc.G_mid)
            for theta in (0.5 * (1.0 + _LOBATTO), 0.5 * (1.0 - _LOBATTO)):
                z, dz = _hermite(arc.z, arc.G, ds, theta)
                F = self.p.G(k, z)
                total += 49.0 / 90.0 * relative(dz - F, F)
            out.append(np.sqrt(0.5 * total))
        return out

    def splines(self, rows: slice) -> list[CubicHermiteSpline]:
        """The collocation spline of each arc in s at the last ``residual``."""
        return [CubicHermiteSpline(a.s, a.z[rows], a.G[rows], axis=1) for a in self.arcs]


def _hermite(z: Array, G: Array, ds: Array, theta: float) -> tuple[Array, Array]:
    """The cubic Hermite interpolant and its derivative at fraction ``theta`` of each interval."""
    t2, t3 = theta**2, theta**3
    h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + theta, -2 * t3 + 3 * t2, t3 - t2
    d00, d10, d01, d11 = (
        6 * t2 - 6 * theta,
        3 * t2 - 4 * theta + 1,
        -6 * t2 + 6 * theta,
        3 * t2 - 2 * theta,
    )
    z0, z1, G0, G1 = z[:, :-1], z[:, 1:], G[:, :-1], G[:, 1:]
    value = h00 * z0 + h10 * ds * G0 + h01 * z1 + h11 * ds * G1
    slope = (d00 * z0 + d01 * z1) / ds + d10 * G0 + d11 * G1
    return value, slope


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
    problem = _Problem(
        rhs=tuple(rhs),
        A0=A0,
        b0=np.asarray(start[1], dtype=float).ravel(),
        A1=A1,
        b1=np.asarray(end[1], dtype=float).ravel(),
        junctions=tuple(junctions),
        tau=np.concatenate(([0.0], np.asarray(t_junctions, dtype=float), [T])),
    )
    mesh = _Mesh(problem, meshes)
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
            splines = mesh.splines(slice(None))
            new = [
                np.sort(
                    np.concatenate(
                        (s, 0.5 * (s[i1] + s[i1 + 1]), (2 * s[i2] + s[i2 + 1]) / 3,
                         (s[i2] + 2 * s[i2 + 1]) / 3)
                    )
                )
                for s, i1, i2 in zip((a.s for a in mesh.arcs), insert_1, insert_2, strict=True)
            ]  # fmt: skip
            mesh = _Mesh(problem, new)
            Z = np.concatenate([sp(s).T.ravel() for sp, s in zip(splines, new, strict=True)])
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


def _newton(mesh: _Mesh, Z: Array, tol: float) -> tuple[Array, Array, int]:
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
