"""The mesh of ``collocation.solve_multiarc``: unknowns, equations and the banded Newton matrix.

Arc k maps to s in [0, 1] on a mesh of its own, with z = (y, h, t) and dz/ds = (h f_k(y), 0, h);
the collocation spline is C1 cubic with its derivative equal to dz/ds at the nodes and the
midpoints (4th-order Lobatto IIIA, as ``scipy.integrate.solve_bvp``); the residual estimate is
5-point Lobatto quadrature. See ``collocation`` for the layout and the conditions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline

from servo_cli.numerics.compiled import njit

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]


class ArcRhs(Protocol):
    """f_k(y) for y of shape (n, N) -> (f (n, N), df/dy (n, n, N)); without ``jacobian`` the
    second may be empty (the residuals need f alone, the Newton matrix both)."""

    def __call__(self, y: Array, jacobian: bool = True) -> tuple[Array, Array]: ...


LOBATTO = (3.0 / 7.0) ** 0.5  # the two inner 5-point Lobatto nodes, at 0.5 +- this / 2

# A collocation residual z_{i+1} - z_i - ... cannot fall below the rounding of its terms, nor a
# slope (z_{i+1} - z_i) / ds below that over ds: the Newton test of solve_bvp (1.5 orders below
# tol) and the residual estimate are floored at this many ulps of |z_i| + |z_{i+1}|. Without it,
# on a quadratic index at tol = 1e-7 whose running cost S ~ 423 (exp5; its slope near rest
# is ~1e-8) makes Newton spend its iterations on halved steps that rounding cannot tell apart,
# and makes the residual estimate grow as the mesh is refined (27,857 nodes, then the limit).
ROUNDING = 16 * np.finfo(float).eps


@dataclass(frozen=True)
class JunctionCondition:
    """A free junction: ``c . y = d`` holds at it (its time is an unknown)."""

    c: Array
    d: float


@dataclass(frozen=True)
class Problem:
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
        G[:n] = z[n] * self.rhs[k](z[:n], False)[0]
        G[n + 1] = z[n]
        return G


@dataclass
class Arc:
    """One arc on its mesh: the collocation quantities of the last evaluation."""

    s: Array
    ds: Array
    z: Array = field(default_factory=lambda: np.zeros((0, 0)))
    G: Array = field(default_factory=lambda: np.zeros((0, 0)))
    z_mid: Array = field(default_factory=lambda: np.zeros((0, 0)))
    G_mid: Array = field(default_factory=lambda: np.zeros((0, 0)))
    res: Array = field(default_factory=lambda: np.zeros((0, 0)))


class Mesh:
    """The unknowns, equations and banded Newton matrix of the problem on one set of meshes."""

    def __init__(self, problem: Problem, meshes: Sequence[Array]) -> None:
        self.p = problem
        self.collapsed: int | None = None  # the arc of a status-5 failure
        n = problem.n
        self.na = na = n + 2
        self.arcs = [Arc(s, np.diff(s)) for s in (np.asarray(m, dtype=float) for m in meshes)]
        sizes = np.array([a.s.size for a in self.arcs])
        self.offsets = np.concatenate(([0], np.cumsum(sizes)[:-1])) * na
        self.size = int(sizes.sum()) * na
        self.nodes = int(sizes.sum())
        self.h_index = np.arange(n, self.size, na)  # each node's copy of its arc's duration
        self.h_arc = np.repeat(np.arange(len(self.arcs)), sizes)
        r0 = problem.A0.shape[0]
        # the blocks with constant values: (first row, first column, values); the collocation
        # blocks (their values change with every Newton iteration) of arc k start at row
        # row(k) + na i and column offsets[k] + na i for interval i (the left one, the right one
        # na columns further)
        fixed: list[tuple[IntArray, IntArray, Array]] = []
        first = np.zeros((r0 + 1, na))
        first[:r0, :n] = problem.A0
        first[r0, n + 1] = 1.0  # t(0) = 0
        fixed.append((np.array([0]), np.array([0]), first[None]))
        for k, arc in enumerate(self.arcs):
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
        self._ab = np.empty_like(self.base, order="F")
        flat = self.base.T.reshape(-1)  # F-ordered: .T is C-contiguous, so this is a view
        for r, c, v in fixed:
            pos = self._flat(r, c, v.shape[1:])
            flat[pos.ravel()] = np.broadcast_to(v, pos.shape).ravel()
        for k in range(len(self.arcs)):  # both blocks of every interval lie in the band
            self._flat(np.array([self.row(k)]), np.array([self.offsets[k]]), (na, 2 * na))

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
        """The Newton matrix at the last ``residual``, in LAPACK band storage (for dgbtrf).

        The constant entries are copied into a buffer of the mesh (dgbtrf factors in place, so
        each matrix starts from them again), then each arc's collocation blocks are written.
        """
        n = self.p.n
        np.copyto(self._ab, self.base)
        flat = self._ab.T.reshape(-1)
        for k, arc in enumerate(self.arcs):
            F, J = self.p.rhs[k](arc.z[:n])
            F_mid, J_mid = self.p.rhs[k](arc.z_mid[:n])
            _collocation_blocks(
                flat,
                self.row(k),
                int(self.offsets[k]),
                self.ld,
                self.kl + self.ku,
                F,
                J,
                np.ascontiguousarray(arc.z[n]),
                F_mid,
                J_mid,
                np.ascontiguousarray(arc.z_mid[n]),
                arc.ds,
            )
        return self._ab

    def converged(self, cond: Array, tol: float) -> bool:
        """``solve_bvp``'s Newton test (1.5 orders below tol), floored at rounding."""
        for arc in self.arcs:
            tol_r = 2.0 / 3.0 * arc.ds * 5e-2 * tol
            scale = np.abs(arc.z[:, 1:]) + np.abs(arc.z[:, :-1])
            if np.any(np.abs(arc.res) >= tol_r * (1.0 + np.abs(arc.G_mid)) + ROUNDING * scale):
                return False
        return bool(np.all(np.abs(cond) < tol))

    def rms_residuals(self) -> list[Array]:
        """rms relative residual of each interval at the last ``residual`` (``solve_bvp``'s
        ``estimate_rms_residuals``: 5-point Lobatto quadrature, residuals 0 at the nodes)."""
        out = []
        for k, arc in enumerate(self.arcs):
            ds = arc.ds
            # what rounding alone leaves in a slope (z_{i+1} - z_i) / ds: not counted
            floor = 1.5 * ROUNDING * (np.abs(arc.z[:, 1:]) + np.abs(arc.z[:, :-1])) / ds

            def relative(r: Array, F: Array, floor: Array = floor) -> Array:
                return np.sum((np.maximum(np.abs(r) - floor, 0.0) / (1.0 + np.abs(F))) ** 2, 0)

            total = 32.0 / 45.0 * relative(1.5 * arc.res / ds, arc.G_mid)
            for theta in (0.5 * (1.0 + LOBATTO), 0.5 * (1.0 - LOBATTO)):
                z, dz = hermite(arc.z, arc.G, ds, theta)
                F = self.p.G(k, z)
                total += 49.0 / 90.0 * relative(dz - F, F)
            out.append(np.sqrt(0.5 * total))
        return out

    def splines(self, rows: slice) -> list[CubicHermiteSpline]:
        """The collocation spline of each arc in s at the last ``residual``."""
        return [CubicHermiteSpline(a.s, a.z[rows], a.G[rows], axis=1) for a in self.arcs]


@njit(inline="always")
def _dG(out: Array, F: Array, J: Array, h: Array, i: int) -> None:
    """out <- d(dz/ds)/dz at column i for z = (y, h, t), dz/ds = (h f(y), 0, h) (na x na)."""
    n = F.shape[0]
    out[:] = 0.0
    for r in range(n):
        for c in range(n):
            out[r, c] = h[i] * J[r, c, i]
        out[r, n] = F[r, i]
    out[n + 1, n] = 1.0


@njit(cache=True)
def _collocation_blocks(
    flat: Array,
    row: int,
    col: int,
    ld: int,
    diagonal: int,
    F: Array,
    J: Array,
    h: Array,
    F_mid: Array,
    J_mid: Array,
    h_mid: Array,
    ds: Array,
) -> None:
    """Write each interval's two blocks of the Newton matrix into the band array.

    The derivative of interval i's residual z_{i+1} - z_i - (ds/6)(G_i + 4 G_mid + G_{i+1}),
    with z_mid = (z_i + z_{i+1}) / 2 - (ds/8)(G_{i+1} - G_i), with respect to z_i (left) and
    z_{i+1} (right):

        left  = -I - (ds/6) (dG_i     + 4 dM_i (I/2 + (ds/8) dG_i))
        right =  I - (ds/6) (dG_{i+1} + 4 dM_i (I/2 - (ds/8) dG_{i+1}))

    with dG = d(dz/ds)/dz at the nodes and dM at the midpoints, formed from f (F), df/dy (J)
    and the duration h there. Interval i's left block starts at (row + na i, col + na i) of the
    matrix, its right block na columns further; entry (r, c) of the matrix is
    ``flat[c ld + diagonal + r - c]`` (LAPACK band storage, F order, ``diagonal`` = kl + ku).
    """
    n = F.shape[0]
    na = n + 2
    A = np.empty((na, na))
    B = np.empty((na, na))
    M = np.empty((na, na))
    MA = np.zeros((na, na))
    MB = np.zeros((na, na))
    for i in range(ds.size):
        d = ds[i]
        _dG(A, F, J, h, i)
        _dG(B, F, J, h, i + 1)
        _dG(M, F_mid, J_mid, h_mid, i)
        # 4 dM (I/2 +- (ds/8) dG) = 2 dM +- (ds/2) dM dG; in dM dG only rows r < n, columns
        # c <= n and inner indices q < n are non-zero (dG's row n is 0 and its row n + 1 is the
        # unit row of column n, which meets dM's zero column n + 1)
        for r in range(n):
            for c in range(n + 1):
                a, b = 0.0, 0.0
                for q in range(n):
                    a += M[r, q] * A[q, c]
                    b += M[r, q] * B[q, c]
                MA[r, c], MB[r, c] = a, b
        for r in range(na):
            rr = row + na * i + r
            for c in range(na):
                one = 1.0 if r == c else 0.0
                cc = col + na * i + c
                left = A[r, c] + 2.0 * M[r, c] + 0.5 * d * MA[r, c]
                right = B[r, c] + 2.0 * M[r, c] - 0.5 * d * MB[r, c]
                flat[cc * ld + diagonal + rr - cc] = -one - d / 6.0 * left
                cc += na
                flat[cc * ld + diagonal + rr - cc] = one - d / 6.0 * right


def hermite(
    z: Array, G: Array, ds: Array, theta: float, at: IntArray | slice = slice(None)
) -> tuple[Array, Array]:
    """The cubic Hermite interpolant and its derivative at fraction ``theta`` of the intervals
    ``at`` (all by default): node values z (n, N), slopes G, interval lengths ds (N - 1,)."""
    t2, t3 = theta**2, theta**3
    h00, h10, h01, h11 = 2 * t3 - 3 * t2 + 1, t3 - 2 * t2 + theta, -2 * t3 + 3 * t2, t3 - t2
    d00, d10, d01, d11 = (
        6 * t2 - 6 * theta,
        3 * t2 - 4 * theta + 1,
        -6 * t2 + 6 * theta,
        3 * t2 - 2 * theta,
    )
    z0, z1, G0, G1, d = z[:, :-1][:, at], z[:, 1:][:, at], G[:, :-1][:, at], G[:, 1:][:, at], ds[at]
    value = h00 * z0 + h10 * d * G0 + h01 * z1 + h11 * d * G1
    slope = (d00 * z0 + d01 * z1) / d + d10 * G0 + d11 * G1
    return value, slope


def refined(arc: Arc, once: IntArray, twice: IntArray) -> tuple[Array, Array]:
    """A finer mesh of ``arc`` and its collocation spline there (``solve_bvp``'s insertion).

    The intervals ``once`` get a node at their middle, the intervals ``twice`` two at their
    thirds; the values at the new nodes are the arc's cubic Hermite spline (its z and slopes G
    at the nodes), the old nodes keep theirs. Returns the mesh and z on it, (na, N').
    """
    s, ds = arc.s, arc.ds
    points = [s, s[once] + 0.5 * ds[once], s[twice] + ds[twice] / 3, s[twice] + 2 * ds[twice] / 3]
    values = [
        arc.z,
        hermite(arc.z, arc.G, ds, 0.5, once)[0],
        hermite(arc.z, arc.G, ds, 1 / 3, twice)[0],
        hermite(arc.z, arc.G, ds, 2 / 3, twice)[0],
    ]
    order = np.argsort(np.concatenate(points), kind="stable")
    return np.concatenate(points)[order], np.concatenate(values, axis=1)[:, order]
