"""Benchmark: batched rig simulation against a per-run solve_ivp loop (same run, same machine).

The baseline integrates each run sample by sample with scipy's solve_ivp, the way
python-control's input_output_response does; the batch advances all runs together with RK4.
Prints plant-samples per second for both and their ratio, and the largest state difference.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from servo_cli.controllers import OpenLoopBangBang
from servo_cli.effects import Rig
from servo_cli.params import A_MINUS, A_PLUS, PAPER_A
from servo_cli.plants import NonlinearServo
from servo_cli.simulate import simulate

TS, T_FINAL = 0.01, 3.0
N_BATCH, N_LOOP = 2000, 4


def batch(model: NonlinearServo, t1s: np.ndarray) -> tuple[float, np.ndarray]:
    rngs = [np.random.default_rng(i) for i in range(len(t1s))]
    start = time.perf_counter()
    tr = simulate(model, OpenLoopBangBang(t1s, 2.27), Rig(), np.zeros(2), TS, T_FINAL, rngs)
    return time.perf_counter() - start, tr.x[:, -1]


def loop(model: NonlinearServo, t1s: np.ndarray) -> tuple[float, np.ndarray]:
    start = time.perf_counter()
    finals = []
    for t1 in t1s:
        x = np.zeros(2)
        for k in range(round(T_FINAL / TS)):
            t = k * TS + 1e-9
            u = np.array([1.0 if t < t1 else (-1.0 if t < 2.27 else 0.0)])
            sol = solve_ivp(lambda _, z, u=u: model.rhs(z[None, :], u)[0], (0, TS), x,
                            rtol=1e-8, atol=1e-10)  # fmt: skip
            x = sol.y[:, -1]
        finals.append(x)
    return time.perf_counter() - start, np.array(finals)


def main() -> None:
    p = {k: v.value for k, v in PAPER_A.items()}
    model = NonlinearServo(c=p["c"], alpha=p["alpha"], a_minus=A_MINUS, a_plus=A_PLUS)
    samples = round(T_FINAL / TS)
    t1s = np.linspace(1.55, 1.70, N_BATCH)
    t_batch, x_batch = batch(model, t1s)
    pick = np.linspace(0, N_BATCH - 1, N_LOOP).astype(int)
    t_loop, x_loop = loop(model, t1s[pick])
    rate_batch = N_BATCH * samples / t_batch
    rate_loop = N_LOOP * samples / t_loop
    print(f"batched RK4 ({N_BATCH} runs x {samples} samples): {rate_batch:,.0f} plant-samples/s")
    print(f"per-run solve_ivp loop ({N_LOOP} runs): {rate_loop:,.0f} plant-samples/s")
    print(f"ratio batched / loop: {rate_batch / rate_loop:.1f}x  (target: >= 50x, >= 1e6/s)")
    print(f"largest final-state difference: {np.abs(x_batch[pick] - x_loop).max():.2e}")


if __name__ == "__main__":
    main()
