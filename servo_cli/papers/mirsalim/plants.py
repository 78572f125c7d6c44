"""Paper B's continuous models (Sec. 2) as Plant-protocol classes, input in volts.

State columns: 0 the angle theta [rad] from the downward vertical (Fig. 1), 1 the velocity
omega [rad/s], and for the third-order model 2 the armature current I [A]. The gravity torque is
T_d = m g l sin(theta) (Eq. 13). An external load torque comes from the rig
(``servo_cli.effects.Rig.load_torque``, the external input of the compiled right-hand side), as
does the noise on the angle reading. sin is ``servo_cli.portable``'s: the same bits on every CPU.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from servo_cli.compiled import njit
from servo_cli.papers.mirsalim.params import design_coefficients
from servo_cli.portable import sin_scalar
from servo_cli.rk4 import (
    INTEGRATOR_SIGNATURE,
    RHS_SIGNATURE,
    CompiledPlant,
    Integrator,
    RhsFunction,
    constants,
    rk4_lanes,
)

Array = NDArray[np.float64]


@njit(RHS_SIGNATURE, cache=True)
def _third_order_rhs(x: Array, u: float, w: float, p: Array, out: Array) -> None:
    """Eq. (3) with the load torque T_d = mgl sin(theta) + w; p = (Ra, Ka, Kb, B, J, mu, mgl)."""
    Ra, Ka, Kb, B, J, mu, mgl = p[0], p[1], p[2], p[3], p[4], p[5], p[6]
    theta, omega, current = x[0], x[1], x[2]
    T_d = mgl * sin_scalar(theta) + w
    out[0] = omega
    out[1] = (-B * omega + Ka * current - T_d) / J
    out[2] = (-current - (Kb / Ra) * omega + u / Ra) / mu


@njit(INTEGRATOR_SIGNATURE, cache=True, nogil=True)
def _integrate_third_order(
    p: Array, X: Array, U: Array, levels: Array, t_switch: Array, t0: float, h: float, substeps: int
) -> Array:
    """``rk4_lanes`` with Eq. (3) inlined."""
    return rk4_lanes(_third_order_rhs, p, X, U, levels, t_switch, t0, h, substeps)


@dataclass(frozen=True)
class MotorArm3(CompiledPlant):
    """Third-order model with the armature current, Eq. (3), paper B.

    dtheta = omega; domega = (-B omega + Ka I - T_d) / J; mu dI = -I - (Kb / Ra) omega + Va / Ra,
    mu = La / Ra, T_d = mgl sin(theta) plus the rig's load torque (the external input ``w`` of
    ``servo_cli.rk4``). The electrical pole -1 / mu is about 300 times faster than
    the mechanical one: with the classical RK4 of ``servo_cli.simulate`` the step must stay below
    about 2.8 mu for stability, so use at least ``Delta / (2 mu)`` substeps (55 at Delta = 10 ms;
    60 substeps agree with 220 to 2e-12 rad over a 12 s self-tuning run, 40 only to 7e-5 rad).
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
        """Return the compiled RK4 with Eq. (3) inlined."""
        return _integrate_third_order

    def linearised(self) -> tuple[Array, Array]:
        """Return (A, B) of Eq. (3) linearised about the arm at rest hanging down (sin theta ~
        theta), input Va [V]."""
        A = np.array([[0.0, 1.0, 0.0], [-self.mgl / self.J, -self.B / self.J, self.Ka / self.J],
                      [0.0, -self.Kb / (self.Ra * self.mu), -1.0 / self.mu]])  # fmt: skip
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


def third_order_plant(p: Mapping[str, float]) -> MotorArm3:
    """Plant kind ``third_order``: Eq. (3) with the arm (``MotorArm3``)."""
    return MotorArm3.from_params(p)


def design_plant(p: Mapping[str, float]) -> MotorArm2:
    """Plant kind ``design``: Eqs. (12)-(13), the reduced model (``MotorArm2``)."""
    return MotorArm2.from_params(p)
