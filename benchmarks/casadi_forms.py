"""Paper A's two optimal-control problems built in CasADi for ``bench_casadi.py``.

The same problems, built independently in CasADi (``pip install -e '.[bench]'``) the way an expert
would and the way a user writes them first:

* exp2, nonlinear time-optimal (Eqs. 15-16, corrected Table 1): min T subject to the model,
  |u| <= 1, rest to rest at x1f. Reference: the phase-plane quadrature (T and t1).

  - plain: direct collocation, Radau IIA with 3 points (order 5, L-stable) on a uniform mesh of
    N = 400 intervals of length T / N, T free, u free in [-1, 1] and constant on each interval;
    t1 is read as the time u spends at +1, sum h (1 + u) / 2.
  - structured: the bang-bang structure imposed, u = +1 on [0, t1] and u = -1 on [t1, t1 + t2],
    the same Radau IIA on N / 2 intervals in each phase, graded as the cube of the interval index
    towards the phase's rest end (t = 0, t = T), where the smoothed friction (alpha = 1000) turns
    on within |x2| ~ 1e-3 rad/s; the unknowns are the states and t1, t2 (a square system).
  - Opti: the form users write first, ``casadi.Opti`` on MX with one RK4 step per interval on a
    uniform mesh of N = 400 intervals (direct multiple shooting), not expanded, IPOPT's defaults;
    built into a function with ``Opti.to_function`` so that building and solving are timed apart.

* exp5, quadratic index (Eq. 10) on the nonlinear model, |u| <= 1, from rest to x1f over 60 s
  (the tail beyond is below 1e-8), on the mesh of N = 800 intervals graded as the project's direct
  method (600 uniform to 5 s, 200 geometric to 60 s). Reference: the structural solver with the
  split at 60 s.

  - plain: direct collocation, the same Radau IIA (implicit: the smoothed friction is stiff near
    rest, about 190 1/s), u constant on each interval, S by the Radau quadrature.
  - structured: the optimum's structure imposed, u = +1 on a first arc of free length t1 (N / 8
    intervals graded towards t = 0), then u free on the plain mesh's shape scaled onto [t1, 60 s].
    From the plain form's guess IPOPT needs about 350 iterations on it (plain: 95): t1 scales
    every interval, which couples the whole mesh; it is printed, the ratio is the plain one's.
  - Opti: ``casadi.Opti`` with the implicit trapezoid, as users write it first.

The collocation problems are built as one SX function of an interval (the collocation defects and,
for exp5, the cost), mapped over the mesh and expanded into one SX graph by ``nlpsol`` (``expand``);
IPOPT runs with MUMPS, the adaptive barrier update, tol 1e-10 and MUMPS's own scaling off
(``IPOPT``): IPOPT scales the problem already, and with MUMPS's scaling the structured problem's
factorisation is a hundred times slower. The IPOPT plugin is loaded before any timing.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from servo_cli.papers.gorczyca.mse import QuadraticIndex
from servo_cli.papers.gorczyca.params import PAPER_A
from servo_cli.papers.gorczyca.plants import NonlinearServo

P = {k: v.value for k, v in PAPER_A.items()}
X1F = P["x1f"]
DEGREE = 3  # Radau IIA collocation points per interval
GRADE = 3.0  # the structured mesh: interval boundaries at d (i / n)^GRADE from the rest end
IPOPT = {
    "expand": True,
    "error_on_fail": True,
    "print_time": False,
    "ipopt.print_level": 0,
    "ipopt.sb": "yes",
    "ipopt.linear_solver": "mumps",
    "ipopt.mumps_scaling": 0,  # IPOPT scales already (see the module docstring)
    "ipopt.mu_strategy": "adaptive",
    "ipopt.tol": 1e-10,
}
OPTI_OPTIONS = ({"print_time": False, "error_on_fail": True}, {"print_level": 0, "sb": "yes"})
"""The Opti forms' (casadi, ipopt) options: IPOPT's defaults, its output off."""


def casadi_model(ca, model: NonlinearServo):
    """dx/dt of Eqs. (15)-(16) as a CasADi SX function of (x, u), as ``model.rhs``."""
    x = ca.SX.sym("x", 2)
    u = ca.SX.sym("u")
    x2 = x[1]
    am, ap = model.a_minus, model.a_plus

    def horner(coefs) -> object:
        out = coefs[-1]
        for c in reversed(coefs[:-1]):
            out = c + x2 * out
        return out

    # Eq. (8) and Eq. (6) of paper A (a7+ sign corrected, as
    # servo_cli.papers.gorczyca.plants.g_static)
    g_plus = (
        ap[0] * x2 + horner(ap[1:5]) * ca.exp(ap[5] * x2) + horner(ap[6:10]) * ca.exp(ap[10] * x2)
    )
    g_minus = (
        am[0] * x2 + horner(am[1:6]) * ca.exp(am[6] * x2) + horner(am[7:11]) * ca.exp(am[11] * x2)
    )
    g = ca.if_else(x2 > 0, g_plus, ca.if_else(x2 < 0, g_minus, 0))
    scale = model.friction_scale * 2.0 / np.pi
    smooth = scale * g * ca.fabs(ca.atan(model.alpha * x2))
    return ca.Function("f", [x, u], [ca.vertcat(x2, model.c * (u - smooth))])


def model_deviation(ca, model: NonlinearServo) -> float:
    """Return max |dx2/dt| difference of ``casadi_model`` and ``model.rhs`` on |x2| <= 4 rad/s."""
    near = np.geomspace(1e-7, 1e-1, 61)  # the smoothing's layer, |x2| < 1e-3 rad/s
    x2 = np.concatenate((np.linspace(-4.0, 4.0, 801), near, -near, [0.0]))
    f = casadi_model(ca, model).map(x2.size)
    worst = 0.0
    for u in (-1.0, 0.3, 1.0):
        ours = model.rhs(np.column_stack((np.zeros_like(x2), x2)), np.full(x2.size, u))[:, 1]
        theirs = f(np.vstack((np.zeros_like(x2), x2)), u).full()[1]
        worst = max(worst, float(np.max(np.abs(ours - theirs))))
    return worst


def radau(ca) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return Radau IIA's points tau (0 first), C[j, r] = L_j'(tau_r) and B[j] = int_0^1 L_j.

    L_j is the Lagrange polynomial of the points 0 = tau_0 < tau_1 < ... < tau_DEGREE = 1 (the
    collocation points and the interval's start); the last point is the interval's end (the
    method is stiffly accurate), so consecutive intervals share it.
    """
    tau = np.array([0.0, *ca.collocation_points(DEGREE, "radau")])
    C = np.empty((DEGREE + 1, DEGREE + 1))
    B = np.empty(DEGREE + 1)
    for j in range(DEGREE + 1):
        others = np.delete(tau, j)
        L = np.polynomial.Polynomial.fromroots(others) / np.prod(tau[j] - others)
        C[j] = L.deriv()(tau)
        B[j] = L.integ()(1.0)
    return tau, C, B


def radau_interval(ca, f, running: Callable | None = None):
    """Return the SX function (X, u, h) -> defects [, cost] of one collocation interval.

    X (2 x (DEGREE + 1)) holds the states at the interval's start and at its collocation points,
    u the control (constant on the interval), h the interval's length. The defects (2 x DEGREE)
    are sum_j X_j L_j'(tau_r) - h f(X_r, u) at the collocation points r; the cost, if
    ``running(x, u)`` (row-wise in the points) is given, is its integral by Radau's quadrature.
    """
    _, C, B = radau(ca)
    X = ca.SX.sym("X", 2, DEGREE + 1)
    u = ca.SX.sym("u")
    h = ca.SX.sym("h")
    U = ca.repmat(u, 1, DEGREE)
    out = [X @ C[:, 1:] - h * f.map(DEGREE)(X[:, 1:], U)]
    if running is not None:
        out.append(h * (running(X[:, 1:], U) @ B[1:]))
    return ca.Function("interval", [X, u, h], out)


def interval_columns(N: int) -> list[int]:
    """Columns of the N intervals' X blocks in the states (2 x (DEGREE N + 1)), in order."""
    return [DEGREE * k + r for k in range(N) for r in range(DEGREE + 1)]


def point_times(ca, grid: np.ndarray) -> np.ndarray:
    """Times of the states' columns on a mesh: each interval's start and collocation points."""
    tau, _, _ = radau(ca)
    starts = grid[:-1, None] + np.diff(grid)[:, None] * tau[None, :-1]
    return np.append(starts.ravel(), grid[-1])


def state_bounds(n_points: int, start, end=None) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the states' part of the NLP's x: free, but fixed at the start (and end)."""
    lb, ub = np.full(2 * n_points, -np.inf), np.full(2 * n_points, np.inf)
    lb[:2] = ub[:2] = start
    if end is not None:
        lb[-2:] = ub[-2:] = end
    return lb, ub


def nlpsol_call(solver, x0: np.ndarray, lbx: np.ndarray, ubx: np.ndarray):
    """Return the solve: one call of ``solver`` (g = 0), giving x, the objective and iterations."""

    def solve() -> tuple[np.ndarray, float, int]:
        res = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
        return res["x"].full().ravel(), float(res["f"]), int(solver.stats()["iter_count"])

    return solve


T_GUESS, SWITCH_GUESS = 2.3, 0.7  # exp2's guess: T, and t1 / T; x1 linear in t, x2 = 0


def exp2_guess(t: np.ndarray) -> np.ndarray:
    """The states' guess at the times t: x1 = x1f t / T_GUESS, x2 = 0."""
    return np.column_stack((X1F * t / T_GUESS, np.zeros_like(t))).ravel()


def exp2_plain(ca, model: NonlinearServo, N: int):
    """Build exp2's plain collocation (uniform mesh scaled by T, u free); return its solve."""
    f = casadi_model(ca, model)
    X = ca.MX.sym("X", 2, DEGREE * N + 1)
    U = ca.MX.sym("U", 1, N)
    T = ca.MX.sym("T")
    defects = radau_interval(ca, f).map(N)(X[:, interval_columns(N)], U, ca.repmat(T / N, 1, N))
    nlp = {"x": ca.vertcat(ca.vec(X), ca.vec(U), T), "f": T, "g": ca.vec(defects)}
    solver = ca.nlpsol("plain", "ipopt", nlp, IPOPT)
    lbs, ubs = state_bounds(X.shape[1], (0.0, 0.0), (X1F, 0.0))
    grid = np.linspace(0.0, T_GUESS, N + 1)
    u0 = np.where(grid[:-1] < SWITCH_GUESS * T_GUESS, 1.0, -1.0)
    call = nlpsol_call(
        solver,
        np.concatenate((exp2_guess(point_times(ca, grid)), u0, [T_GUESS])),
        np.concatenate((lbs, -np.ones(N), [0.5])),
        np.concatenate((ubs, np.ones(N), [np.inf])),
    )

    def solve() -> tuple[tuple[float, float], int]:
        x, T_opt, iterations = call()
        u = x[-1 - N : -1]
        return (T_opt, float(np.sum(T_opt / N * (1.0 + u) / 2.0))), iterations

    return solve


def exp2_structured(ca, model: NonlinearServo, N: int):
    """Build exp2 with its bang-bang structure imposed (two graded phases); return its solve."""
    f = casadi_model(ca, model)
    n = N // 2
    ds = np.diff((np.arange(n + 1) / n) ** GRADE)  # fine at t = 0; reversed, fine at t = T
    X = ca.MX.sym("X", 2, DEGREE * N + 1)
    t = ca.MX.sym("t", 2)  # the durations t1 (u = +1) and t2 (u = -1)
    h = ca.horzcat(t[0] * ca.DM(ds).T, t[1] * ca.DM(ds[::-1]).T)
    u = ca.DM(np.repeat([1.0, -1.0], n)).T
    defects = radau_interval(ca, f).map(N)(X[:, interval_columns(N)], u, h)
    nlp = {"x": ca.vertcat(ca.vec(X), t), "f": t[0] + t[1], "g": ca.vec(defects)}
    solver = ca.nlpsol("structured", "ipopt", nlp, IPOPT)
    lbs, ubs = state_bounds(X.shape[1], (0.0, 0.0), (X1F, 0.0))
    t0 = T_GUESS * np.array([SWITCH_GUESS, 1.0 - SWITCH_GUESS])
    grid = np.concatenate((t0[0] * np.cumsum([0.0, *ds]), t0[0] + t0[1] * np.cumsum(ds[::-1])))
    call = nlpsol_call(
        solver,
        np.concatenate((exp2_guess(point_times(ca, grid)), t0)),
        np.concatenate((lbs, [0.1, 0.1])),
        np.concatenate((ubs, [np.inf, np.inf])),
    )

    def solve() -> tuple[tuple[float, float], int]:
        x, T_opt, iterations = call()
        return (T_opt, x[-2]), iterations

    return solve


def rk4(f, x, u, h):
    """One classical RK4 step of dx/dt = f(x, u), u held."""
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def exp2_opti(ca, model: NonlinearServo, N: int):
    """Build exp2 as users write it first (Opti, RK4 multiple shooting); return its solve."""
    f = casadi_model(ca, model)
    opti = ca.Opti()
    X = opti.variable(2, N + 1)
    U = opti.variable(1, N)
    T = opti.variable()
    opti.minimize(T)
    for k in range(N):
        opti.subject_to(X[:, k + 1] == rk4(f, X[:, k], U[k], T / N))
    opti.subject_to(opti.bounded(-1, U, 1))
    opti.subject_to(X[:, 0] == 0)
    opti.subject_to(X[:, N] == ca.vertcat(X1F, 0))
    opti.subject_to(T >= 0.5)
    opti.solver("ipopt", *OPTI_OPTIONS)
    solver = opti.to_function("exp2_opti", [X, U, T], [T, U])  # the variables' initial guesses in
    grid = np.linspace(0.0, T_GUESS, N + 1)
    X0 = exp2_guess(grid).reshape(-1, 2).T
    U0 = np.where(grid[:-1] < SWITCH_GUESS * T_GUESS, 1.0, -1.0)

    def solve() -> tuple[tuple[float, float], None]:
        T_opt, u = (v.full().ravel() for v in solver(X0, U0, T_GUESS))
        return (float(T_opt[0]), float(np.sum(T_opt[0] / N * (1.0 + u) / 2.0))), None

    return solve


TAU_GUESS = 0.8  # exp5's guess: x1 = x1f (1 - exp(-t / tau)), u = 0 (x1 = x1f is infeasible at 0)


def exp5_guess(t: np.ndarray) -> np.ndarray:
    """The states' guess at the times t, a smooth rest-to-target path."""
    decay = np.exp(-t / TAU_GUESS)
    return np.column_stack((X1F * (1.0 - decay), X1F / TAU_GUESS * decay)).ravel()


def exp5_plain(ca, model: NonlinearServo, index: QuadraticIndex, grid: np.ndarray):
    """Build exp5's plain collocation on the mesh ``grid``; return its solve."""
    f = casadi_model(ca, model)
    N = grid.size - 1
    X = ca.MX.sym("X", 2, DEGREE * N + 1)
    U = ca.MX.sym("U", 1, N)

    def running(x, u):
        e, v = x[0, :] - index.x1f, x[1, :]
        return 0.5 * (index.q1 * e**2 + index.q2 * v**2 + index.R * u**2)

    interval = radau_interval(ca, f, running).map(N)
    defects, cost = interval(X[:, interval_columns(N)], U, ca.DM(np.diff(grid)).T)
    nlp = {"x": ca.vertcat(ca.vec(X), ca.vec(U)), "f": ca.sum2(cost), "g": ca.vec(defects)}
    solver = ca.nlpsol("plain", "ipopt", nlp, IPOPT)
    lbs, ubs = state_bounds(X.shape[1], (0.0, 0.0))
    call = nlpsol_call(
        solver,
        np.concatenate((exp5_guess(point_times(ca, grid)), np.zeros(N))),
        np.concatenate((lbs, -np.ones(N))),
        np.concatenate((ubs, np.ones(N))),
    )

    def solve() -> tuple[tuple[float], int]:
        _, S, iterations = call()
        return (S,), iterations

    return solve


BANG_GUESS = 1.2  # exp5's guess of the first arc's length [s] (the solver finds 1.6)


def exp5_structured(ca, model: NonlinearServo, index: QuadraticIndex, grid: np.ndarray):
    """Build exp5 with the optimum's structure imposed (a bang arc, then u free); its solve.

    The structural solver finds u = +1 on [0, t1], then an interior arc (|u| < 1) to rest:
    here u = +1 is fixed on N1 = N / 8 intervals of [0, t1] graded as exp2's towards the rest at
    t = 0 (where the smoothed friction switches), t1 an unknown, and
    the remaining intervals carry the plain mesh's shape (``grid`` without its first N1
    intervals, scaled affinely onto [t1, 60 s]) with u free in [-1, 1]; the same Radau IIA.
    """
    f = casadi_model(ca, model)
    N = grid.size - 1
    n1 = N // 8
    shape = np.diff(grid[n1:]) / (grid[-1] - grid[n1])  # phase 2's intervals, summing to 1
    X = ca.MX.sym("X", 2, DEGREE * N + 1)
    U = ca.MX.sym("U", 1, N - n1)
    t1 = ca.MX.sym("t1")
    first = np.diff((np.arange(n1 + 1) / n1) ** GRADE)  # graded towards the rest at t = 0
    h = ca.horzcat(t1 * ca.DM(first).T, (grid[-1] - t1) * ca.DM(shape).T)
    u = ca.horzcat(ca.DM.ones(1, n1), U)

    def running(x, v):
        e, w = x[0, :] - index.x1f, x[1, :]
        return 0.5 * (index.q1 * e**2 + index.q2 * w**2 + index.R * v**2)

    defects, cost = radau_interval(ca, f, running).map(N)(X[:, interval_columns(N)], u, h)
    nlp = {"x": ca.vertcat(ca.vec(X), ca.vec(U), t1), "f": ca.sum2(cost), "g": ca.vec(defects)}
    solver = ca.nlpsol("structured", "ipopt", nlp, IPOPT)
    lbs, ubs = state_bounds(X.shape[1], (0.0, 0.0))
    late = BANG_GUESS + (grid[-1] - BANG_GUESS) * np.cumsum(shape)
    guess_grid = np.concatenate((BANG_GUESS * np.cumsum([0.0, *first]), late))
    call = nlpsol_call(
        solver,
        np.concatenate((exp5_guess(point_times(ca, guess_grid)), np.zeros(N - n1), [BANG_GUESS])),
        np.concatenate((lbs, -np.ones(N - n1), [0.05])),
        np.concatenate((ubs, np.ones(N - n1), [grid[-1] / 2])),
    )

    def solve() -> tuple[tuple[float], int]:
        _, S, iterations = call()
        return (S,), iterations

    return solve


def exp5_opti(ca, model: NonlinearServo, index: QuadraticIndex, grid: np.ndarray):
    """Build exp5 as users write it first (Opti, implicit trapezoid); return its solve."""
    f = casadi_model(ca, model)
    N = grid.size - 1
    h = np.diff(grid)
    opti = ca.Opti()
    X = opti.variable(2, N + 1)
    U = opti.variable(1, N)
    cost = 0
    for k in range(N):
        xk, xn = X[:, k], X[:, k + 1]
        opti.subject_to(xn == xk + h[k] / 2 * (f(xk, U[k]) + f(xn, U[k])))
        # trapezoid on the states, exact for the held control
        e0, e1 = X[0, k] - X1F, X[0, k + 1] - X1F
        v0, v1 = X[1, k], X[1, k + 1]
        states = index.q1 * (e0**2 + e1**2) / 2 + index.q2 * (v0**2 + v1**2) / 2
        cost += h[k] / 2 * (states + index.R * U[k] ** 2)
    opti.minimize(cost)
    opti.subject_to(opti.bounded(-1, U, 1))
    opti.subject_to(X[:, 0] == 0)
    opti.solver("ipopt", *OPTI_OPTIONS)
    solver = opti.to_function("exp5_opti", [X, U], [cost])  # the variables' initial guesses in
    X0 = exp5_guess(grid).reshape(-1, 2).T

    def solve() -> tuple[tuple[float], None]:
        return (float(solver(X0, np.zeros(N))),), None

    return solve
