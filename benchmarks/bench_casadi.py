"""Benchmark: the structural solvers against CasADi/IPOPT on paper A's two optimal-control problems.

The formulations, what each solves and how, are in ``casadi_forms.py``.

Each CasADi formulation is timed twice: its build (the model, the symbolic construction and the
creation of the solver, expansion included; once) and its solve (the solver call only; median of
``REPEATS`` calls from the same guess), each in CPU seconds (``time.process_time``) and wall
seconds. The structural solvers build nothing symbolic; their "build" column is their first
call, which loads (or, after an edit of the package, compiles) their numba kernels, and their
solve is the median of the ``REPEATS`` calls after it, everything a call does included. The
ratios are structural solve / CasADi solve, so neither side's build is in a ratio.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
from casadi_forms import (  # noqa: E402  (benchmarks/, beside this script)
    exp2_opti,
    exp2_plain,
    exp2_structured,
    exp5_opti,
    exp5_plain,
    exp5_structured,
    model_deviation,
)

from servo_cli.papers.gorczyca.mse import QuadraticIndex, solve_quadratic, solve_time_optimal  # noqa: E402
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A  # noqa: E402
from servo_cli.papers.gorczyca.phase_plane import nonlinear_time_optimal  # noqa: E402
from servo_cli.papers.gorczyca.plants import NonlinearServo  # noqa: E402

P = {k: v.value for k, v in PAPER_A.items()}
X1F = P["x1f"]
REPEATS = 5  # each solve time is the median of this many calls (this VM's timings vary by 30 %)


def clock() -> np.ndarray:
    """Return (CPU, wall) seconds."""
    return np.array([time.process_time(), time.perf_counter()])


def timed(f: Callable, *args, repeats: int = 1):
    """Return f(*args) (the last call's) and the median (CPU, wall) seconds of ``repeats`` calls."""
    times = []
    for _ in range(repeats):
        start = clock()
        out = f(*args)
        times.append(clock() - start)
    return out, np.median(times, axis=0)


Row = tuple[str, np.ndarray | None, np.ndarray, int | None, tuple[float, ...]]
"""A table row: method, build and solve (CPU, wall) seconds, IPOPT iterations, errors."""


def casadi_row(label: str, build: Callable, args: tuple, reference: tuple[float, ...]) -> Row | str:
    """Build and solve one CasADi formulation; its row, or why IPOPT failed (a result too)."""
    try:
        solve, t_build = timed(build, *args)
        (values, iterations), t_solve = timed(solve, repeats=REPEATS)
    except RuntimeError as exc:
        return f"{label}: IPOPT failed ({str(exc).splitlines()[-1][:80]})"
    errors = tuple(abs(v - r) for v, r in zip(values, reference, strict=True))
    return label, t_build, t_solve, iterations, errors


def print_table(title: str, error_names: tuple[str, ...], rows: list[Row | str]) -> None:
    """Print the rows, the first the structural solver's; times as CPU/wall seconds."""
    print(title)
    errors = "".join(f"{name:>14}" for name in error_names)
    print(
        f"  {'method':<34}{'build [s]':>12}{'solve [s]':>14}{'iter':>6}{errors}"
        f"{'structural/solve':>19}"
    )
    base = rows[0][2]
    for row in rows:
        if isinstance(row, str):
            print(f"  {row}")
            continue
        label, t_build, t_solve, iterations, errs = row
        build = "-" if t_build is None else f"{t_build[0]:.2f}/{t_build[1]:.2f}"
        ratio = base / t_solve
        print(
            f"  {label:<34}{build:>12}{t_solve[0]:>8.3f}/{t_solve[1]:.3f}"
            f"{'-' if iterations is None else iterations:>6}"
            + "".join(f"{e:>14.2e}" for e in errs)
            + f"{ratio[0]:>13.3f}/{ratio[1]:.3f}"
        )
    print(
        "  (times CPU/wall; build once (the structural solver's: its first call), solve the "
        f"median of {REPEATS} calls; ratio = structural solve / solve)"
    )


def ratio_line(name: str, rows: list[Row | str], label: str, target: float) -> str:
    """One headline ratio: structural time over the solve time of the row ``label``."""
    row = next((r for r in rows if not isinstance(r, str) and r[0] == label), None)
    if row is None:
        return f"{name}: {label} failed, no ratio"
    ratio = rows[0][2] / row[2]
    return (
        f"{name}: structural / {label} solve = {ratio[0]:.3f} CPU, {ratio[1]:.3f} wall "
        f"(target <= {target})"
    )


def main() -> None:
    try:
        import casadi as ca
    except ImportError:
        print("CasADi is not installed (pip install -e '.[bench]'): nothing to compare against")
        return
    model = NonlinearServo(c=P["c"], alpha=P["alpha"], a_minus=A_MINUS, a_plus=A_PLUS)
    ca.load_nlpsol("ipopt")  # the plugin's loading is no formulation's build
    print(
        f"CasADi {ca.__version__}; its model against the project's, max |dx2/dt difference| = "
        f"{model_deviation(ca, model):.1e} rad/s^2"
    )

    def accel(x2: float, u: float) -> float:
        return float(model.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    ref = nonlinear_time_optimal(accel, X1F)
    _, first = timed(solve_time_optimal, model, X1F)
    s, t_s = timed(solve_time_optimal, model, X1F, repeats=REPEATS)
    exp2: list[Row | str] = [
        (
            "structural (solve_time_optimal)",
            first,
            t_s,
            None,
            (abs(s.T - ref.T), abs(s.t1 - ref.t1)),
        )
    ]
    for label, build in (
        ("plain collocation, N = 400", exp2_plain),
        ("structured collocation, N = 400", exp2_structured),
        ("Opti, RK4 shooting, N = 400", exp2_opti),
    ):
        exp2.append(casadi_row(label, build, (ca, model, 400), (ref.T, ref.t1)))
    print_table(
        f"\nexp2, nonlinear time-optimal (reference: quadrature, T = {ref.T:.10f} s, "
        f"t1 = {ref.t1:.10f} s)",
        ("|T - T_ref|", "|t1 - t1_ref|"),
        exp2,
    )

    index = QuadraticIndex(X1F, q1=P["q1"], q2=P["q2"], R=P["R"])
    _, first = timed(solve_quadratic, model, index)
    q, t_q = timed(solve_quadratic, model, index, repeats=REPEATS)
    S_ref = solve_quadratic(model, index, T=60.0).S_total
    grid = np.unique(np.concatenate((np.linspace(0.0, 5.0, 601), np.geomspace(5.0, 60.0, 201))))
    exp5: list[Row | str] = [
        ("structural (solve_quadratic, 30 s)", first, t_q, None, (abs(q.S_total - S_ref),))
    ]
    for label, build in (
        ("plain collocation, N = 800", exp5_plain),
        ("structured collocation, N = 800", exp5_structured),
        ("Opti, trapezoid, N = 800", exp5_opti),
    ):
        exp5.append(casadi_row(label, build, (ca, model, index, grid), (S_ref,)))
    print_table(
        f"\nexp5, quadratic index, nonlinear model (reference: split at 60 s, S = {S_ref:.8f})",
        ("|S - S_ref|",),
        exp5,
    )
    print()
    print(ratio_line("exp2", exp2, "structured collocation, N = 400", 0.5))
    print(ratio_line("exp5", exp5, "plain collocation, N = 800", 0.2))


if __name__ == "__main__":
    main()
