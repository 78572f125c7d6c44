"""Quadratic-optimal control of paper A, Sec. 3.5: LQ gain, saturated LQ, optimal bounded control.

Index, Eq. (10): S = (1/2) int_0^inf (q1 (x1 - x1f)^2 + q2 x2^2 + R u^2) dt, q1 = 50, q2 = 1,
R = 240, x0 = 0. Models: dx1 = x2, dx2 = gain u - drag(x2)
(``servo_cli.papers.gorczyca.mse.dynamics``).

Hamiltonian and adjoint (derived here; u maximises H):
H = psi1 x2 + psi2 (gain u - drag(x2)) - (q1/2) (x1 - x1f)^2 - (1/2) (q2 x2^2 + R u^2),
psi1' = -dH/dx1 = q1 (x1 - x1f), psi2' = -dH/dx2 = -psi1 + drag'(x2) psi2 + q2 x2, and
u = sat((gain / R) psi2). With gain = c, q1 = 50, q2 = 1 these are the equations printed in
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
from dataclasses import replace
from typing import cast

import numpy as np
from numpy.typing import NDArray

from servo_cli.errors import SolverError
from servo_cli.numerics import portable
from servo_cli.numerics.collocation_mesh import ROUNDING
from servo_cli.numerics.dop853 import integrate
from servo_cli.papers.gorczyca.mse.bvp import (
    T_CONTINUATION,
    TOL_CONTINUATION,
    FixedSolution,
    hamiltonian,
)
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.mse.lq import (
    Model,
    QuadraticIndex,
    lq_gain,
    tail_integrals,
    tail_riccati,
    tail_value,
)
from servo_cli.papers.gorczyca.mse.lq_kernel import constants, saturated_lq
from servo_cli.papers.gorczyca.mse.quadratic_level import Converged, Level, Log, solve_level
from servo_cli.papers.gorczyca.mse.solution import (
    BANG_MINUS,
    BANG_PLUS,
    INTERIOR,
    Arc,
    OptimalControl,
)
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

Array = NDArray[np.float64]


def solve_quadratic(
    model: Model,
    index: QuadraticIndex,
    T: float = 30.0,
    x0: Sequence[float] = (0.0, 0.0),
    tol_u: float = 1e-6,
    tol_bvp: float = 1e-7,
    max_iter: int = 12,
    alpha_path: Sequence[float] = (10.0, 50.0, 250.0),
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
    then check along the solution the maximum condition u = sat((gain / R) psi2) and, on the
    nonlinear model, that x2 keeps the sign of each arc's branch of g. The worst violation of the
    maximum condition is repaired first: where (gain / R) |psi2| > 1 on an interior arc a bang arc
    sgn(psi2) is inserted over that interval; where it is < 1 on a bang arc, that part becomes
    interior. Then a velocity-sign violation: the arc is split where x2 crosses zero. The previous
    solution is the next guess.

    On the nonlinear model the loop runs first for the smoother models alpha in ``alpha_path``
    (those below the model's alpha, Eq. 16), then for the model itself, on a 10 s horizon with a
    free end, and last on the requested problem; each level starts from the previous level's
    structure and solution. Newton's method on the canonical equations does not converge from the LQ
    guess at alpha = 1000, where friction switches within |x2| ~ 1e-3 rad/s, but follows this
    homotopy (alpha = 10, 50, 250, a factor of 5 a level). A level whose Newton iterations fail from
    the previous level's solution is retried after one at the geometric mean of their alphas
    (``_halved_step``, at most ``_MAX_HALVINGS`` in a solve): x1f = 6 rad needs alpha = 112 before
    250, R = 60 on the path 10, 50 needs alpha = 224 before 1000, and each gives the S of a fixed
    path of 12 levels to 2e-16 relative. An arc that the canonical equations shrink to zero length
    (``ArcCollapsedError``) is dropped and the structure solved again (q1 = 200: four arcs at alpha
    = 10, three from alpha = 50). Only the last level is the result.

    Residuals reported: ``max_condition`` max |u - sat((gain / R) psi2)|; ``collocation`` the
    largest relative collocation residual; ``hamiltonian`` max |H(t) - H(0)| (H is constant on an
    optimal solution of this autonomous problem, and 0 for the infinite horizon); ``H_0`` = H(0);
    ``junction_jump`` max |H(t_j+) - H(t_j-)|; ``branch`` max over arcs of -(branch) x2 (> 0 if x2
    has the wrong sign). Three of them are zero by construction, up to rounding: u = sat((gain /
    R) psi2) holds exactly inside the arcs and to rounding at a junction (where the junction
    condition fixes (gain / R) psi2 = u_b), the jumps are zero by the junction conditions, and x2
    is 0 where an arc changes branch (the condition x2(t_j) = 0). Their rounding (about 1e-16,
    6e-14 and 1e-31 on exp5) moves with the last bit of any input, so each is written exactly 0
    at or below its noise floor, ``ROUNDING`` (16 ulps) times the magnitude it is computed from:
    1 for max_condition (|u| <= 1), the sum of the magnitudes of H's terms at the junction for a
    jump (``bvp.hamiltonian_scale``), max |x2| for branch. A velocity sample |x2| at or below
    ``ROUNDING`` max |x2| is stored as 0 for the same reason (the sample at the junction where x2
    changes sign: 1e-31 rad/s there, against a neighbour at 9e-8).

    Raises
    ------
    SolverError
        If the BVP fails or the maximum principle is not met in ``max_iter`` iterations.
    """
    start = time.perf_counter()
    am = AffineModel.of(model)
    levels: list[tuple[Model, float, bool]] = [(model, T, True)]
    if isinstance(model, NonlinearServo):
        T0 = min(T, T_CONTINUATION)
        path = [replace(model, alpha=a) for a in alpha_path if a < model.alpha] + [model]
        levels = [(m, T0, False) for m in path] + levels
    guess, arcs, junctions = _lq_start(levels[0][0], index, levels[0][1], x0)
    log = Log()
    T_prev = levels[0][1]
    n_level, halvings = 0, 0
    while n_level < len(levels):
        level, T_level, tail = levels[n_level]
        prefix = ""
        if len(levels) > 1:  # several levels only on the nonlinear model's homotopy in alpha
            alpha = cast(NonlinearServo, level).alpha
            prefix = f"alpha = {alpha:g}, T = {T_level:g} s{' + tail' if tail else ''}: "
        start_guess = guess
        if T_level > T_prev:
            start_guess = _extend_guess(
                guess, AffineModel.of(level), index, arcs[-1].branch, T_prev
            )
        problem = Level(level, T_level, tail, tol_bvp if tail else TOL_CONTINUATION, prefix)
        try:
            last = solve_level(problem, am, index, arcs, junctions, start_guess, x0, tol_u,
                               max_iter, log)  # fmt: skip
        except SolverError as exc:
            step = _halved_step(levels, n_level, halvings)
            if step is None:
                raise
            levels.insert(n_level, (step, T_level, False))
            halvings += 1
            alpha_mid = cast(NonlinearServo, step).alpha
            log.history.append(f"{prefix}failed ({exc}); first alpha = {alpha_mid:.4g}")
            continue
        guess, arcs, T_prev = last.guess, last.arcs, T_level
        junctions = list(last.sol.junctions[1:-1])
        n_level += 1
    return _result(model, index, last, log, start)


_MAX_HALVINGS = 6  # homotopy steps a solve may split (each a geometric mean of its ends)


def _halved_step(levels: list[tuple[Model, float, bool]], i: int, halvings: int) -> Model | None:
    """The model halfway (geometrically) in alpha before level ``i``, or None if it has none.

    A level of the alpha homotopy whose Newton iterations fail from the previous level's
    solution is retried after one at the geometric mean of the two alphas; the first level (from
    the LQ guess) and the last (the horizon, not alpha, changes) cannot be split.
    """
    if i == 0 or halvings >= _MAX_HALVINGS or levels[i][2]:
        return None
    before, this = cast(NonlinearServo, levels[i - 1][0]), cast(NonlinearServo, levels[i][0])
    if this.alpha < 1.2 * before.alpha:
        return None
    return replace(this, alpha=float(np.sqrt(before.alpha * this.alpha)))


def _extend_guess(
    guess: Callable[[Array], Array],
    am: AffineModel,
    index: QuadraticIndex,
    branch: int,
    T_prev: float,
) -> Callable[[Array], Array]:
    """Extend a guess beyond T_prev by the optimal linearised tail z' = (A - B K) z, psi = -P z."""
    P = tail_riccati(am, index, branch)
    d = float(am.drag(0.0, branch)[1])
    A_cl = np.array(
        [[0.0, 1.0], [-(am.gain**2) * P[0, 1] / index.R, -d - am.gain**2 * P[1, 1] / index.R]]
    )
    xf = np.array([index.x1f, 0.0])
    y_end = guess(np.array([T_prev]))[:, 0]
    w, V = np.linalg.eig(A_cl)
    c0 = np.linalg.solve(V, y_end[:2] - xf)

    def extended(t: Array) -> Array:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        y = guess(np.minimum(t, T_prev)).copy()
        late = t > T_prev
        z = np.real(V @ (c0[:, None] * _exp(np.outer(w, t[late] - T_prev))))
        y[0, late], y[1, late] = z[0] + xf[0], z[1]
        y[2:4, late] = -(P @ z)
        y[4, late] = y_end[4]
        return y

    return extended


def _exp(a: NDArray[np.float64] | NDArray[np.complex128]) -> Array | NDArray[np.complex128]:
    """exp of a real or complex array by ``servo_cli.numerics.portable``: the same bits on every CPU
    (numpy's own exp takes SVML's loop on AVX-512). cos b is sin(b + pi/2), within an ulp of
    b + pi/2 of it: enough for the Newton guess this serves."""
    if not np.iscomplexobj(a):
        return portable.exp(a)
    b = a.imag
    return portable.exp(a.real) * (portable.sin(b + np.pi / 2) + 1j * portable.sin(b))


def _lq_start(
    model: Model, index: QuadraticIndex, T: float, x0: Sequence[float]
) -> tuple[Callable[[Array], Array], list[Arc], list[float]]:
    """Initial structure and guess from the saturated LQ control u = sat(-K z), psi = -P z.

    K and P are those of a linear model: the linear model itself, or for Eq. (16) the model
    dx2 = a x2 + c u with a the slope of the least-squares line through drag on [0.05, 3] rad/s.
    The first structure is that of the saturated LQ control (bang arcs where it saturates,
    interior arcs elsewhere), the simplest one compatible with the bounds; its switching times
    and the trajectory are only a starting point for the Newton iterations of the BVP. The closed
    loop is integrated by the compiled DOP853 (``lq_kernel.saturated_lq``).
    """
    am = AffineModel.of(model)
    if isinstance(model, LinearServo):
        a = model.a
    else:
        v = np.linspace(0.05, 3.0, 60)
        a = -float(np.polyfit(v, am.drag(v, 1)[0], 1)[0])
    K, P = lq_gain(a, am.gain, index)
    xf = np.array([index.x1f, 0.0])

    def u_sat(y: Array) -> Array:
        return np.clip(-(K @ (y[:2] - xf.reshape(2, *([1] * (y.ndim - 1))))), -1.0, 1.0)

    c = constants(am.gain, index.x1f, index.q1, index.q2, index.R, K, not am.has_branches, am.p)
    sol = integrate(saturated_lq, c, 0.0, np.array([*x0, 0.0]), 0.0, T, 1e-10, 1e-12)
    t = np.linspace(0.0, min(T, 20.0), 20_001)
    u_t = u_sat(sol.at(t).T)
    kind = np.round(u_t).astype(int) * (np.abs(u_t) >= 1.0)
    change = np.flatnonzero(np.diff(kind)) + 1
    branch = 1 if index.x1f >= x0[0] or not am.has_branches else -1
    label = {1: BANG_PLUS, -1: BANG_MINUS, 0: INTERIOR}
    arcs = [Arc(label[int(kind[i])], branch) for i in np.concatenate(([0], change))]
    if arcs[-1].control != INTERIOR:
        arcs.append(Arc(INTERIOR, branch))
        change = np.append(change, t.size - 1)

    def guess(tt: Array) -> Array:
        y = sol.at(np.atleast_1d(tt)).T
        psi = -(P @ (y[:2] - xf[:, None]))
        return np.vstack((y[0], y[1], psi[0], psi[1], y[2]))

    return guess, arcs, [float(t[i]) for i in change]


def _result(
    model: Model, index: QuadraticIndex, last: Converged, log: Log, start: float
) -> OptimalControl:
    """Assemble the OptimalControl of the last level's converged structure."""
    sol, t, y, u, u_mp, wrong_sign = last.sol, last.t, last.y, last.u, last.u_mp, last.wrong_sign
    am = AffineModel.of(model)
    H = np.empty(t.size)
    _, _, k = sol.evaluate(t)
    for j, arc in enumerate(sol.arcs):
        sel = k == j
        H[sel] = hamiltonian(arc, am, index, y[:, sel])
    T = float(sol.junctions[-1])
    z = np.array([y[0, -1] - index.x1f, y[1, -1]])
    x2_scale = float(np.max(np.abs(y[1])))
    jumps = [_floored(abs(v), s) for v, s in zip(sol.jumps, sol.jump_scales, strict=True)]
    residuals = {
        "max_condition": _floored(float(np.max(np.abs(u - u_mp))), 1.0),
        "collocation": sol.rms_residual,
        "hamiltonian": float(np.max(np.abs(H - H[0]))),
        "H_0": float(H[0]),
        "junction_jump": max(jumps, default=0.0),
        "branch": _floored(max(float(np.max(wrong_sign)), 0.0), x2_scale),
    }
    x = y[:2].T.copy()
    x[np.abs(x[:, 1]) <= ROUNDING * x2_scale, 1] = 0.0
    branch = sol.arcs[-1].branch
    integrals = _integrals(sol, index) + tail_integrals(am, index, z, branch)
    return OptimalControl(
        problem="quadratic",
        arcs=sol.arcs,
        switching_times=tuple(float(v) for v in sol.junctions[1:-1]),
        T=T,
        S=sol.S,
        t=t,
        x=x,
        u=u,
        psi=y[2:4].T.copy(),
        residuals=residuals,
        iterations=log.iterations,
        history=tuple(log.history),
        solve_time=time.perf_counter() - start,
        remainder=tail_value(am, index, z, branch),
        integrals=(float(integrals[0]), float(integrals[1]), float(integrals[2])),
        _u_of_t=lambda tt: sol.evaluate(tt)[1],
    )


def _floored(value: float, scale: float) -> float:
    """``value``, or exactly 0.0 at or below its noise floor ``ROUNDING`` x ``scale``: a value
    computed from quantities of magnitude ``scale`` that is zero up to their rounding."""
    return 0.0 if abs(value) <= ROUNDING * scale else float(value)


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
