"""Compiled classical Runge-Kutta integration of every run of a batch between two samples.

A plant supplies its right-hand side as a compiled function of the type ``RHS``:

    rhs(x, u, w, p, out)   out <- dx/dt for the state x (nx,), the held control u, the external
                           input w at that instant (a load torque; 0 when there is none) and
                           the plant's constants p (its ``kernel_params``)

compiled by numba with that signature (``numba.njit(RHS_SIGNATURE, cache=True)``). ``advance``
integrates each run (a row of the states) on its own, so a run's result never depends on the
batch it is in. The arithmetic is IEEE-754 operations in a fixed order, with no fused
multiply-add (numba contracts none without ``fastmath``), so the same inputs give the same bits on
every CPU; transcendental functions in a right-hand side come from ``servo_cli.portable``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numba import njit, types
from numpy.typing import NDArray

Array = NDArray[np.float64]
RhsFunction = Callable[[Array, float, float, Array, Array], None]
"""What a compiled right-hand side is to Python: rhs(x, u, w, p, out)."""

_VEC = types.float64[::1]
RHS_SIGNATURE = types.void(_VEC, types.float64, types.float64, _VEC, _VEC)
"""Signature of a plant's compiled right-hand side: (x, u, w, p, out) -> None."""
RHS = types.FunctionType(RHS_SIGNATURE)

_MAT = types.float64[:, ::1]
_ADVANCE = _MAT(RHS, _MAT, _MAT, _VEC, types.float64[:, :, ::1], types.float64, types.int64)


@njit(_ADVANCE, cache=True)
def advance(
    rhs: RhsFunction, p: Array, X: Array, U: Array, W: Array, h: float, substeps: int
) -> Array:
    """Return the states after ``substeps`` RK4 steps of length ``h`` with the controls held.

    Parameters
    ----------
    rhs : compiled function of type ``RHS``
        The plant's right-hand side.
    p : numpy.ndarray
        The plant's constants, passed to ``rhs``: shape (1, P) for all runs, or (N, P), one row
        per run (a batch of plants that differ, ``servo_cli.build.stack``; see ``constants``).
    X : numpy.ndarray
        States (N, nx), one row per run.
    U : numpy.ndarray
        Controls (N,), held over the whole interval (zero-order hold).
    W : numpy.ndarray
        External input (N, substeps, 3) at the three stage instants (t, t + h/2, t + h) of each
        step, or of shape (N, 0, 3) for none (then w = 0).

    Each step is x + (h/6)(k1 + 2 k2 + 2 k3 + k4), evaluated as
    ``(((2 k2 + k1) + 2 k3) + k4) (h / 6) + x``, and the stages as ``(h/2) k + x``.
    """
    n_runs, nx = X.shape
    out = np.empty_like(X)
    x = np.empty(nx)
    tmp = np.empty(nx)
    k1 = np.empty(nx)
    k2 = np.empty(nx)
    k3 = np.empty(nx)
    k4 = np.empty(nx)
    half = 0.5 * h
    sixth = h / 6.0
    loaded = W.shape[1] > 0
    for i in range(n_runs):
        for m in range(nx):
            x[m] = X[i, m]
        u = U[i]
        pi = p[i] if p.shape[0] > 1 else p[0]
        for j in range(substeps):
            w0 = W[i, j, 0] if loaded else 0.0
            wh = W[i, j, 1] if loaded else 0.0
            w1 = W[i, j, 2] if loaded else 0.0
            rhs(x, u, w0, pi, k1)
            for m in range(nx):
                tmp[m] = half * k1[m] + x[m]
            rhs(tmp, u, wh, pi, k2)
            for m in range(nx):
                tmp[m] = half * k2[m] + x[m]
            rhs(tmp, u, wh, pi, k3)
            for m in range(nx):
                tmp[m] = h * k3[m] + x[m]
            rhs(tmp, u, w1, pi, k4)
            for m in range(nx):
                x[m] = (((2.0 * k2[m] + k1[m]) + 2.0 * k3[m]) + k4[m]) * sixth + x[m]
        for m in range(nx):
            out[i, m] = x[m]
    return out


_EVALUATE = _MAT(RHS, _MAT, _MAT, _VEC, _VEC)


@njit(_EVALUATE, cache=True)
def evaluate(rhs: RhsFunction, p: Array, X: Array, U: Array, W: Array) -> Array:
    """Return dx/dt (N, nx) of every row of ``X`` for the controls ``U`` and inputs ``W`` (N,)."""
    n_runs, nx = X.shape
    out = np.empty_like(X)
    x = np.empty(nx)
    k = np.empty(nx)
    for i in range(n_runs):
        for m in range(nx):
            x[m] = X[i, m]
        rhs(x, U[i], W[i], p[i] if p.shape[0] > 1 else p[0], k)
        for m in range(nx):
            out[i, m] = k[m]
    return out


def constants(*values: float | Array) -> Array:
    """Return a plant's constants as the rows ``advance`` takes: (1, P), or (N, P) if any is
    an array of one value per run (a stacked plant)."""
    cols = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in values))
    return np.ascontiguousarray(np.stack(cols, axis=-1).reshape(-1, len(values)))


class CompiledPlant:
    """Base of a plant with a compiled right-hand side: ``kernel()`` gives (rhs, constants).

    ``rhs(x, u, w)`` evaluates it on arrays: ``x`` (N, nx), ``u`` (N,), the external input ``w``
    a scalar or (N,) (0: none). The simulator integrates with ``advance``; other code (solvers,
    figures, tests) calls ``rhs``, so both use one implementation.
    """

    def kernel(self) -> tuple[RhsFunction, Array]:
        """Return the compiled right-hand side (type ``RHS``) and its constants ``p``."""
        raise NotImplementedError

    def rhs(self, x: Array, u: Array, w: float | Array = 0.0) -> Array:
        """Return dx/dt for states ``x`` (N, nx), controls ``u`` (N,) and inputs ``w``."""
        X = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=np.float64)))
        n = X.shape[0]
        U = np.array(np.broadcast_to(np.asarray(u, dtype=np.float64), (n,)))  # a writable copy
        W = np.array(np.broadcast_to(np.asarray(w, dtype=np.float64), (n,)))
        rhs, p = self.kernel()
        return evaluate(rhs, p, X, U, W)
