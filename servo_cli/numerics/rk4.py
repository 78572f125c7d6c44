"""Compiled classical Runge-Kutta integration of every run of a batch between two samples.

A plant supplies its right-hand side as a compiled function of the type ``RHS``:

    rhs(x, u, w, p, out)   out <- dx/dt for the state x (nx,), the held control u, the external
                           input w at that instant (a load torque; 0 when there is none) and
                           the plant's constants p (a row of ``constants``)

compiled with that signature (``njit(RHS_SIGNATURE, cache=True)`` of
``servo_cli.numerics.compiled``). ``rk4_lanes`` integrates each run (a row of the states) on its
own, so a run's result never depends on the batch it is in. The arithmetic is IEEE-754 operations in
a fixed order, with no fused multiply-add (numba contracts none without ``fastmath``), so the same
inputs give the same bits on every CPU; transcendental functions in a right-hand side come from
``servo_cli.numerics.portable``.

``advance`` runs it for any plant, calling the right-hand side through a function pointer; a
plant module may compile its own integrator with the right-hand side inlined (about 40 % faster:
``integrator`` in its class, the same body and the same bits, tested), or with the loop over the
runs inside the loop over the steps, which compiles to SIMD code (paper B's ``MotorArm3``: about
3 times faster again, the same bits, tested).
"""

from __future__ import annotations

import contextlib
import itertools
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics.compiled import njit, types

Array = NDArray[np.float64]
RhsFunction = Callable[[Array, float, float, Array, Array], None]
"""What a compiled right-hand side is to Python: rhs(x, u, w, p, out)."""
Integrator = Callable[[Array, Array, Array, Array, Array, float, float, int], Array]
"""A compiled integrator: (p, X, U, levels, t_switch, t0, h, substeps) -> X after the sample."""

_VEC = types.float64[::1]
RHS_SIGNATURE = types.void(_VEC, types.float64, types.float64, _VEC, _VEC)
"""Signature of a plant's compiled right-hand side: (x, u, w, p, out) -> None."""
RHS = types.FunctionType(RHS_SIGNATURE)

_MAT = types.float64[:, ::1]
_F, _I = types.float64, types.int64
INTEGRATOR_SIGNATURE = _MAT(_MAT, _MAT, _VEC, _MAT, _VEC, _F, _F, _I)
"""Signature of a compiled integrator (``Integrator``)."""


@njit(inline="always")
def level_index(t_switch: Array, t: float, start: int) -> int:
    """The number of switch times at or before ``t`` (searching on from ``start``)."""
    k = start
    while k < t_switch.size and t_switch[k] <= t:
        k += 1
    return k


@njit(inline="always")
def rk4_lanes(
    rhs: RhsFunction,
    p: Array,
    X: Array,
    U: Array,
    levels: Array,
    t_switch: Array,
    t0: float,
    h: float,
    substeps: int,
) -> Array:
    """Return the states after ``substeps`` RK4 steps of length ``h`` from ``t0``, controls held.

    Parameters
    ----------
    rhs : compiled function of type ``RHS``
        The plant's right-hand side.
    p : numpy.ndarray
        The plant's constants: shape (1, P) for all runs, or (N, P), one row per run (a batch
        of plants that differ, ``servo_cli.sim.batch.stack``; see ``constants``).
    X : numpy.ndarray
        States (N, nx), one row per run.
    U : numpy.ndarray
        Controls (N,), held over the whole interval (zero-order hold).
    levels, t_switch : numpy.ndarray
        The external input, piecewise constant: ``levels[i, j]`` on
        ``[t_switch[j-1], t_switch[j])`` for run i (``servo_cli.sim.effects.LoadSchedule``), rows
        (N, M + 1) or one row (1, M + 1) for all; ``levels`` of shape (1, 1) holding 0 for none.

    Step j starts at t0 + j h; its stages are at that instant, half a step and a whole step
    later (a switch off the sampling grid falls inside one step, which RK4 then crosses with a
    first-order error on that step only). Each step is x + (h/6)(k1 + 2 k2 + 2 k3 + k4),
    evaluated as ``(((2 k2 + k1) + 2 k3) + k4) (h / 6) + x``, and the stages as ``(h/2) k + x``.
    """
    n_runs, nx = X.shape
    out = np.empty_like(X)
    half = 0.5 * h
    sixth = h / 6.0
    x = np.empty(nx)
    tmp = np.empty(nx)
    k1 = np.empty(nx)
    k2 = np.empty(nx)
    k3 = np.empty(nx)
    k4 = np.empty(nx)
    for i in range(n_runs):
        for m in range(nx):
            x[m] = X[i, m]
        u = U[i]
        pi = p[i] if p.shape[0] > 1 else p[0]
        li = levels[i] if levels.shape[0] > 1 else levels[0]
        k = 0
        for j in range(substeps):
            start = t0 + float(j) * h
            k = level_index(t_switch, start, k)
            w0 = li[k]
            kh = level_index(t_switch, start + half, k)
            wh = li[kh]
            w1 = li[level_index(t_switch, start + h, kh)]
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


@njit(_MAT(RHS, *INTEGRATOR_SIGNATURE.args), cache=True, nogil=True)
def advance(
    rhs: RhsFunction,
    p: Array,
    X: Array,
    U: Array,
    levels: Array,
    t_switch: Array,
    t0: float,
    h: float,
    substeps: int,
) -> Array:
    """``rk4_lanes`` for any plant: its right-hand side called through a function pointer."""
    return rk4_lanes(rhs, p, X, U, levels, t_switch, t0, h, substeps)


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


NO_INPUT = (np.zeros((1, 1)), np.zeros(0))
"""``levels`` and ``t_switch`` of no external input."""

BLOCK = 128
"""Fewest runs per thread: below this, splitting a batch costs more than it saves."""


def cores() -> int:
    """The number of CPUs this process may use (``SERVO_THREADS`` overrides it)."""
    if os.environ.get("SERVO_THREADS", "").isdigit():
        return max(1, int(os.environ["SERVO_THREADS"]))
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextlib.contextmanager
def on_cores(integrate: Integrator, n_runs: int) -> Iterator[Integrator]:
    """Yield ``integrate`` spread over the CPUs: the runs in contiguous blocks, one thread each.

    The compiled integrators release the GIL (``nogil``), so the blocks advance in parallel;
    each run is integrated on its own either way, so the result is the same to the bit as one
    call over all runs. A batch of fewer than ``2 BLOCK`` runs, or one CPU, stays in one call.
    The threads live only inside the ``with`` block (nothing is left to a forked child).
    """
    workers = min(cores(), n_runs // BLOCK)
    if workers < 2:
        yield integrate
        return
    edges = np.linspace(0, n_runs, workers + 1).astype(int)
    with ThreadPoolExecutor(workers, thread_name_prefix="servo-rk4") as pool:

        def spread(
            p: Array,
            X: Array,
            U: Array,
            levels: Array,
            t_switch: Array,
            t0: float,
            h: float,
            substeps: int,
        ) -> Array:
            def block(a: int, b: int) -> Array:
                return integrate(
                    p[a:b] if p.shape[0] > 1 else p,
                    X[a:b],
                    U[a:b],
                    levels[a:b] if levels.shape[0] > 1 else levels,
                    t_switch,
                    t0,
                    h,
                    substeps,
                )

            parts = [pool.submit(block, int(a), int(b)) for a, b in itertools.pairwise(edges)]
            return np.concatenate([part.result() for part in parts])

        yield spread


def constants(*values: float | Array) -> Array:
    """Return a plant's constants as the rows ``rk4_lanes`` takes: (1, P), or (N, P) if any is
    an array of one value per run (a stacked plant)."""
    cols = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in values))
    return np.ascontiguousarray(np.stack(cols, axis=-1).reshape(-1, len(values)))


class CompiledPlant:
    """Base of a plant with a compiled right-hand side: ``kernel()`` gives (rhs, constants).

    ``rhs(x, u, w)`` evaluates it on arrays: ``x`` (N, nx), ``u`` (N,), the external input ``w``
    a scalar or (N,) (0: none). ``integrator()`` is what the simulator calls (``advance`` with
    this right-hand side unless the plant compiles its own); other code (solvers, figures,
    tests) calls ``rhs``, so both use one implementation.
    """

    state_labels: ClassVar[tuple[str, ...]] = ()
    """Each state's name and unit (``servo_cli.sim.simulate.Plant``); a plant class sets them,
    and its measured ``outputs`` (``servo_cli.sim.simulate.Measurement``)."""
    takes_load: bool = False
    """Whether the plant carries the rig's external load torque (the input ``w``)."""

    @property
    def max_step(self) -> float | None:
        """The largest stable RK4 step [s], or None where no step limit applies."""
        return None

    def linearised(self) -> tuple[Array, Array] | None:
        """Return (A, B) of the model linearised about rest, or None where it offers none."""
        return None

    def kernel(self) -> tuple[RhsFunction, Array]:
        """Return the compiled right-hand side (type ``RHS``) and its constants ``p``."""
        raise NotImplementedError

    def integrator(self) -> Integrator:
        """Return the compiled integrator of this plant (``Integrator``)."""
        rhs, _ = self.kernel()

        def generic(
            p: Array,
            X: Array,
            U: Array,
            levels: Array,
            t_switch: Array,
            t0: float,
            h: float,
            substeps: int,
        ) -> Array:
            return advance(rhs, p, X, U, levels, t_switch, t0, h, substeps)

        return generic

    def rhs(self, x: Array, u: Array, w: float | Array = 0.0) -> Array:
        """Return dx/dt for states ``x`` (N, nx), controls ``u`` (N,) and inputs ``w``."""
        X = np.ascontiguousarray(np.atleast_2d(np.asarray(x, dtype=np.float64)))
        n = X.shape[0]
        U = np.array(np.broadcast_to(np.asarray(u, dtype=np.float64), (n,)))  # a writable copy
        W = np.array(np.broadcast_to(np.asarray(w, dtype=np.float64), (n,)))
        rhs, p = self.kernel()
        return evaluate(rhs, p, X, U, W)
