"""Benchmark: the structural solver against the direct method on paper A's optimal-control problems.

Run ``python benchmarks/bench_optimal.py``. For each problem both methods are timed in the same
run and their errors measured against a reference:

* time-optimal, linear model: the closed form of Sec. 3.1 (servo_cli.papers.gorczyca.phase_plane);
* time-optimal, nonlinear model: the phase-plane quadrature (servo_cli.papers.gorczyca.phase_plane);
* quadratic index, linear model: the saturated LQ control integrated as an initial-value
  problem (on the linear model it is the bounded optimum, see tests/test_optimal.py);
* quadratic index, nonlinear model: the structural solver itself with the infinite integral split
  at 60 s instead of 30 s (no independent reference exists: this measures the split, not the
  collocation error, which the linear-model row shows at the same tolerance; the direct method's
  convergence with the number of intervals points to the same limit).
"""

from __future__ import annotations

import os

# Time single-threaded: on a shared 2-core machine multithreaded BLAS inside SLSQP oversubscribes
# the cores and the direct method's times become noise.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402

import numpy as np  # noqa: E402

from servo_cli.papers.gorczyca.mse import (  # noqa: E402
    QuadraticIndex,
    direct_quadratic,
    direct_time_optimal,
    lq_gain,
    simulate_lq,
    solve_quadratic,
    solve_time_optimal,
)
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A, linear_coefficients  # noqa: E402
from servo_cli.papers.gorczyca.phase_plane import linear_time_optimal, nonlinear_time_optimal  # noqa: E402
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo  # noqa: E402

P = {k: v.value for k, v in PAPER_A.items()}
X1F = P["x1f"]


def timed(f, *args, **kwargs):
    start = time.perf_counter()
    out = f(*args, **kwargs)
    return out, time.perf_counter() - start


def quadratic_grid(n_early: int, n_late: int) -> np.ndarray:
    """Direct-method grid on [0, 30] s: uniform to 5 s, geometric beyond."""
    return np.unique(
        np.concatenate((np.linspace(0.0, 5.0, n_early + 1), np.geomspace(5.0, 30.0, n_late + 1)))
    )


def main() -> None:
    a, b = linear_coefficients(P["Ts"], P["n"], P["Ks"], P["vmax"])
    lin = LinearServo(a=a, b=b)
    nl = NonlinearServo(c=P["c"], alpha=P["alpha"], a_minus=A_MINUS, a_plus=A_PLUS)
    index = QuadraticIndex(X1F, q1=P["q1"], q2=P["q2"], R=P["R"])  # Eq. (10), Sec. 3.5, paper A
    K, _ = lq_gain(a, b, index)
    rows = []

    def accel(x2: float, u: float) -> float:
        return float(nl.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    refs = {
        "time-optimal, linear": linear_time_optimal(a, b, X1F).T,
        "time-optimal, nonlinear": nonlinear_time_optimal(accel, X1F).T,
    }
    for name, model in (("time-optimal, linear", lin), ("time-optimal, nonlinear", nl)):
        s, ts = timed(solve_time_optimal, model, X1F)
        rows.append((name, "structural", ts, abs(s.T - refs[name]), "T [s]"))
        for N in (40, 80):
            d, td = timed(direct_time_optimal, model, X1F, N=N)
            rows.append((name, f"direct N={N}", td, abs(d.T - refs[name]), "T [s]"))

    lq = simulate_lq(lin, K, index, T=200.0)
    ref_lin = lq.S + lq.remainder
    s, ts = timed(solve_quadratic, lin, index)
    rows.append(("quadratic, linear", "structural", ts, abs(s.S_total - ref_lin), "S"))
    for n1, n2 in ((50, 10), (100, 20)):
        d, td = timed(direct_quadratic, lin, index, quadratic_grid(n1, n2))
        rows.append(("quadratic, linear", f"direct N={n1 + n2}", td, abs(d.S - ref_lin), "S"))

    ref = solve_quadratic(nl, index, T=60.0).S_total
    s, ts = timed(solve_quadratic, nl, index)
    rows.append(("quadratic, nonlinear", "structural", ts, abs(s.S_total - ref), "S"))
    for n1, n2 in ((50, 10), (100, 20)):
        d, td = timed(direct_quadratic, nl, index, quadratic_grid(n1, n2))
        rows.append(("quadratic, nonlinear", f"direct N={n1 + n2}", td, abs(d.S - ref), "S"))

    print(
        f"{'problem':<26}{'method':<14}{'time [s]':>10}{'error':>12}  "
        f"{'time / structural':>18}{'error / structural':>20}"
    )
    base = {}
    for problem, method, t, err, unit in rows:
        if method == "structural":
            base[problem] = (t, err)
        t0, e0 = base[problem]
        err_ratio = err / e0 if e0 > 0 else float("inf")
        print(
            f"{problem:<26}{method:<14}{t:>10.3f}{err:>12.2e}  {t / t0:>18.2f}"
            f"{err_ratio:>20.3g}   ({unit})"
        )
    print("\nDirect method at the structural solver's accuracy, extrapolated from its two grids")
    print("(error ~ N^-p, time ~ N^q fitted to the two rows):")
    for problem, (t0, e0) in base.items():
        (_, m1, t1, e1, _), (_, m2, t2, e2, _) = [r for r in rows if r[0] == problem][1:]
        n1, n2 = int(m1.split("=")[1]), int(m2.split("=")[1])
        p = np.log(e1 / e2) / np.log(n2 / n1)
        q = np.log(t2 / t1) / np.log(n2 / n1)
        n_star = n2 * (e2 / max(e0, 1e-16)) ** (1.0 / p)
        t_star = t2 * (n_star / n2) ** q
        print(
            f"{problem:<26}p = {p:.2f}, q = {q:.2f}: N = {n_star:.2e}, time = {t_star:.2e} s "
            f"({t_star / t0:.1e} x structural)"
        )


if __name__ == "__main__":
    main()
