"""Paper B's continuous models (Sec. 2) as Plant-protocol classes, input in volts.

State columns: 0 the angle theta [rad] from the downward vertical (Fig. 1), 1 the velocity
omega [rad/s], and for the third-order model 2 the armature current I [A]. The gravity torque is
T_d = m g l sin(theta) (Eq. 13). An external load torque comes from the rig
(``servo_cli.effects.Rig.load_torque``, through ``rhs_torque``), as does the noise on the angle
reading.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from servo_cli.papers.mirsalim.params import design_coefficients

Array = NDArray[np.float64]


class TorquePlant(Protocol):
    """A paper B plant that also takes an external load torque."""

    nx: int

    def rhs_torque(self, x: Array, u: Array, T_ext: Array | float) -> Array:
        """Return dx/dt with the load torque ``T_ext`` [N m] added to the gravity torque."""
        ...


@dataclass(frozen=True)
class MotorArm3:
    """Third-order model with the armature current, Eq. (3), paper B.

    dtheta = omega; domega = (-B omega + Ka I - T_d) / J; mu dI = -I - (Kb / Ra) omega + Va / Ra,
    mu = La / Ra, T_d = mgl sin(theta). The electrical pole -1 / mu is about 300 times faster than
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

    @property
    def max_step(self) -> float:
        """The largest RK4 step that stays well inside its stability limit: 2 mu [s]."""
        return 2.0 * self.mu

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> MotorArm3:
        """Build the model from a parameter mapping (``servo_cli.papers.mirsalim.params``)."""
        d = design_coefficients(p)
        return cls(Ra=p["Ra"], Ka=p["Ka"], Kb=p["Kb"], B=p["B"], J=d.J, mu=d.mu, mgl=d.mgl)

    def rhs_torque(self, x: Array, u: Array, T_ext: Array | float) -> Array:
        """Return dx/dt with the load torque T_d + ``T_ext``."""
        theta, omega, current = x[:, 0], x[:, 1], x[:, 2]
        T_d = self.mgl * np.sin(theta) + T_ext
        out = np.empty_like(x)  # not column_stack: this runs 4 times per RK4 step
        out[:, 0] = omega
        out[:, 1] = (-self.B * omega + self.Ka * current - T_d) / self.J
        out[:, 2] = (-current - (self.Kb / self.Ra) * omega + u / self.Ra) / self.mu
        return out

    def rhs(self, x: Array, u: Array) -> Array:
        """Return dx/dt for armature voltages ``u`` [V], Eq. (3)."""
        return self.rhs_torque(x, u, 0.0)


@dataclass(frozen=True)
class MotorArm2:
    """Reduced second-order design model, Eqs. (12)-(13), paper B (Eq. 3 with mu = 0).

    dtheta = omega; domega = alpha omega + beta Va + gamma T_d with T_d = mgl sin(theta).
    """

    alpha: float
    beta: float
    gamma: float
    mgl: float
    nx: int = 2

    @classmethod
    def from_params(cls, p: Mapping[str, float]) -> MotorArm2:
        """Build the model from a parameter mapping (``servo_cli.papers.mirsalim.params``)."""
        d = design_coefficients(p)
        return cls(alpha=d.alpha, beta=d.beta, gamma=d.gamma, mgl=d.mgl)

    def rhs_torque(self, x: Array, u: Array, T_ext: Array | float) -> Array:
        """Return dx/dt with the load torque T_d + ``T_ext``."""
        theta, omega = x[:, 0], x[:, 1]
        T_d = self.mgl * np.sin(theta) + T_ext
        out = np.empty_like(x)
        out[:, 0] = omega
        out[:, 1] = self.alpha * omega + self.beta * u + self.gamma * T_d
        return out

    def rhs(self, x: Array, u: Array) -> Array:
        """Return dx/dt for armature voltages ``u`` [V], Eq. (12)."""
        return self.rhs_torque(x, u, 0.0)


def third_order_plant(p: Mapping[str, float]) -> MotorArm3:
    """Plant kind ``third_order``: Eq. (3) with the arm (``MotorArm3``)."""
    return MotorArm3.from_params(p)


def design_plant(p: Mapping[str, float]) -> MotorArm2:
    """Plant kind ``design``: Eqs. (12)-(13), the reduced model (``MotorArm2``)."""
    return MotorArm2.from_params(p)
