"""One level of the quadratic structural loop of paper A (Sec. 3.5): solve, check, repair.

``solve_level`` solves the canonical BVP of a structure (``bvp.solve_structure``), checks the
maximum condition u = sat((gain / R) psi2) and the sign of x2 on each arc's branch of g along the
solution, repairs the worst violation (a bang or interior arc inserted, an arc split where x2
crosses zero, an arc that shrank to zero dropped) and repeats until the maximum principle holds.
``quadratic.solve_quadratic`` drives it along the homotopy in alpha and the horizon.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from servo_cli.errors import SolverError
from servo_cli.papers.gorczyca.mse.bvp import (
    X2_SIGN_TOL,
    ArcCollapsedError,
    FixedSolution,
    solve_structure,
    structure_label,
)
from servo_cli.papers.gorczyca.mse.dynamics import AffineModel
from servo_cli.papers.gorczyca.mse.lq import Model, QuadraticIndex, tail_riccati
from servo_cli.papers.gorczyca.mse.solution import BANG_MINUS, BANG_PLUS, INTERIOR, Arc

Array = NDArray[np.float64]


@dataclass
class Log:
    """What a solve did: a line per structure tried, and the BVP solves over all levels."""

    history: list[str] = field(default_factory=list)
    iterations: int = 0


@dataclass(frozen=True)
class Level:
    """One problem of the homotopy: the model, its horizon, and whether the tail closes it."""

    model: Model
    T: float
    tail: bool
    """With the linearised tail psi(T) = -P_s (x(T) - xf) (the requested problem), else free."""
    tol: float
    """The collocation tolerance of ``solve_structure``."""
    prefix: str
    """What the history lines of this level begin with."""


@dataclass(frozen=True)
class Converged:
    """A structure on which the maximum principle holds, sampled on its check grid."""

    sol: FixedSolution
    arcs: list[Arc]
    guess: Callable[[Array], Array]
    t: Array
    y: Array
    u: Array
    u_mp: Array
    """sat((gain / R) psi2), the control the maximum condition asks for."""
    wrong_sign: Array
    """-(branch) x2: positive where x2 has the wrong sign for its arc's branch of g."""


def solve_level(
    level: Level,
    am: AffineModel,
    index: QuadraticIndex,
    arcs: list[Arc],
    junctions: list[float],
    guess: Callable[[Array], Array],
    x0: Sequence[float],
    tol_u: float,
    max_iter: int,
    log: Log,
) -> Converged:
    """Repair the structure ``arcs`` until the maximum principle holds on ``level``.

    ``am`` is the requested model's affine form (gain and branches, the same on every level).
    Each BVP solve counts in ``log.iterations``; each structure tried adds a line to
    ``log.history``.

    Raises
    ------
    SolverError
        If a BVP fails or the maximum principle is not met in ``max_iter`` iterations.
    """
    prefix = level.prefix
    for _ in range(max_iter):
        log.iterations += 1
        P_T = (
            tail_riccati(AffineModel.of(level.model), index, arcs[-1].branch)
            if level.tail
            else None
        )
        try:
            sol = solve_structure(
                level.model, index, arcs, junctions, guess, level.T, x0, tol=level.tol, P_T=P_T
            )
        except ArcCollapsedError as exc:  # the structure has one arc too many: drop it
            if len(arcs) == 1:
                raise
            label = structure_label(arcs)
            log.history.append(f"{prefix}{label}: arc {exc.arc} shrank to zero; dropped")
            keep = [i for i in range(len(arcs)) if i != exc.arc]
            arcs, junctions = _merge(
                [arcs[i] for i in keep],
                [float(v) for v in np.delete(junctions, min(exc.arc, len(arcs) - 2))],
            )
            continue
        guess = _as_guess(sol)
        t_chk = _check_grid(sol)
        y, u, k = sol.evaluate(t_chk)
        u_mp = np.clip(am.gain * y[3] / index.R, -1.0, 1.0)
        viol = np.abs(u - u_mp)
        branch = np.array([arcs[j].branch for j in k]) if am.has_branches else np.zeros(k.size)
        wrong_sign = -branch * y[1]
        sign_tol = X2_SIGN_TOL * np.max(np.abs(y[1]))
        label = structure_label(arcs)
        change = None
        if viol.max() > tol_u:
            w = am.gain * y[3] / index.R
            worst = int(np.argmax(viol))
            change = _repair_maximum_condition(
                arcs, sol.junctions, t_chk, viol > tol_u, k, worst, w
            )
            what = f"max |u - sat(gain psi2 / R)| = {viol.max():.2e}"
        elif wrong_sign.max() > sign_tol:
            i = int(np.argmax(wrong_sign > sign_tol))
            change = _split_at_crossing(arcs, sol.junctions, t_chk, y[1], i, int(k[i]))
            what = f"x2 changes sign inside arc {k[i]} near t = {t_chk[i]:.4f} s"
        if change is None:
            log.history.append(
                f"{prefix}{label}: maximum principle holds (max violation {viol.max():.1e})"
            )
            return Converged(sol, arcs, guess, t_chk, y, u, u_mp, wrong_sign)
        arcs, junctions = change
        log.history.append(f"{prefix}{label}: {what}; next {structure_label(arcs)}")
    raise SolverError(
        f"quadratic structural loop: maximum principle not met in {max_iter} "
        f"iterations (last: {log.history[-1]})"
    )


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
