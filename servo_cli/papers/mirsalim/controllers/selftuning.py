"""Self-tuning control with feedback linearisation, Secs. 5-6 of paper B.

Both self-tuners estimate q = [a1, a2, b1, b2, c1, c2] of Eq. (25) by RLS (``rls.RLS``), cancel
the gravity torque with the estimated coefficient (Eq. 33) and control the remaining linear
model

    theta_{k+2} = a1 theta_{k+1} + a2 theta_k + b1 Var_{k+1} + b2 Var_k

with a controller R(q) Var = T(q) u_c - S(q) y, y = theta, R = q + r0, S = s1 q + s2.

Naming. Paper B writes the plant as B(q) y = A(q) u + C(q) e (Eqs. 34-35): its B is the
denominator, its A the numerator, the reverse of Astrom & Wittenmark (A y = B u + C e). In the
notation of Eq. (25) the paper's polynomials are B(q) = q^2 - a1 q - a2 and A(q) = b1 q + b2
(Eq. 34's b_i are minus Eq. 25's a_i, its a_i are Eq. 25's b_i). The code keeps the paper's
names: ``B`` the poles, ``A`` the zeros.

Minimum variance (``MinimumVarianceSelfTuner``): B R + A S = q C (Eq. 38), so the closed loop
has the poles of the noise polynomial C and one at 0, and the plant zero (at -b2 / b1, close to
-1 for small Delta: the "very underdamped zero" of Sec. 1) is not cancelled.

Pole placement (``PolePlacementSelfTuner``, Astrom & Wittenmark 1989, Sec. 3.2, no zero
cancellation): B R + A S = A_m A_o, T = t0 A_o with t0 = A_m(1) / A(1), so y = t0 A / A_m u_c.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from servo_cli.errors import SolverError
from servo_cli.numerics import portable
from servo_cli.papers.mirsalim.controllers.rls import RLS, regressor

Array = NDArray[np.float64]

# Sample instants are k * Delta in floating point; a switch of the reference at a multiple of
# Delta must count as reached at that sample.
_GRID_EPS = 1e-9


def double_pole(omega: float, Delta: float) -> Array:
    """Return [1, p1, p2] of (q - exp(-omega Delta))^2, a monic polynomial in q."""
    z = float(portable.exp(-omega * Delta))
    return np.array([1.0, -2.0 * z, z * z])


@dataclass(frozen=True)
class PulseReference:
    """The command u_c of Sec. 6, paper B: a periodic pulse between -amplitude and +amplitude.

    u_c = +amplitude on [0, period / 2), -amplitude on [period / 2, period), and so on.
    ``amplitude`` and ``period`` may hold one value per run (shape (N,)); u_c then has one value
    per run.
    """

    amplitude: float | Array
    period: float | Array

    def __call__(self, t: float) -> float | Array:
        """Return u_c(t) [rad], a float for scalar fields, else shape (N,)."""
        phase = ((t + _GRID_EPS) % self.period) / self.period
        value = np.where(phase < 0.5, self.amplitude, np.negative(self.amplitude))
        return float(value) if value.ndim == 0 else value


def sylvester_det(A: Array) -> Array:
    """Return det of the Sylvester matrix of ``diophantine`` (the resultant of A and B, Eq. 38).

    det [[1, A1, 0], [B1, A2, A1], [B2, 0, A2]] = A2^2 - A1 A2 B1 + A1^2 B2 = A1^2 B(-A2 / A1):
    zero exactly when the zero of A(q) is a root of B(q). Takes A (N, 2) and B (N, 2) stacked as
    ``np.concatenate((A, B), axis=-1)``.
    """
    A1, A2, B1, B2 = A[..., 0], A[..., 1], A[..., 2], A[..., 3]
    return A2**2 - A1 * A2 * B1 + A1**2 * B2


def diophantine(B: Array, A: Array, D: Array) -> tuple[Array, Array, Array]:
    """Solve B R + A S = D for R = q + r0, S = s1 q + s2, Eq. (38) of paper B (D = q C there).

    Parameters
    ----------
    B : numpy.ndarray
        [B1, B2] of the monic B(q) = q^2 + B1 q + B2 (the plant's poles), shape (2,) or (N, 2).
    A : numpy.ndarray
        [A1, A2] of A(q) = A1 q + A2 (the plant's zero), shape (2,) or (N, 2).
    D : numpy.ndarray
        [D1, D2, D3] of the monic D(q) = q^3 + D1 q^2 + D2 q + D3, shape (3,) or (N, 3).

    Returns
    -------
    tuple of numpy.ndarray
        r0, s1, s2. Matching the coefficients of q^2, q^1, q^0 gives the linear system
        r0 + A1 s1 = D1 - B1; B1 r0 + A2 s1 + A1 s2 = D2 - B2; B2 r0 + A2 s2 = D3, solved by
        Cramer's rule with the Sylvester determinant (``sylvester_det``): elementwise IEEE
        arithmetic, so the same bits on every CPU (a LAPACK solve goes through the BLAS
        kernels the CPU selects), and about ten times faster than a batched
        ``numpy.linalg.solve`` of 3 x 3 systems.

    Raises
    ------
    SolverError
        If A and B have a common root (the Sylvester matrix is singular): then B R + A S can only
        reach multiples of the common factor.
    """
    B, A, D = np.atleast_2d(B), np.atleast_2d(A), np.atleast_2d(D)
    det = sylvester_det(np.concatenate((A, B), axis=-1))
    if np.any(np.abs(det) <= 1e-12 * (A[:, 0] ** 2 + A[:, 1] ** 2)):
        raise SolverError("Eq. (38): A(q) and B(q) have a common root; no unique R, S")
    A1, A2, B1, B2 = A[:, 0], A[:, 1], B[:, 0], B[:, 1]
    e1, e2, e3 = D[:, 0] - B1, D[:, 1] - B2, D[:, 2]
    r0 = (e1 * A2 * A2 - A1 * A2 * e2 + A1 * A1 * e3) / det
    s1 = (e2 * A2 - A1 * e3 - e1 * (B1 * A2 - A1 * B2)) / det
    s2 = (A2 * e3 - A1 * (B1 * e3 - B2 * e2) - e1 * A2 * B2) / det
    return r0, s1, s2


def polynomials(q: Array) -> tuple[Array, Array]:
    """Return the paper's B = [B1, B2] (q^2 + B1 q + B2) and A = [A1, A2] from q of Eq. (25).

    B1 = -a1, B2 = -a2, A1 = b1, A2 = b2 (Eq. 34 against Eq. 25 with the gravity cancelled).
    """
    q = np.atleast_2d(q)
    return -q[:, 0:2], q[:, 2:4]


@dataclass(frozen=True)
class Design:
    """One controller R Var = T u_c - S y for N runs.

    Attributes
    ----------
    r0, s1, s2 : numpy.ndarray
        R = q + r0, S = s1 q + s2, shape (N,).
    t : numpy.ndarray
        Weights of [u_c(k), u_c(k-1), u_c(k-2)], shape (N, 3): the control law is
        Var_k = -r0 Var_{k-1} + t . u_c - s1 y_k - s2 y_{k-1}.
    """

    r0: Array
    s1: Array
    s2: Array
    t: Array


def mv_design(q: Array, C: Array) -> Design:
    """Minimum-variance design, Eqs. (38)-(40) of paper B, in a causal form.

    R, S from B R + A S = q C (Eq. 38). Eq. (40) prints T(q) = C(q) / (a1 + a2) (Eq. 34's a_i,
    i.e. A(1) = b1 + b2 of Eq. 25), which makes the static gain A(1) T(1) / C(1) of Eq. (37)
    equal to 1. With deg T = 2 > deg R = 1 the law R Var = T u_c - S y reads
    Var_k = -r0 Var_{k-1} + (u_c(k+1) + c1 u_c(k) + c2 u_c(k-1)) / A(1) - s1 y_k - s2 y_{k-1}:
    it needs the command one sample ahead, so it is not causal. The causal form used here
    applies Eq. (40)'s T to the command delayed by one sample, T(q) / q:
    Var_k = -r0 Var_{k-1} + (u_c(k) + c1 u_c(k-1) + c2 u_c(k-2)) / A(1) - s1 y_k - s2 y_{k-1}.
    It keeps Eq. (40)'s coefficients and unit static gain, and by Eq. (37) the reference
    response is y = A(q) / (q^2 A(1)) u_c: C cancels, and without saturation a step is followed
    in two samples, y_k = (b1 u_c(k-1) + b2 u_c(k-2)) / (b1 + b2), while disturbances decay with
    the poles of C. (The other causal choice, T = q C(1) / A(1), is the pole-placement law with
    A_m = C and A_o = q.)

    Parameters
    ----------
    q : numpy.ndarray
        Parameters of Eq. (25), shape (6,) or (N, 6).
    C : numpy.ndarray
        [1, c1, c2] of the noise polynomial C(q) = q^2 + c1 q + c2 (Eq. 34).
    """
    B, A = polynomials(q)
    D = np.broadcast_to(np.array([C[1], C[2], 0.0]), (B.shape[0], 3))
    r0, s1, s2 = diophantine(B, A, D)
    A1 = A.sum(axis=1)
    t = np.stack((1.0 / A1, C[1] / A1, C[2] / A1), axis=-1)
    return Design(r0, s1, s2, t)


def pp_design(q: Array, Am: Array, p_o: float) -> Design:
    """Pole-placement design without zero cancellation (Astrom & Wittenmark 1989, Sec. 3.2).

    In paper B's naming: B R + A S = A_m A_o with A_o = q - p_o, T = t0 A_o,
    t0 = A_m(1) / A(1), so the reference response is y = t0 A(q) / A_m(q) u_c (unit static gain,
    plant zero kept) and Var_k = -r0 Var_{k-1} + t0 (u_c(k) - p_o u_c(k-1)) - s1 y_k - s2 y_{k-1}.

    Parameters
    ----------
    q : numpy.ndarray
        Parameters of Eq. (25), shape (6,) or (N, 6).
    Am : numpy.ndarray
        [1, m1, m2] of the monic model polynomial A_m(q).
    p_o : float
        Root of the observer polynomial A_o(q) = q - p_o.
    """
    B, A = polynomials(q)
    D = np.array([Am[1] - p_o, Am[2] - Am[1] * p_o, -Am[2] * p_o])
    r0, s1, s2 = diophantine(B, A, np.broadcast_to(D, (B.shape[0], 3)))
    t0 = Am.sum() / A.sum(axis=1)
    t = np.stack((t0, -p_o * t0, np.zeros_like(t0)), axis=-1)
    return Design(r0, s1, s2, t)


@dataclass(kw_only=True)
class SelfTuner(ABC):
    """Self-tuning controller with feedback linearisation, Secs. 5-6 of paper B.

    At each sample k, for every run: (1) RLS update of q (Eq. 29, standard form) with
    Phi_{k-1} -> theta_k from the measured angles and the applied voltages; (2) redesign of
    R, S, T from the estimates (``design``); (3) the linear law Var_k = -r0 Var_{k-1} +
    t . u_c - s1 y_k - s2 y_{k-1}; (4) feedback linearisation, Eq. (33),
    Va_k = Var_k - kappa g sin(y_k) with kappa = (c1 + c2) / (b1 + b2) estimating
    gamma m l / beta (by Eq. 26, c1 / b1 = c2 / b2 = gamma m l / beta); (5) saturation at the
    supply, |Va| <= V_max.

    The controller keeps Var_k = Va_k + kappa g sin(y_k) of the voltage actually applied
    (anti-windup: the recursion of R sees the saturated input) and feeds the applied Va to RLS.
    Where an estimate gives no valid design (A and B with a common root, or A(1) = b1 + b2 <= 0,
    a voltage gain of the wrong sign), the run designs from its last valid estimate. Before the
    first sample the loop is taken to be at rest: past angles and commands equal y_0, past
    voltages 0.

    Attributes
    ----------
    reference : PulseReference
        Command u_c(t).
    q0 : numpy.ndarray
        Initial estimate (6,) or (N, 6).
    P0 : float
        Initial RLS covariance scale; 0 freezes the estimates at ``q0`` (known parameters).
    V_max : float
        Supply voltage [V].
    g : float
        Gravitational acceleration of Eq. (28a) [m/s^2].
    lam : float
        RLS forgetting factor.
    estimated : numpy.ndarray
        1 for each parameter of q that RLS estimates, 0 for one held at ``q0``, shape (6,) or
        (N, 6); all six by default. P_0 is P0 times this diagonal (``rls.RLS``).
    """

    # servo_cli.sim.batch.stack: q0 and estimated may hold one row per run
    PER_RUN_ARRAYS = ("q0", "estimated")

    reference: PulseReference
    q0: Array
    P0: float
    V_max: float
    g: float
    lam: float = 1.0
    estimated: Array = field(default_factory=lambda: np.ones(6))
    _k: int = field(default=0, init=False, repr=False)
    _hist: list[Array] = field(default_factory=list, init=False, repr=False)
    _uc_hist: list[Array] = field(default_factory=list, init=False, repr=False)

    @abstractmethod
    def design(self, q: Array) -> Design:
        """Return the controller for the estimates ``q`` (N, 6)."""

    def reset(self, n_runs: int) -> None:
        """Start every run from ``q0`` with an empty history."""
        self._k = 0
        self._hist = []
        self._uc_hist = []
        P0 = np.asarray(self.P0, dtype=float)[..., None] * self.estimated
        self._rls = RLS(self.q0, P0, n_runs, self.lam)
        self._q_used = self._rls.q.copy()
        if not np.all(self._valid(self._q_used)):
            raise SolverError("self-tuner: the initial estimate q0 gives no valid design")
        self._design = self.design(self._q_used)
        self._kappa = self._coupling(self._q_used)

    @staticmethod
    def _coupling(q: Array) -> Array:
        return (q[:, 4] + q[:, 5]) / (q[:, 2] + q[:, 3])

    @staticmethod
    def _valid(q: Array) -> NDArray[np.bool_]:
        A = q[:, 2:4]
        det = sylvester_det(np.concatenate((A, -q[:, 0:2]), axis=-1))
        return (np.abs(det) > 1e-12 * (A[:, 0] ** 2 + A[:, 1] ** 2)) & (A.sum(axis=1) > 0.0)

    @property
    def estimates(self) -> Array:
        """Return q_hat after each sample of the last simulation, shape (N, K + 1, 6)."""
        return np.stack(self._hist, axis=1)

    def signals(self) -> dict[str, Array]:
        """Return the command ``u_c`` (N, K + 1) [rad] and the estimates ``q`` (N, K + 1, 6)."""
        return {"u_c": np.stack(self._uc_hist, axis=1), "q": self.estimates}

    def __call__(self, t: float, y: Array) -> Array:
        """Return the armature voltage Va_k [V] for the measured angles ``y[:, 0]``."""
        theta = y[:, 0]
        if self._k == 0:
            self._theta = np.stack((theta, theta), axis=1)  # theta_{k-1}, theta_{k-2}
            self._V = np.zeros((len(theta), 2))  # Va_{k-1}, Va_{k-2}
            self._Var = np.zeros(len(theta))  # Var_{k-1}
            self._uc = np.repeat(theta[:, None], 3, axis=1)  # u_c(k), u_c(k-1), u_c(k-2)
        else:
            phi = regressor(
                self._theta[:, 0], self._theta[:, 1], self._V[:, 0], self._V[:, 1], self.g
            )
            active = np.full(len(theta), self._k >= 2)
            q = self._rls.update(phi, theta, active)
            ok = self._valid(q)
            self._q_used = np.where(ok[:, None], q, self._q_used)
            self._design = self.design(self._q_used)
            self._kappa = self._coupling(self._q_used)
        self._uc = np.roll(self._uc, 1, axis=1)
        self._uc[:, 0] = self.reference(t)
        self._uc_hist.append(self._uc[:, 0].copy())
        d = self._design
        Var = -d.r0 * self._Var + np.einsum("ni,ni->n", d.t, self._uc)
        Var -= d.s1 * theta + d.s2 * self._theta[:, 0]
        gravity = self._kappa * self.g * portable.sin(theta)
        Va = np.clip(Var - gravity, -self.V_max, self.V_max)
        self._Var = Va + gravity
        self._theta = np.stack((theta, self._theta[:, 0]), axis=1)
        self._V = np.stack((Va, self._V[:, 0]), axis=1)
        self._hist.append(self._rls.q.copy())
        self._k += 1
        return Va


@dataclass(kw_only=True)
class MinimumVarianceSelfTuner(SelfTuner):
    """The paper's self-tuner: feedback linearisation and the minimum-variance law (``mv_design``).

    Attributes
    ----------
    C : numpy.ndarray
        [1, c1, c2] of the noise polynomial C(q) (Eq. 34), chosen (``double_pole``).
    """

    C: Array

    def design(self, q: Array) -> Design:
        """Return ``mv_design(q, C)``."""
        return mv_design(q, self.C)


@dataclass(kw_only=True)
class PolePlacementSelfTuner(SelfTuner):
    """The comparison of Sec. 6: feedback linearisation and pole placement (``pp_design``).

    Attributes
    ----------
    Am : numpy.ndarray
        [1, m1, m2] of the model polynomial A_m(q), chosen (``double_pole``).
    p_o : float
        Observer root, A_o(q) = q - p_o.
    """

    Am: Array
    p_o: float

    def design(self, q: Array) -> Design:
        """Return ``pp_design(q, Am, p_o)``."""
        return pp_design(q, self.Am, self.p_o)
