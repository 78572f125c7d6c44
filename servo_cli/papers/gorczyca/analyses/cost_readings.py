"""Readings of Eq. (10), paper A: which units or weights do the paper's S values correspond to?

Forensics of exp5: the S_lq, S_opt and their ratio that Sec. 3.5 prints are far from Eq. (10)
as printed; each reading (control in volts, a missing factor 1/2, other weights) recomputes
both costs from the same trajectories' integrals (``readings_table``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from servo_cli.papers.gorczyca.mse.lq import QuadraticIndex

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Reading:
    """A reading of the units and weights of Eq. (10).

    S = factor * int (q1 (k_x (x1 - x1f))^2 + q2 (k_x x2)^2 + R (k_u u)^2) dt: ``factor`` 1/2 as
    printed or 1, ``k_x`` converts the angles (1 for rad, 180/pi for degrees, n for the motor
    shaft), ``k_u`` the control (1 for the scaled u of Eq. 1, vmax for volts).
    """

    name: str
    factor: float = 0.5
    k_x: float = 1.0
    k_u: float = 1.0

    def S(self, index: QuadraticIndex, integrals: Sequence[float] | Array) -> float:
        """Return S under this reading from (int e^2, int x2^2, int u^2) dt."""
        ie, iv, iu = integrals
        kx2 = self.k_x**2
        return self.factor * (
            index.q1 * kx2 * ie + index.q2 * kx2 * iv + index.R * self.k_u**2 * iu
        )


def standard_readings(vmax: float, n: float) -> tuple[Reading, ...]:
    """The readings compared with paper A's S_lq = 13341.2 and S_opt = 12465.24 (Sec. 3.5).

    ``vmax`` (8 V) and the gear ratio ``n`` (30) of Sec. 2.1 give the volt and motor-shaft units.
    Eq. (10) as printed gives S_lq = 435.67, S_opt = 423.27 (ratio 1.0293) with c = 2.99, 31 times
    less than the paper. Only "u in volts, no factor 1/2" reaches the paper's magnitude: 14413 and
    13619 (ratio 1.0584) with c = 2.99, 14512 and 13539 (ratio 1.0718 against the paper's 1.0703)
    with c = 3.05, the value that reproduces Sec. 3.2; both levels then sit 8.8 % and 8.6 % above
    the paper's (factors 0.919 and 0.921), an unexplained common scale. Degrees or motor-shaft
    angles make S 70 to 2500 times too large and the ratio 1.020.
    """
    deg = 180.0 / np.pi
    return (
        Reading("Eq. (10) as printed"),
        Reading("no factor 1/2", factor=1.0),
        Reading(f"u in volts (v = {vmax:g} u)", k_u=vmax),
        Reading(f"u in volts (v = {vmax:g} u), no factor 1/2", factor=1.0, k_u=vmax),
        Reading("angles in degrees", k_x=deg),
        Reading("angles in degrees, no factor 1/2", factor=1.0, k_x=deg),
        Reading(f"motor-shaft angles (n = {n:g})", k_x=n),
        Reading(f"motor-shaft angles (n = {n:g}), u in volts, no factor 1/2", 1.0, n, vmax),
    )


def readings_table(
    index: QuadraticIndex,
    lq_integrals: Sequence[float] | Array,
    opt_integrals: Sequence[float] | Array,
    readings: Sequence[Reading],
    paper: tuple[float, float] | None = None,
) -> list[dict[str, float | str]]:
    """S_lq, S_opt and S_lq / S_opt under each reading, for the same two trajectories.

    The trajectories are those optimal for (and saturated-LQ under) Eq. (10) as printed; a
    reading that changes the relative weights would change the optimal control too, but the
    paper's K = [0.4564 0.3569] fixes the LQ design to the printed weights. Whatever the weights,
    S_lq / S_opt of the same two trajectories cannot exceed the largest ratio of their integrals,
    ``max_ratio`` (a sum of positive terms), returned in every row. With the paper's
    ``(S_lq, S_opt)``, the columns ``S_lq_vs_paper``, ``S_opt_vs_paper`` and ``ratio_vs_paper``
    give each value's excess over the paper's (its ratio: their quotient), 100 (value / paper - 1)
    [%].
    """
    max_ratio = float(np.max(np.asarray(lq_integrals) / np.asarray(opt_integrals)))
    rows: list[dict[str, float | str]] = []
    for r in readings:
        s_lq, s_opt = r.S(index, lq_integrals), r.S(index, opt_integrals)
        row: dict[str, float | str] = {
            "reading": r.name,
            "S_lq": s_lq,
            "S_opt": s_opt,
            "ratio": s_lq / s_opt,
            "max_ratio": max_ratio,
        }
        if paper is not None:
            ours = (s_lq, s_opt, s_lq / s_opt)
            theirs = (*paper, paper[0] / paper[1])
            for key, v, p in zip(("S_lq", "S_opt", "ratio"), ours, theirs, strict=True):
                row[f"{key}_vs_paper"] = 100.0 * (v / p - 1.0)
        rows.append(row)
    return rows
