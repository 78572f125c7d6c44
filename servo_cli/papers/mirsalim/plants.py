"""Paper B's continuous models (Sec. 2) as Plant-protocol classes, input in volts.

State columns: 0 the angle theta [rad] from the downward vertical (Fig. 1), 1 the velocity
omega [rad/s], and for the third-order model 2 the armature current I [A]. The gravity torque is
T_d = m g l sin(theta) (Eq. 13). An external load torque comes from the rig
(``servo_cli.sim.effects.Rig.load_torque``, the external input of the compiled right-hand side), as
does the noise on the angle reading. sin is ``servo_cli.numerics.portable``'s: the same bits on
every CPU.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics.compiled import njit
from servo_cli.numerics.portable import sin_lane, sin_scalar
from servo_cli.numerics.rk4 import (
    INTEGRATOR_SIGNATURE,
    RHS_SIGNATURE,
    CompiledPlant,
    Integrator,
    RhsFunction,
    constants,
    level_index,
    rk4_lanes,
)
from servo_cli.papers.mirsalim.params import design_coefficients
from servo_cli.sim.simulate import Measurement

Array = NDArray[np.float64]


@njit(inline="always")
def _eq3(
    omega: float,
    current: float,
    T_d: float,
    u_Ra: float,
    Kb_Ra: float,
    Ka: float,
    B: float,
    J: float,
    mu: float,
) -> tuple[float, float]:
    """Eq. (3)'s domega and dI, given T_d, Va / Ra and Kb / Ra."""
    return (-B * omega + Ka * current - T_d) / J, (-current - Kb_Ra * omega + u_Ra) / mu


@njit(RHS_SIGNATURE, cache=True)
def _third_order_rhs(x: Array, u: float, w: float, p: Array, out: Array) -> None:
    """Eq. (3) with the load torque T_d = mgl sin(theta) + w; p = (Ra, Ka, Kb, B, J, mu, mgl)."""
    Ra, Ka, Kb, B, J, mu, mgl = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    T_d = mgl * sin_scalar(x[0]) + w
    out[0] = x[1]
    out[1], out[2] = _eq3(x[1], x[2], T_d, u / Ra, Kb / Ra, Ka, B, J, mu)


_C = 7  # the rows of the run-contiguous constants: Ka, B, J, mu, mgl, Kb / Ra, Va / Ra


@njit(inline="always", error_model="numpy")
def _stage(C: Array, i: int, x0: float, x1: float, x2: float, w: float) -> tuple:
    """Eq. (3) for run i at the state (x0, x1, x2) and load torque w (the stage's derivatives)."""
    T_d = C[4, i] * sin_lane(x0) + w
    d1, d2 = _eq3(x1, x2, T_d, C[6, i], C[5, i], C[0, i], C[1, i], C[2, i], C[3, i])
    return x1, d1, d2


@njit(inline="always", error_model="numpy")
def _rk4_step(S: Array, C: Array, L: Array, ks: tuple, h: float) -> None:
    """One RK4 step of every run (a column of S), in ``rk4_lanes``'s order of operations."""
    half = 0.5 * h
    sixth = h / 6.0
    for i in range(S.shape[1]):
        y0, y1, y2 = S[0, i], S[1, i], S[2, i]
        a0, a1, a2 = _stage(C, i, y0, y1, y2, L[ks[0], i])
        b0, b1, b2 = _stage(C, i, half * a0 + y0, half * a1 + y1, half * a2 + y2, L[ks[1], i])
        c0, c1, c2 = _stage(C, i, half * b0 + y0, half * b1 + y1, half * b2 + y2, L[ks[1], i])
        d0, d1, d2 = _stage(C, i, h * c0 + y0, h * c1 + y1, h * c2 + y2, L[ks[2], i])
        S[0, i] = (((2.0 * b0 + a0) + 2.0 * c0) + d0) * sixth + y0
        S[1, i] = (((2.0 * b1 + a1) + 2.0 * c1) + d1) * sixth + y1
        S[2, i] = (((2.0 * b2 + a2) + 2.0 * c2) + d2) * sixth + y2


@njit(INTEGRATOR_SIGNATURE, cache=True, nogil=True, error_model="numpy")
def _integrate_third_order(
    p: Array, X: Array, U: Array, levels: Array, t_switch: Array, t0: float, h: float, substeps: int
) -> Array:
    """``rk4_lanes`` with Eq. (3), every run one step before any takes the next.

    The same operations on each run as ``rk4_lanes`` with ``_third_order_rhs`` (the same bits,
    tested), in another order: the loop over the runs is inside the loop over the steps, free
    of branches (``sin_lane``; ``error_model="numpy"`` leaves out Python's check of each
    division: a zero J or mu gives inf, not an exception), so it compiles to SIMD code, each
    lane an IEEE operation as in the scalar code. The states, constants and load levels are
    held run-contiguous; Kb / Ra and Va / Ra are computed once per call (the values
    ``_third_order_rhs`` computes at each stage).
    """
    n_runs = X.shape[0]
    S = np.ascontiguousarray(X.T)
    C = np.empty((_C, n_runs))
    L = np.empty((levels.shape[1], n_runs))
    for i in range(n_runs):
        pi = p[i] if p.shape[0] > 1 else p[0]
        C[0, i], C[1, i], C[2, i], C[3, i], C[4, i] = pi[1], pi[3], pi[4], pi[5], pi[6]
        C[5, i], C[6, i] = pi[2] / pi[0], U[i] / pi[0]
        L[:, i] = levels[i] if levels.shape[0] > 1 else levels[0]
    k = 0
    for j in range(substeps):
        start = t0 + float(j) * h
        k = level_index(t_switch, start, k)
        kh = level_index(t_switch, start + 0.5 * h, k)
        _rk4_step(S, C, L, (k, kh, level_index(t_switch, start + h, kh)), h)
    return np.ascontiguousarray(S.T)


@dataclass(frozen=True)
class MotorArm3(CompiledPlant):
    """Third-order model with the armature current, Eq. (3), paper B.

    dtheta = omega; domega = (-B omega + Ka I - T_d) / J; mu dI = -I - (Kb / Ra) omega + Va / Ra,
    mu = La / Ra, T_d = mgl sin(theta) plus the rig's load torque (the external input ``w`` of
    ``servo_cli.numerics.rk4``). The electrical pole -1 / mu is about 300 times faster than
    the mechanical one: with the classical RK4 of ``servo_cli.sim.simulate`` the step must stay
    below about 2.8 mu for stability, so use at least ``Delta / (2 mu)`` substeps (55 at Delta = 10
    ms; 60 substeps agree with 220 to 2e-12 rad over a 12 s self-tuning run, 40 only to 7e-5 rad).
    """

    Ra: float
    Ka: float
    Kb: float
    B: float
    J: float
    mu: float
    mgl: float
    nx: int = 3
    takes_load: bool = True
    state_labels: ClassVar[tuple[str, ...]] = ("theta [rad]", "omega [rad/s]", "I [A]")
    outputs: ClassVar[tuple[Measurement, ...]] = (
        Measurement("theta", "encoder"),
        Measurement("omega", "tachogenerator"),
    )

    @property
    def max_step(self) -> float:
        """The largest RK4 step that stays well inside its stability limit: 2 mu [s]."""
        return 2.0 * self.mu

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> MotorArm3:
        """Build the model from a parameter mapping (``servo_cli.papers.mirsalim.params``)."""
        d = design_coefficients(p)
        return cls(Ra=p["Ra"], Ka=p["Ka"], Kb=p["Kb"], B=p["B"], J=d.J, mu=d.mu, mgl=d.mgl)

    def kernel(self) -> tuple[RhsFunction, Array]:
        """Return the compiled Eq. (3) and its constants (Ra, Ka, Kb, B, J, mu, mgl)."""
        return _third_order_rhs, constants(
            self.Ra, self.Ka, self.Kb, self.B, self.J, self.mu, self.mgl
        )

    def integrator(self) -> Integrator:
        """Return the compiled RK4 of Eq. (3), the runs in SIMD lanes."""
        return _integrate_third_order

    def linearised(self) -> tuple[Array, Array]:
        """Return (A, B) of Eq. (3) linearised about the arm at rest hanging down (sin theta ~
        theta), input Va [V]."""
        A = np.array(
            [
                [0.0, 1.0, 0.0],
                [-self.mgl / self.J, -self.B / self.J, self.Ka / self.J],
                [0.0, -self.Kb / (self.Ra * self.mu), -1.0 / self.mu],
            ]
        )
        return A, np.array([[0.0], [0.0], [1.0 / (self.Ra * self.mu)]])


@njit(RHS_SIGNATURE, cache=True)
def _design_rhs(x: Array, u: float, w: float, p: Array, out: Array) -> None:
    """Eq. (12) with T_d = mgl sin(theta) + w; p = (alpha, beta, gamma, mgl)."""
    T_d = p[3] * sin_scalar(x[0]) + w
    out[0] = x[1]
    out[1] = p[0] * x[1] + p[1] * u + p[2] * T_d


@njit(INTEGRATOR_SIGNATURE, cache=True, nogil=True)
def _integrate_design(
    p: Array, X: Array, U: Array, levels: Array, t_switch: Array, t0: float, h: float, substeps: int
) -> Array:
    """``rk4_lanes`` with Eq. (12) inlined."""
    return rk4_lanes(_design_rhs, p, X, U, levels, t_switch, t0, h, substeps)


@dataclass(frozen=True)
class MotorArm2(CompiledPlant):
    """Reduced second-order design model, Eqs. (12)-(13), paper B (Eq. 3 with mu = 0).

    dtheta = omega; domega = alpha omega + beta Va + gamma T_d with T_d = mgl sin(theta) plus
    the rig's load torque.
    """

    alpha: float
    beta: float
    gamma: float
    mgl: float
    nx: int = 2
    takes_load: bool = True
    state_labels: ClassVar[tuple[str, ...]] = ("theta [rad]", "omega [rad/s]")
    outputs: ClassVar[tuple[Measurement, ...]] = (
        Measurement("theta", "encoder"),
        Measurement("omega", "tachogenerator"),
    )

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> MotorArm2:
        """Build the model from a parameter mapping (``servo_cli.papers.mirsalim.params``)."""
        d = design_coefficients(p)
        return cls(alpha=d.alpha, beta=d.beta, gamma=d.gamma, mgl=d.mgl)

    def kernel(self) -> tuple[RhsFunction, Array]:
        """Return the compiled Eq. (12) and its constants (alpha, beta, gamma, mgl)."""
        return _design_rhs, constants(self.alpha, self.beta, self.gamma, self.mgl)

    def integrator(self) -> Integrator:
        """Return the compiled RK4 with Eq. (12) inlined."""
        return _integrate_design

    def linearised(self) -> tuple[Array, Array]:
        """Return (A, B) of Eq. (12) linearised about the arm at rest hanging down."""
        A = np.array([[0.0, 1.0], [self.gamma * self.mgl, self.alpha]])
        return A, np.array([[0.0], [self.beta]])
