"""Benchmark: the structural solvers against CasADi/IPOPT on paper A's two optimal-control problems.

The same problems, built independently in CasADi (``pip install -e '.[bench]'``):

* exp2, nonlinear time-optimal (Eqs. 15-16, corrected Table 1): min T subject to the model,
  |u| <= 1, rest to rest at x1f; direct multiple shooting with one RK4 step per interval on a
  uniform mesh of N = 400 intervals of length T / N. Reference: the phase-plane quadrature.
* exp5, quadratic index (Eq. 10) on the nonlinear model, |u| <= 1, from rest to x1f over 60 s
  (the tail beyond is below 1e-8): trapezoidal collocation (implicit: the smoothed friction is
  stiff near rest), N = 800 intervals graded as the project's direct method (600 uniform to
  5 s, 200 geometric to 60 s). Reference: the structural solver with the split at 60 s.

Prints for each problem the wall time (median of ``REPEATS`` solves) and error of both methods
and their ratios (the targets of issue 11: structural at most 1/10 of CasADi's time on exp2, 1/3
on exp5), or says that CasADi is absent.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from servo_cli.papers.gorczyca.mse import QuadraticIndex, solve_quadratic, solve_time_optimal  # noqa: E402
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A  # noqa: E402
from servo_cli.papers.gorczyca.phase_plane import nonlinear_time_optimal  # noqa: E402
from servo_cli.papers.gorczyca.plants import NonlinearServo  # noqa: E402

P = {k: v.value for k, v in PAPER_A.items()}
X1F = P["x1f"]


def casadi_model(ca, model: NonlinearServo):
    """dx/dt of Eqs. (15)-(16) as a CasADi function of (x, u)."""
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
    smooth = (2.0 / np.pi) * g * ca.fabs(ca.atan(model.alpha * x2))
    return ca.Function("f", [x, u], [ca.vertcat(x2, model.c * (u - smooth))])


def rk4(f, x, u, h):
    k1 = f(x, u)
    k2 = f(x + h / 2 * k1, u)
    k3 = f(x + h / 2 * k2, u)
    k4 = f(x + h * k3, u)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def casadi_time_optimal(ca, model: NonlinearServo, N: int) -> float:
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
    opti.set_initial(T, 2.3)
    opti.set_initial(X[0, :], np.linspace(0, X1F, N + 1))
    opti.set_initial(U, np.where(np.arange(N) < 0.7 * N, 1.0, -1.0))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_iter": 3000})
    return float(opti.solve().value(T))


def casadi_quadratic(ca, model: NonlinearServo, index: QuadraticIndex, grid: np.ndarray) -> float:
    f = casadi_model(ca, model)
    N = len(grid) - 1
    h = np.diff(grid)
    opti = ca.Opti()
    X = opti.variable(2, N + 1)
    U = opti.variable(1, N)
    cost = 0
    for k in range(N):
        # implicit trapezoid (A-stable): near rest the smoothed friction makes the model stiff
        # (alpha = 1000: about 190 1/s), which explicit RK4 on the long late intervals is not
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
    tau = 0.8  # a smooth rest-to-target guess (a constant x1 = x1f is infeasible at t = 0)
    opti.set_initial(X[0, :], X1F * (1 - np.exp(-grid / tau)))
    opti.set_initial(X[1, :], X1F / tau * np.exp(-grid / tau))
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_iter": 3000})
    return float(opti.solve().value(cost))


REPEATS = 3  # each time is the median of this many solves (this VM's timings vary by 30 %)


def timed(f, *args, **kwargs):
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        out = f(*args, **kwargs)
        times.append(time.perf_counter() - start)
    return out, sorted(times)[REPEATS // 2]


def main() -> None:
    try:
        import casadi as ca
    except ImportError:
        print("CasADi is not installed (pip install -e '.[bench]'): nothing to compare against")
        return
    model = NonlinearServo(c=P["c"], alpha=P["alpha"], a_minus=A_MINUS, a_plus=A_PLUS)

    def accel(x2: float, u: float) -> float:
        return float(model.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    T_ref = nonlinear_time_optimal(accel, X1F).T
    s, t_s = timed(solve_time_optimal, model, X1F)
    T_ca, t_ca = timed(casadi_time_optimal, ca, model, 400)
    print(f"exp2, nonlinear time-optimal (reference: quadrature, T = {T_ref:.10f} s)")
    print(f"  structural: {t_s:8.3f} s, |T error| = {abs(s.T - T_ref):.2e}")
    print(f"  CasADi/IPOPT, N = 400: {t_ca:8.3f} s, |T error| = {abs(T_ca - T_ref):.2e}")
    err_s, err_ca = abs(s.T - T_ref), abs(T_ca - T_ref)
    print(f"  time structural / CasADi = {t_s / t_ca:.2f} (target <= 0.1); "
          f"error CasADi / structural = {err_ca / max(err_s, 1e-16):.1e}")  # fmt: skip

    index = QuadraticIndex(X1F, q1=P["q1"], q2=P["q2"], R=P["R"])
    S_ref = solve_quadratic(model, index, T=60.0).S_total
    q, t_q = timed(solve_quadratic, model, index)
    grid = np.unique(np.concatenate((np.linspace(0.0, 5.0, 601), np.geomspace(5.0, 60.0, 201))))
    try:
        S_ca, t_qca = timed(casadi_quadratic, ca, model, index, grid)
    except RuntimeError as exc:  # IPOPT's failure is a measured result too
        print(f"exp5: CasADi/IPOPT did not converge ({str(exc).splitlines()[-1][:80]})")
        return
    err_q, err_qca = abs(q.S_total - S_ref), abs(S_ca - S_ref)
    print(f"exp5, quadratic index, nonlinear model (reference: split at 60 s, S = {S_ref:.6f})")
    print(f"  structural (split at 30 s): {t_q:8.3f} s, |S error| = {err_q:.2e}")
    print(f"  CasADi/IPOPT, N = {len(grid) - 1}: {t_qca:8.3f} s, |S error| = {err_qca:.2e}")
    print(f"  time structural / CasADi = {t_q / t_qca:.2f} (target <= 1/3); "
          f"error CasADi / structural = {err_qca / max(err_q, 1e-16):.1e}")  # fmt: skip


if __name__ == "__main__":
    main()
