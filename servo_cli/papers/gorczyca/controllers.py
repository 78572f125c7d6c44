"""Discrete controllers acting at the sample instants of the rig.

Each follows ``servo_cli.sim.simulate.Controller``: ``reset(n_runs)`` before a simulation, then
``u = controller(t, y)`` at each sample, with ``y`` the measured outputs of shape (N, 2) (angle,
velocity) and ``u`` the commanded control of shape (N,). Controllers hold only the state their
law needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from servo_cli.papers.gorczyca.phase_plane import regulator

Array = NDArray[np.float64]

# Sample instants are k * ts in floating point; a switching time given on the sampling grid
# (1.62 s) must count as reached at k = 162 although 162 * 0.01 = 1.6199999999999999.
_GRID_EPS = 1e-9


@dataclass
class OpenLoopBangBang:
    """Open-loop bang-bang schedule of Sec. 3.3, paper A.

    u = +1 on [0, t1), u = -1 on [t1, T), u = 0 from T on (the control is switched off).
    ``t1`` and ``T`` are scalars, or arrays with one schedule per run.
    """

    t1: float | Array
    T: float | Array
    _n: int = field(default=1, init=False, repr=False)

    def reset(self, n_runs: int) -> None:
        """Remember the number of runs; the schedule itself has no state."""
        self._n = n_runs

    def signals(self) -> dict[str, Array]:
        """No internal signals: the schedule and the measurements are all there is."""
        return {}

    def __call__(self, t: float, y: Array) -> Array:
        """Return the scheduled control for all runs."""
        t = t + _GRID_EPS
        u = np.where(t < self.t1, 1.0, np.where(t < self.T, -1.0, 0.0))
        return np.broadcast_to(u, (self._n,)).astype(float)


@dataclass
class SwitchingCurveRegulator:
    """Time-optimal regulator u = u_max rho(z) of Eq. (14), paper A, on the linear model.

    With ``M`` set it is the time-suboptimal regulator of Sec. 3.1: at each sample, if
    |z1| < M the bound shrinks, ``u_max := (|z1| / M) u_max`` as printed (``decay =
    "compound"``: the factor compounds from sample to sample), otherwise ``u_max := 1``.
    ``decay = "proportional"`` is the other reading, ``u_max := |z1| / M``. ``M = None`` gives
    the plain regulator.

    Attributes
    ----------
    a, b : float
        Coefficients of the linear model (Eq. 3) the switching curve is built on.
    x1f, x2f : float
        Target state (Eq. 9); z = y - xf.
    M : float or None
        Width of the neighbourhood of the target where the bound decays [rad].
    decay : {"compound", "proportional"}
        How the bound shrinks inside the neighbourhood.
    """

    a: float
    b: float
    x1f: float
    x2f: float = 0.0
    M: float | None = None
    decay: str = "compound"
    u_max: Array = field(default_factory=lambda: np.ones(1), init=False, repr=False)

    def reset(self, n_runs: int) -> None:
        """Restore the full bound u_max = 1 for every run."""
        self.u_max = np.ones(n_runs)

    def signals(self) -> dict[str, Array]:
        """No internal signals: the schedule and the measurements are all there is."""
        return {}

    def __call__(self, t: float, y: Array) -> Array:
        """Return u_max rho(z) for the measured state."""
        z1 = y[:, 0] - self.x1f
        z2 = y[:, 1] - self.x2f
        if self.M is not None:
            factor = np.abs(z1) / self.M
            shrunk = factor * self.u_max if self.decay == "compound" else factor
            self.u_max = np.where(factor < 1.0, shrunk, 1.0)
        return self.u_max * regulator(z1, z2, self.a, self.b)


@dataclass
class StateFeedback:
    """Linear state feedback u = -K (y - xf) on the measured state (Sec. 3.5, paper A).

    The rig's saturation then gives the suboptimal controller u = sat(-K (x - xf)).
    """

    K: tuple[float, float]
    x1f: float
    x2f: float = 0.0

    def reset(self, n_runs: int) -> None:
        """Nothing to clear: the law has no state, and its output has the runs of ``y``."""

    def signals(self) -> dict[str, Array]:
        """No internal signals: the schedule and the measurements are all there is."""
        return {}

    def __call__(self, t: float, y: Array) -> Array:
        """Return -K (y - xf) for every run."""
        return -(self.K[0] * (y[:, 0] - self.x1f) + self.K[1] * (y[:, 1] - self.x2f))


@dataclass
class OpenLoopSchedule:
    """A precomputed control u(t) applied open loop, sampled at each instant (zero-order hold).

    ``t`` and ``u`` tabulate the control (e.g. an optimal solution); between table points the
    value of the last point at or before the sample instant is used, and the last value after
    the table ends.
    """

    t: Array
    u: Array
    _n: int = field(default=1, init=False, repr=False)

    def reset(self, n_runs: int) -> None:
        """Remember the number of runs; the schedule has no state."""
        self._n = n_runs

    def signals(self) -> dict[str, Array]:
        """No internal signals: the schedule and the measurements are all there is."""
        return {}

    def __call__(self, t: float, y: Array) -> Array:
        """Return the tabulated control at ``t`` for every run."""
        k = max(int(np.searchsorted(self.t, t + _GRID_EPS, side="right")) - 1, 0)
        return np.full(self._n, float(self.u[k]))
