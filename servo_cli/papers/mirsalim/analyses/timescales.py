"""The two-time-scale point of Sec. 2, paper B: third- against second-order model.

The third-order model (Eq. 3) keeps the armature current; the design model (Eq. 12) sets
mu = La / Ra = 0. Their difference is the parasitic voltage of Eqs. (6)-(8): the torque is
T = Ka I = (Ka / Ra)(V_as + V_ud) with the slow winding voltage V_as = Va - Kb omega (Eq. 7a;
the extracted text prints "Kb theta", a lost dot) and

    V_ud = mu (Kb theta'' - Va') / (mu p + 1),   mu V_ud' = -V_ud + mu (Kb theta'' - Va')  (7b, 8)

so V_ud = Ra I - (Va - Kb omega) on the third-order trajectory (no derivative of Va needed: at a
jump of Va, V_ud jumps by minus the jump and decays with the pole -1 / mu). A smooth input leaves
V_ud at O(mu) and the two models agree; a rapidly switching one keeps V_ud of the order of the
input and the models part.

Other extraction errors corrected in this derivation: Eq. (4b) prints "mu dJ/dt" for mu dI/dt;
Eq. (10) lost the dots, J theta'' + (B + Ka Kb / Ra) theta' - (Ka / Ra) mu (Kb theta'' - Va') /
(mu p + 1) + T_d.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics import portable
from servo_cli.numerics.rk4 import NO_INPUT
from servo_cli.papers.mirsalim.plants import MotorArm2, MotorArm3
from servo_cli.sim.simulate import Plant

Array = NDArray[np.float64]


def parasitic_voltage(x: Array, Va: Array, Ra: float, Kb: float) -> Array:
    """Return V_ud = Ra I - (Va - Kb omega) [V], Eqs. (6)-(7) of paper B.

    Parameters
    ----------
    x : numpy.ndarray
        Third-order states (..., 3): angle, velocity, current.
    Va : numpy.ndarray
        Armature voltage [V], shape (...).
    Ra, Kb : float
        Armature resistance and back-EMF constant.
    """
    return Ra * x[..., 2] - (Va - Kb * x[..., 1])


def sine_input(amplitude: float, frequency: float) -> Callable[[Array], Array]:
    """Return the smooth input Va(t) = amplitude sin(2 pi frequency t) [V]."""
    return lambda t: amplitude * portable.sin(2.0 * np.pi * frequency * t)


def square_input(amplitude: float, frequency: float) -> Callable[[Array], Array]:
    """Return the switching input Va(t) = amplitude sgn(sin(2 pi frequency t)) [V].

    The sign of a sine, as a sliding-mode or bang-bang law produces (Sec. 2: "adaptive
    controllers which ... obtain the control law using sign function").
    """
    return lambda t: (
        amplitude * np.where(portable.sin(2.0 * np.pi * frequency * t) >= 0.0, 1.0, -1.0)
    )


def _integrate(plant: Plant, x0: Array, Va: Array, h: float) -> Array:
    """The simulator's RK4 step (``rk4.rk4_lanes``) with Va[n] held on [n h, (n + 1) h).

    Returns the states at 0, h, ..., shape (K + 1, nx). (No sampled loop here: the input is a
    function of time, and the step is a tenth of mu, far finer than a sampling period.)
    """
    x = np.array(x0, dtype=float)[None, :]
    out = np.empty((len(Va) + 1, x.shape[1]))
    out[0] = x[0]
    _, p = plant.kernel()
    integrate = plant.integrator()
    for n, v in enumerate(Va):
        x = integrate(p, x, np.array([float(v)]), *NO_INPUT, n * h, h, 1)
        out[n + 1] = x[0]
    return out


def _rms(v: Array) -> float:
    return float(np.sqrt(np.mean(v**2)))


@dataclass(frozen=True)
class TimeScaleComparison:
    """Responses of Eq. (3) and Eq. (12) to one input, from rest at theta = 0.

    Attributes
    ----------
    t : numpy.ndarray
        Times (K + 1,) [s].
    Va : numpy.ndarray
        Input held on each step, (K + 1,) (the last value repeated) [V].
    x3 : numpy.ndarray
        Third-order states (K + 1, 3).
    x2 : numpy.ndarray
        Second-order states (K + 1, 2).
    V_ud : numpy.ndarray
        Parasitic voltage (K + 1,) [V].
    """

    t: Array
    Va: Array
    x3: Array
    x2: Array
    V_ud: Array

    def summary(self) -> dict[str, float]:
        """Return the numbers of the comparison.

        ``dtheta_max`` [rad] and ``domega_max`` [rad/s]: largest model differences;
        ``domega_rel``: ``domega_max`` over the largest |omega| of Eq. (12); ``V_ud_max``,
        ``V_ud_rms`` [V]; ``V_ud_rel``: RMS of V_ud over RMS of Va.
        """
        dth = np.abs(self.x3[:, 0] - self.x2[:, 0])
        dom = np.abs(self.x3[:, 1] - self.x2[:, 1])
        return {
            "dtheta_max": float(dth.max()),
            "domega_max": float(dom.max()),
            "domega_rel": float(dom.max() / np.abs(self.x2[:, 1]).max()),
            "V_ud_max": float(np.abs(self.V_ud).max()),
            "V_ud_rms": _rms(self.V_ud),
            "V_ud_rel": _rms(self.V_ud) / _rms(self.Va),
        }


def compare_time_scales(
    plant3: MotorArm3, plant2: MotorArm2, Va: Callable[[Array], Array], t_final: float, h: float
) -> TimeScaleComparison:
    """Drive Eq. (3) and Eq. (12) with the same input from rest; return both responses.

    The input is evaluated at the midpoint of each step of length ``h`` and held over it, so
    switches of a square wave whose half period is a multiple of ``h`` fall on step boundaries.
    ``h`` should be well below mu (mu / 10) for the fast current to be resolved.
    """
    n = round(t_final / h)
    t = np.arange(n + 1, dtype=np.float64) * h
    V = np.asarray(Va(t[:-1] + 0.5 * h), dtype=np.float64)
    x3 = _integrate(plant3, np.zeros(3), V, h)
    x2 = _integrate(plant2, np.zeros(2), V, h)
    V_full = np.append(V, V[-1])
    V_ud = parasitic_voltage(x3, V_full, plant3.Ra, plant3.Kb)
    return TimeScaleComparison(t=t, Va=V_full, x3=x3, x2=x2, V_ud=V_ud)
