"""The one result object of the optimal-control solvers of paper A (Secs. 3.2 and 3.5)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    import pandas as pd

Array = NDArray[np.float64]

BANG_PLUS, BANG_MINUS, INTERIOR = "+1", "-1", "interior"


@dataclass(frozen=True)
class Arc:
    """One arc of a control structure.

    Attributes
    ----------
    control : {"+1", "-1", "interior"}
        u = +1 or u = -1 (the bounds of Eq. 1), or an interior arc where u = (gain / R) psi2
        (gain = c for Eq. 16, b for Eq. 3; Sec. 3.5 of paper A).
    branch : int
        Sign of x2 assumed on the arc: +1 selects Eq. (8) of g, -1 Eq. (6). Two consecutive arcs
        with the same control and opposite branches meet where x2 crosses zero. Always +1 on the
        linear model, which has no branches.
    """

    control: str
    branch: int = 1

    @property
    def u_bang(self) -> float:
        """The bound u = +1 or -1 of a bang arc (NaN on an interior arc)."""
        return {BANG_PLUS: 1.0, BANG_MINUS: -1.0}.get(self.control, np.nan)


@dataclass(frozen=True)
class OptimalControl:
    """An optimal control of paper A computed by the structural solver, with its certificate.

    Attributes
    ----------
    problem : {"time", "quadratic"}
        Time-optimal (Secs. 3.1-3.2) or quadratic index S of Eq. (10) (Sec. 3.5).
    arcs : tuple of Arc
        The structure, in time order.
    switching_times : tuple of float
        The junctions between consecutive arcs [s] (len(arcs) - 1 values). A junction between two
        arcs of the same control is a crossing of x2 = 0.
    T : float
        Horizon [s]: the minimum time, or the truncation horizon of the infinite integral.
    S : float
        Optimal value: T for the time-optimal problem, Eq. (10) on [0, T] for the quadratic one.
    t : numpy.ndarray
        Times of the stored trajectories, shape (K,) [s].
    x : numpy.ndarray
        States (x1 [rad], x2 [rad/s]), shape (K, 2).
    u : numpy.ndarray
        Control, shape (K,); at a junction time the value after the switch.
    psi : numpy.ndarray
        Adjoint (psi1, psi2), shape (K, 2), in the maximum-principle sign convention (u maximises
        H); for the time-optimal problem normalised so that H = psi' f = 1.
    residuals : mapping of str to float
        Residuals of the necessary conditions (see the solver's docstring for each name).
    iterations : int
        Structural iterations (fixed-structure solves) until the maximum principle held.
    history : tuple of str
        One line per structural iteration: the structure tried and the change made.
    solve_time : float
        Wall-clock time of the whole structural solve [s].
    remainder : float
        Estimate of the part of the infinite integral of Eq. (10) beyond T (quadratic problem;
        0 for the time-optimal one).
    integrals : tuple of float or None
        Quadratic problem: (int (x1 - x1f)^2, int x2^2, int u^2) dt on [0, infinity), the part
        beyond T estimated like ``remainder``; they give S under other weights or units.
    """

    problem: str
    arcs: tuple[Arc, ...]
    switching_times: tuple[float, ...]
    T: float
    S: float
    t: Array
    x: Array
    u: Array
    psi: Array
    residuals: Mapping[str, float]
    iterations: int
    history: tuple[str, ...]
    solve_time: float
    remainder: float = 0.0
    integrals: tuple[float, float, float] | None = None
    _u_of_t: Callable[[Array], Array] | None = field(default=None, repr=False, compare=False)

    @property
    def structure(self) -> tuple[str, ...]:
        """Arc labels such as ``("+1", "interior x2>0", "interior x2<0")``."""
        sign = {1: "x2>0", -1: "x2<0"}
        branches = {a.branch for a in self.arcs}
        return tuple(
            a.control if len(branches) == 1 else f"{a.control} {sign[a.branch]}" for a in self.arcs
        )

    @property
    def S_total(self) -> float:
        """S plus the estimated remainder beyond T (the infinite-horizon index of Eq. 10)."""
        return self.S + self.remainder

    @property
    def t1(self) -> float:
        """The first control switching time [s] (the end of the first arc's control)."""
        first = self.arcs[0].control
        for arc, tj in zip(self.arcs[1:], self.switching_times, strict=True):
            if arc.control != first:
                return tj
        return self.T

    def control(self, t: ArrayLike) -> Array:
        """Return u(t) of the open-loop optimal control; u = 0 from T on (control switched off)."""
        t = np.asarray(t, dtype=float)
        if self._u_of_t is not None:
            u = self._u_of_t(np.clip(t, 0.0, self.T))
        else:
            k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 1)
            u = self.u[k]
        return np.where((t >= 0.0) & (t < self.T), u, 0.0)

    def to_frame(self, name: str = "", adjoint: bool = True) -> pd.DataFrame:
        """Return the stored trajectory as a table with units in the headers.

        Columns ``solution`` (``name``), ``t [s]``, ``x1 [rad]``, ``x2 [rad/s]``, ``u [-]`` and,
        with ``adjoint``, ``psi1 [-]``, ``psi2 [-]`` (as python-control's
        ``TimeResponseData.to_pandas``: one row per time).
        """
        import pandas as pd

        columns = {
            "solution": name,
            "t [s]": self.t,
            "x1 [rad]": self.x[:, 0],
            "x2 [rad/s]": self.x[:, 1],
            "u [-]": self.u,
        }
        if adjoint:
            columns |= {"psi1 [-]": self.psi[:, 0], "psi2 [-]": self.psi[:, 1]}
        return pd.DataFrame(columns)
