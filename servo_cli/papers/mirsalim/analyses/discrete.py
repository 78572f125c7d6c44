"""The four discrete models of Sec. 3, paper B, checked against the exact ZOH discretisation.

All four discretise the linear part of the design model, Eq. (12),
dtheta = omega, domega = alpha omega + u with u = beta Va + gamma T_d (Eq. 15), over a sampling
period Delta with u held constant between samples. Written as the difference equation

    theta_{k+2} = a1 theta_{k+1} + a2 theta_k + n1 u_{k+1} + n0 u_k,

the exact zero-order-hold discretisation has (with E = exp(alpha Delta))

    a1 = 1 + E,  a2 = -E,  n1 = -(Delta - (E - 1) / alpha) / alpha,
    n0 = (Delta E - (E - 1) / alpha) / alpha,

derived from the partial fractions of 1 / (s^2 (s - alpha)) and confirmed against
``scipy.signal.cont2discrete`` (``zoh_difference``). The printed Eqs. (18), (22), (23), (24) agree
with these derivations (Eq. 14a prints Lambda for Delta, an extraction error); Eqs. (23) and (24)
are exact, Eqs. (18) and (22) are not (``exactness``). Eq. (23) is the exact ZOH state-space
model in (theta, omega); Eq. (24) its input-output form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import signal

from servo_cli.numerics import portable

Array = NDArray[np.float64]


@dataclass(frozen=True)
class DifferenceEquation:
    """theta_{k+2} = a1 theta_{k+1} + a2 theta_k + n1 u_{k+1} + n0 u_k.

    The coefficients are floats, or arrays of one model per alpha (``eq24`` of an array).
    """

    a1: float | Array
    a2: float | Array
    n1: float | Array
    n0: float | Array

    def coefficients(self) -> Array:
        """Return ``(a1, a2, n1, n0)``."""
        return np.array([self.a1, self.a2, self.n1, self.n0])

    def predict(self, theta: Array, u: Array) -> Array:
        """Return the predictions of theta_2 ... theta_{K-1} from measured theta, u (K,)."""
        return self.a1 * theta[1:-1] + self.a2 * theta[:-2] + self.n1 * u[1:-1] + self.n0 * u[:-2]


def continuous_state_space(alpha: float) -> tuple[Array, Array, Array, Array]:
    """Return (A, B, C, D) of Eq. (12): states (theta, omega), input u of Eq. (15), output theta."""
    return (
        np.array([[0.0, 1.0], [0.0, alpha]]),
        np.array([[0.0], [1.0]]),
        np.array([[1.0, 0.0]]),
        np.zeros((1, 1)),
    )


def zoh_state_space(alpha: float, Delta: float) -> tuple[Array, Array]:
    """Return (Phi, Gamma) of the exact ZOH discretisation, Eq. (20), by ``cont2discrete``."""
    Phi, Gamma, *_ = signal.cont2discrete(continuous_state_space(alpha), Delta, method="zoh")
    return Phi, Gamma


def io_form(Phi: Array, Gamma: Array) -> DifferenceEquation:
    """Return the difference equation of theta for a (theta, omega) model (Phi, Gamma).

    With output theta = [1, 0] x: the denominator is det(zI - Phi) = z^2 - tr(Phi) z + det(Phi)
    and the numerator [1, 0] adj(zI - Phi) Gamma = (z - Phi_22) Gamma_1 + Phi_12 Gamma_2.
    Written out for 2 x 2, so no polynomial root-finding adds round-off (``ss2tf`` loses about
    1e-10 at Delta = 1 ms).
    """
    g1, g2 = Gamma[0, 0], Gamma[1, 0]
    return DifferenceEquation(
        a1=Phi[0, 0] + Phi[1, 1],
        a2=-(Phi[0, 0] * Phi[1, 1] - Phi[0, 1] * Phi[1, 0]),
        n1=g1,
        n0=Phi[0, 1] * g2 - Phi[1, 1] * g1,
    )


def zoh_difference(alpha: float, Delta: float) -> DifferenceEquation:
    """Return the exact ZOH model (``cont2discrete``) as a difference equation in theta."""
    return io_form(*zoh_state_space(alpha, Delta))


def eq18(alpha: float, Delta: float) -> DifferenceEquation:
    """Two-approximation model, Eq. (18), paper B (Euler on both Eqs. 14a and 14b).

    theta_{k+2} = (2 + alpha Delta) theta_{k+1} - (1 + alpha Delta) theta_k + Delta^2 u_k.
    """
    return DifferenceEquation(
        a1=2.0 + alpha * Delta, a2=-(1.0 + alpha * Delta), n1=0.0, n0=Delta**2
    )


def eq22(alpha: float, Delta: float) -> DifferenceEquation:
    """One-approximation model, Eq. (22), paper B (exact omega, Eq. 21; Euler for theta, 14a).

    theta_{k+2} = (E + 1) theta_{k+1} - E theta_k + (Delta / alpha)(E - 1) u_k.
    """
    E = portable.exp(alpha * Delta)
    return DifferenceEquation(a1=E + 1.0, a2=-E, n1=0.0, n0=Delta / alpha * (E - 1.0))


def eq23(alpha: float, Delta: float) -> tuple[Array, Array]:
    """Exact indirect model, Eqs. (23a)-(23b), paper B, as (Phi, Gamma) on (theta_k, omega_k).

    omega_{k+1} = E omega_k + (E - 1) / alpha u_k (23a, shifted by one sample);
    theta_{k+1} = theta_k + (E - 1) / alpha omega_k - (Delta - (E - 1) / alpha) / alpha u_k (23b).
    """
    E = portable.exp(alpha * Delta)
    g = (E - 1.0) / alpha
    Phi = np.array([[1.0, g], [0.0, E]])
    Gamma = np.array([[-(Delta - g) / alpha], [g]])
    return Phi, Gamma


def eq23_difference(alpha: float, Delta: float) -> DifferenceEquation:
    """Return Eq. (23) with omega eliminated (``io_form``), the way the paper obtains Eq. (24)."""
    return io_form(*eq23(alpha, Delta))


def eq24(alpha: float | Array, Delta: float) -> DifferenceEquation:
    """Exact direct model, Eq. (24), paper B (elementwise for an array of ``alpha``).

    theta_{k+2} = (E + 1) theta_{k+1} - E theta_k - (Delta - (E - 1) / alpha) / alpha u_{k+1}
    + (Delta E - (E - 1) / alpha) / alpha u_k.
    """
    E = portable.exp(alpha * Delta)
    g = (E - 1.0) / alpha
    return DifferenceEquation(
        a1=E + 1.0, a2=-E, n1=-(Delta - g) / alpha, n0=(Delta * E - g) / alpha
    )


MODELS = {"eq18": eq18, "eq22": eq22, "eq23": eq23_difference, "eq24": eq24}
"""The four discrete models of Sec. 3 as difference equations, by equation number."""


def exactness(alpha: float, Delta: float) -> dict[str, float]:
    """Return each model's largest coefficient deviation from the exact ZOH discretisation.

    For ``eq18``, ``eq22``, ``eq23``, ``eq24``: max |coefficient - ZOH coefficient| over
    (a1, a2, n1, n0) divided by max |ZOH coefficient| of the same kind (the a's are O(1), the
    n's O(Delta^2)); ``eq23_state_space``: max |Phi - Phi_zoh|, |Gamma - Gamma_zoh| entrywise,
    relative in the same way. Exact models give round-off (< 1e-12).
    """
    exact = zoh_difference(alpha, Delta)
    ref = exact.coefficients()
    scale = np.array([max(abs(ref[0]), abs(ref[1]))] * 2 + [max(abs(ref[2]), abs(ref[3]))] * 2)
    out = {
        name: float(np.max(np.abs(model(alpha, Delta).coefficients() - ref) / scale))
        for name, model in MODELS.items()
    }
    Phi, Gamma = eq23(alpha, Delta)
    Phi_z, Gamma_z = zoh_state_space(alpha, Delta)
    out["eq23_state_space"] = float(
        max(
            np.max(np.abs(Phi - Phi_z)) / np.max(np.abs(Phi_z)),
            np.max(np.abs(Gamma - Gamma_z)) / np.max(np.abs(Gamma_z)),
        )
    )
    return out


def exact_samples(alpha: float, Delta: float, u: Array, x0: tuple[float, float]) -> Array:
    """Return theta_k, k = 0..K-1, of Eq. (12) under the held input ``u`` (K,), exactly (ZOH)."""
    Phi, Gamma = zoh_state_space(alpha, Delta)
    x = np.asarray(x0, dtype=float)
    theta = np.empty(len(u))
    for k, uk in enumerate(u):
        theta[k] = x[0]
        x = Phi @ x + Gamma[:, 0] * uk
    return theta


def missing_input_error(alpha: float, f: float, Delta: float) -> float:
    """Return the relative one-step error of Eqs. (18) and (22), paper B, on a sine, to O(Delta).

    Both models put a sample's input on u_k alone, where the exact Eq. (24) has
    n1 u_{k+1} + n0 u_k with n1, n0 = Delta^2 / 2 + O(Delta^3): they miss
    Delta^2 (u_{k+1} - u_k) / 2, whose amplitude under u = sin(2 pi f t) is pi f Delta^3. The
    second difference of theta is Delta^2 theta'' with theta'' = s / (s - alpha) u (Eq. 12), of
    amplitude Delta^2 / sqrt(1 + (alpha / (2 pi f))^2). Their ratio, the ``rel`` of
    ``one_step_errors``, is pi f Delta sqrt(1 + (alpha / (2 pi f))^2) + O(Delta^2).
    """
    return float(np.pi * f * Delta * np.sqrt(1.0 + (alpha / (2.0 * np.pi * f)) ** 2))


def one_step_errors(
    alpha: float, Delta: float, u: Array, x0: tuple[float, float] = (0.0, 0.0)
) -> dict[str, dict[str, float]]:
    """Return the one-step prediction error of each model on exactly sampled data.

    The data are the exact samples of Eq. (12) under the held input ``u`` (units of Eq. 15,
    rad/s^2). Each model predicts theta_{k+2} from the true theta_{k+1}, theta_k, u_{k+1}, u_k.

    Returns
    -------
    dict
        Model name to ``{"rms": RMS error [rad], "max": largest |error| [rad], "rel": RMS error
        divided by the RMS of the second difference theta_{k+2} - 2 theta_{k+1} + theta_k}`` (the
        part of the motion the input explains; a model that only extrapolated would score 1).
    """
    theta = exact_samples(alpha, Delta, u, x0)
    second = theta[2:] - 2.0 * theta[1:-1] + theta[:-2]
    out = {}
    for name, model in MODELS.items():
        err = theta[2:] - model(alpha, Delta).predict(theta, u)
        rms = float(np.sqrt(np.mean(err**2)))
        out[name] = {
            "rms": rms,
            "max": float(np.max(np.abs(err))),
            "rel": rms / float(np.sqrt(np.mean(second**2))),
        }
    return out
