"""Regression model and recursive least squares, Sec. 4 of paper B.

The regression model, Eqs. (25)-(28): theta_{k+2} = Phi_{k+1}^T q with the information vector
Phi_{k+1} = [theta_{k+1}, theta_k, Va_{k+1}, Va_k, g sin theta_{k+1}, g sin theta_k] and the
parameters q = [a1, a2, b1, b2, c1, c2]. (The extracted text shows the Symbol-font letters: its
"F" is Phi, its "q" the parameter vector, called theta-hat in the standard RLS literature.)

It is Eq. (24) with u = beta Va + gamma T_d, T_d = m g l sin theta (Eqs. 13, 15), and is exact
when Va and T_d are constant between samples. On the plant, Va is held (ZOH) but sin theta
varies within a sample, so the model is exact only for the linear part (m = 0) or for a
discrete plant that holds T_d (``simulate_regression_model``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from servo_cli.numerics import portable
from servo_cli.numerics.compiled import njit
from servo_cli.papers.mirsalim.analyses.discrete import eq24
from servo_cli.papers.mirsalim.params import design_coefficients

Array = NDArray[np.float64]

NAMES = ("a1", "a2", "b1", "b2", "c1", "c2")
"""The six parameters of Eq. (28b), in order."""


def regression_parameters(alpha: float, beta: float, gamma_ml: float, Delta: float) -> Array:
    """Return q = [a1, a2, b1, b2, c1, c2] of Eq. (26), paper B, with the sign of c2 corrected.

    a1 = E + 1, a2 = -E, b_i = beta n_i, c_i = gamma m l n_i with E = exp(alpha Delta) and n1,
    n0 the input coefficients of Eq. (24) (b1, c1 multiply time k + 1, b2, c2 time k). m and l
    enter only as the product ``gamma_ml`` = gamma m l = -m l / J.

    Correction: Eq. (26b) prints c2 = -(gamma / alpha)(Delta E - (E - 1) / alpha) m l; it is
    +(gamma / alpha)(...) m l, the same sign as b2 = +(beta / alpha)(...). Evidence: (i) Eq. (25)
    is Eq. (24) with u_k = beta Va_k + gamma m l g sin theta_k (Eqs. 13, 15), so
    c2 / b2 = c1 / b1 = gamma m l / beta; (ii) with the printed sign,
    c1 + c2 = gamma m l (n1 - n0) = -gamma m l alpha Delta^3 / 6 + ..., only |alpha Delta| / 6
    = 0.3 % of the correct gamma m l (n1 + n0) = gamma m l Delta^2 + ... at Delta = 10 ms, so the
    model's steady state (theta constant: (b1 + b2) Va + (c1 + c2) g sin theta = 0) would hold
    the arm against gravity with 0.3 % of the voltage Eq. (12) needs (beta Va = -gamma m g l
    sin theta); (iii) the corrected q reproduces the exact ZOH samples of the linear part and is
    what RLS converges to on a plant for which Eq. (25) is exact (tests/test_paper_b_rls.py).
    """
    d = eq24(alpha, Delta)
    return np.array([d.a1, d.a2, beta * d.n1, beta * d.n0, gamma_ml * d.n1, gamma_ml * d.n0])


def parameters_of(p: Mapping[str, float]) -> Array:
    """Return q of Eq. (26) for a parameter mapping (``servo_cli.papers.mirsalim.params``)."""
    d = design_coefficients(p)
    return regression_parameters(d.alpha, d.beta, d.gamma * p["m"] * p["l"], p["Delta"])


def prior_without_arm(p: Mapping[str, float]) -> Array:
    """Return the chosen initial estimate of the self-tuners: the motor before the arm is fitted.

    Eq. (26) with m = 0: the datasheet motor (J = Jm, E = exp(-0.405) at Delta = 10 ms) and no
    gravity term (c1 = c2 = 0). The paper gives no start; this one is what is known without
    the load, it overestimates the voltage gain b1 + b2 18-fold (a cautious first controller),
    and it leaves the gravity coefficient to be learnt, the initial transient of Sec. 6.
    """
    return parameters_of(dict(p) | {"m": 0.0})


def regressor(theta1: Array, theta0: Array, V1: Array, V0: Array, g: float) -> Array:
    """Return the information vector Phi_{k+1} of Eq. (28a), shape (..., 6).

    ``theta1``, ``V1`` are theta_{k+1}, Va_{k+1}; ``theta0``, ``V0`` are theta_k, Va_k.
    """
    s1, s0 = portable.sin(theta1), portable.sin(theta0)
    return np.stack((theta1, theta0, V1, V0, g * s1, g * s0), axis=-1)


@njit(inline="always")
def _dot(a: Array, b: Array) -> float:
    """sum_i a_i b_i as two partial sums, of the even and of the odd terms, added at the end.

    The order numpy's ``einsum`` takes for these short rows (two SIMD lanes): the code this
    replaced used it, so the committed numbers are unchanged; here it is fixed by this code.
    """
    even = 0.0
    odd = 0.0
    for i in range(0, a.size - 1, 2):
        even += a[i] * b[i]
        odd += a[i + 1] * b[i + 1]
    if a.size % 2:
        even += a[-1] * b[-1]
    return even + odd


@njit(cache=True, error_model="numpy")
def _update(
    q: Array, P: Array, phi: Array, y: Array, lam: float, active: NDArray[np.bool_]
) -> None:
    """``RLS.update`` in place, run by run (``active`` False: the run is left as it is)."""
    n_par = q.shape[1]
    Pphi = np.empty(n_par)
    P_new = np.empty((n_par, n_par))
    for n in range(q.shape[0]):
        if not active[n]:
            continue
        for i in range(n_par):
            Pphi[i] = _dot(P[n, i], phi[n])
        denom = lam + _dot(phi[n], Pphi)
        err = y[n] - _dot(phi[n], q[n])
        for i in range(n_par):
            gain = Pphi[i] / denom
            q[n, i] = q[n, i] + gain * err
            for j in range(n_par):
                P_new[i, j] = (P[n, i, j] - gain * Pphi[j]) / lam
        for i in range(n_par):
            for j in range(n_par):
                P[n, i, j] = 0.5 * (P_new[i, j] + P_new[j, i])


def simulate_regression_model(
    q: Array, V: Array, theta_init: tuple[float, float], g: float
) -> Array:
    """Return theta_k, k = 0..K-1, generated by Eq. (25) itself under the voltages ``V`` (K,).

    This is the plant for which the regression model is exact: the ZOH samples of Eq. (12) with
    both Va and the gravity torque held over each sampling period.
    """
    theta = np.empty(len(V))
    theta[:2] = theta_init
    for k in range(len(V) - 2):
        theta[k + 2] = regressor(theta[k + 1], theta[k], V[k + 1], V[k], g) @ q
    return theta


class RLS:
    """Recursive least squares for N independent runs, Eq. (29) of paper B in its standard form.

    For each run and each new sample (Phi, y), with forgetting factor lambda:

        K     = P Phi / (lambda + Phi^T P Phi)
        q    <- q + K (y - Phi^T q)
        P    <- (P - K Phi^T P) / lambda

    (Goodwin & Sin 1984, Sec. 3.3, the paper's [6]; lambda = 1 gives Eq. 29.)

    Correction of Eq. (29): as printed, the gain P_k Phi_k / (Phi_k^T P_k Phi_k + 1) and the
    target theta_{k+1} belong to the regressor Phi_k (Eq. 27 one sample earlier:
    theta_{k+1} = Phi_k^T q), but the prediction subtracted from the target is Phi_{k+1}^T q_k,
    which predicts theta_{k+2}. Then even the true q gives a non-zero innovation
    theta_{k+1} - theta_{k+2}, so the true parameters would not be a fixed point of the update
    (tests/test_paper_b_rls.py). The consistent form, used here, has Phi_k throughout:
    q_{k+1} = q_k + P_k Phi_k (theta_{k+1} - Phi_k^T q_k) / (1 + Phi_k^T P_k Phi_k), and (29b)
    as printed.

    Parameters
    ----------
    q0 : numpy.ndarray
        Initial estimate, shape (p,) for all runs or (N, p).
    P0 : float or numpy.ndarray
        Initial covariance P_0 = P0 I, or its diagonal, shape (p,) or (N, p). A zero on the
        diagonal holds that parameter at q0: its row and column of P stay zero, so its gain
        K is zero at every update, and the others are estimated as by RLS on the regression
        with the held parameters' terms moved to the target.
    n_runs : int
        Number of runs N.
    lam : float
        Forgetting factor in (0, 1]; 1 (none) by default.
    """

    def __init__(self, q0: Array, P0: float | Array, n_runs: int, lam: float = 1.0) -> None:
        q0 = np.asarray(q0, dtype=float)
        n_par = q0.shape[-1]
        self.lam = lam
        self.q = np.broadcast_to(q0, (n_runs, n_par)).copy()
        diagonal = np.broadcast_to(np.asarray(P0, dtype=float), (n_runs, n_par))
        self.P = diagonal[:, :, None] * np.eye(n_par)

    def update(self, phi: Array, y: Array, active: NDArray[np.bool_] | None = None) -> Array:
        """Update with regressors ``phi`` (N, p) and targets ``y`` (N,); return the estimates.

        Runs where ``active`` is False keep their estimate and covariance.
        """
        self.q, self.P = self.q.copy(), self.P.copy()
        every = np.ones(len(y), dtype=np.bool_) if active is None else active
        _update(self.q, self.P, phi, y, self.lam, every)
        return self.q


def rls_identify(theta: Array, V: Array, q0: Array, P0: float, g: float, lam: float = 1.0) -> Array:
    """Run RLS on recorded angles and voltages of N runs; return the estimate history.

    Parameters
    ----------
    theta, V : numpy.ndarray
        Measured angles [rad] and applied voltages [V], shape (N, K).
    q0 : numpy.ndarray
        Initial estimate (6,) or (N, 6).
    P0, lam : float
        Initial covariance scale and forgetting factor (``RLS``).
    g : float
        Gravitational acceleration of Eq. (28a).

    Returns
    -------
    numpy.ndarray
        q_hat after each sample, shape (N, K, 6); the first two samples hold ``q0`` (the first
        regressor Phi_1 needs theta_1, theta_0 and predicts theta_2).
    """
    theta, V = np.atleast_2d(theta), np.atleast_2d(V)
    n_runs, K = theta.shape
    est = RLS(q0, P0, n_runs, lam)
    hist = np.empty((n_runs, K, len(NAMES)))
    hist[:, :2] = est.q[:, None, :]
    for k in range(2, K):
        phi = regressor(theta[:, k - 1], theta[:, k - 2], V[:, k - 1], V[:, k - 2], g)
        hist[:, k] = est.update(phi, theta[:, k])
    return hist


def samples_to_within(history: Array, q_true: Array, tol: float = 0.01) -> Array:
    """Return, per parameter, the first sample from which |q_hat - q| <= tol |q| holds to the end.

    Parameters
    ----------
    history : numpy.ndarray
        Estimates, shape (K, p) or (N, K, p).
    q_true : numpy.ndarray
        True parameters (p,).
    tol : float
        Relative tolerance (1 % by default).

    Returns
    -------
    numpy.ndarray
        Sample indices, shape (p,) or (N, p); NaN where the estimate is outside at the end.
    """
    inside = np.abs(history - q_true) <= tol * np.abs(q_true)
    K = inside.shape[-2]
    # index of the last sample outside the band, -1 if none; +1 gives the first from which it holds
    outside_rev = np.flip(~inside, axis=-2)
    last_out = np.where(outside_rev.any(axis=-2), K - 1 - np.argmax(outside_rev, axis=-2), -1)
    n = (last_out + 1).astype(float)
    return np.where(inside[..., -1, :], n, math.nan)


COMBINATIONS = {
    "a1": (1.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "a2": (0.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    "b1": (0.0, 0.0, 1.0, 0.0, 0.0, 0.0),
    "b2": (0.0, 0.0, 0.0, 1.0, 0.0, 0.0),
    "c1": (0.0, 0.0, 0.0, 0.0, 1.0, 0.0),
    "c2": (0.0, 0.0, 0.0, 0.0, 0.0, 1.0),
    "a1+a2": (1.0, 1.0, 0.0, 0.0, 0.0, 0.0),
    "b1+b2": (0.0, 0.0, 1.0, 1.0, 0.0, 0.0),
    "c1+c2": (0.0, 0.0, 0.0, 0.0, 1.0, 1.0),
    "a1+2a2": (1.0, 2.0, 0.0, 0.0, 0.0, 0.0),
}
"""Linear combinations of q whose identifiability ``identifiability`` reports.

By Eq. (26): a1 + a2 = 1 (the integrator theta' = omega); a1 + 2 a2 = 1 - E = -alpha Delta + ...
carries the mechanical pole; b1 + b2 and c1 + c2 are the gains of Va and g sin(theta) at low
frequency (their ratio is the feedback-linearisation coefficient of Eq. 33).
"""


def identifiability(phi: Array, q_true: Array, sigma: float) -> dict[str, float]:
    """Return the relative standard error of each parameter and combination from data.

    For least squares on K samples with equation-error variance sigma^2, the covariance of the
    estimate is sigma^2 (Phi^T Phi)^-1 (the limit of sigma^2 P_K of RLS for large P_0). For a
    combination w^T q the standard error is sigma sqrt(w^T (Phi^T Phi)^-1 w); it is divided by
    |w^T q|. A parameter is identifiable separately on these data if its own relative error is
    small; when it is large but that of a sum is small, only the combination is.

    Parameters
    ----------
    phi : numpy.ndarray
        Regressors, shape (K, 6) (``regressor``).
    q_true : numpy.ndarray
        True parameters (6,).
    sigma : float
        Standard deviation of the equation error [rad].

    Returns
    -------
    dict
        Name of ``COMBINATIONS`` to relative standard error, plus ``"cond"``: the condition
        number of Phi^T Phi with the columns scaled by |q_true| (relative sensitivities).
    """
    info = phi.T @ phi
    cov = sigma**2 * np.linalg.inv(info)
    out = {}
    for name, weights in COMBINATIONS.items():
        w = np.asarray(weights)
        out[name] = float(np.sqrt(w @ cov @ w) / abs(w @ q_true))
    D = np.diag(np.abs(q_true))
    out["cond"] = float(np.linalg.cond(D @ info @ D))
    return out


def physical_from_regression(q: Array, Delta: float) -> dict[str, float]:
    """Return alpha, beta and gamma m l recovered from q (inverting Eq. 26, paper B).

    E = -a2, alpha = ln(E) / Delta; beta = (b1 + b2) / (n1 + n0) and
    gamma m l = (c1 + c2) / (n1 + n0) with n1, n0 of Eq. (24). These three are all the physics
    the six parameters hold: Ra, Ka, Kb, J, B, m and l enter only through alpha, beta and
    gamma m l = -m l / J, so none of them is identifiable separately from angle and voltage data.
    """
    alpha = float(portable.log(-q[1])) / Delta
    d = eq24(alpha, Delta)
    n = d.n1 + d.n0
    return {"alpha": alpha, "beta": (q[2] + q[3]) / n, "gamma_ml": (q[4] + q[5]) / n}
