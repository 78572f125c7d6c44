"""Benchmark: batched rig simulation against the tools a user would pick, same runs, one process.

* the batch: all runs advance together with RK4, 10 steps per 0.01 s sample
(servo_cli.sim.simulate);
* the peer: python-control's ``input_output_response`` on the same nonlinear plant, called once
  per sample with the control held (a sampled loop written the way its documentation suggests),
  skipped with a message when python-control is absent (``pip install -e '.[bench]'``);
* the reference: scipy's LSODA at rtol 1e-11 per sample, for the accuracy of both.

Prints plant-samples per second of each, the ratios, and the largest final-state differences.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from servo_cli.papers.gorczyca.controllers import OpenLoopBangBang
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A
from servo_cli.papers.gorczyca.plants import NonlinearServo
from servo_cli.sim.effects import Rig
from servo_cli.sim.simulate import simulate

TS, T_FINAL = 0.01, 3.0
N_BATCH, N_LOOP = 2000, 4


K_MID = 200  # the sample at t = 2.0 s, before the braking motor reaches the steep low-speed g


REPEATS = 3  # the batch's time is the best of this many (timeit's rule: the others are noise)


def batch(model: NonlinearServo, t1s: np.ndarray) -> tuple[float, np.ndarray]:
    """Wall time, and the states at t = 2.0 s and at the end, shape (runs, 2, 2)."""
    best = np.inf
    for _ in range(REPEATS):
        rngs = [np.random.default_rng(i) for i in range(len(t1s))]
        start = time.perf_counter()
        tr = simulate(model, OpenLoopBangBang(t1s, 2.27), Rig(), np.zeros(2), TS, T_FINAL, rngs)
        best = min(best, time.perf_counter() - start)
    return best, tr.x[:, [K_MID, -1]]


def _u(t: float, t1: float) -> float:
    return 1.0 if t < t1 else (-1.0 if t < 2.27 else 0.0)


def loop(model: NonlinearServo, t1s: np.ndarray) -> tuple[float, np.ndarray]:
    """The reference: LSODA per sample at rtol 1e-11, the control held over the sample."""
    start = time.perf_counter()
    finals = []
    for t1 in t1s:
        x, kept = np.zeros(2), []
        for k in range(round(T_FINAL / TS)):
            if k == K_MID:
                kept.append(x)
            u = np.array([_u(k * TS + 1e-9, t1)])
            sol = solve_ivp(
                lambda _, z, u=u: model.rhs(z[None, :], u)[0],
                (0, TS),
                x,
                method="LSODA",
                rtol=1e-11,
                atol=1e-13,
            )
            x = sol.y[:, -1]
        finals.append([*kept, x])
    return time.perf_counter() - start, np.array(finals)


def python_control(model: NonlinearServo, t1s: np.ndarray) -> tuple[float, np.ndarray] | None:
    """The peer: python-control's input_output_response, one call per sample (ZOH)."""
    try:
        import control as ct
    except ImportError:
        return None
    plant = ct.nlsys(
        lambda t, x, u, params: model.rhs(x[None, :], np.atleast_1d(u))[0],
        None,
        inputs=1,
        states=2,
        name="servo",
    )
    start = time.perf_counter()
    finals = []
    for t1 in t1s:
        x = np.zeros(2)
        for k in range(round(T_FINAL / TS)):
            u = _u(k * TS + 1e-9, t1)
            tol = {"rtol": 1e-8, "atol": 1e-10}
            resp = ct.input_output_response(plant, [0.0, TS], [u, u], X0=x, solve_ivp_kwargs=tol)
            x = resp.states[:, -1]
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
    print(
        f"batched RK4 ({N_BATCH} runs x {samples} samples): {rate_batch:,.0f} plant-samples/s"
        f"  (target >= 1,000,000)"
    )
    print(f"LSODA reference per run ({N_LOOP} runs): {rate_loop:,.0f} plant-samples/s")
    print(f"ratio batched / LSODA loop: {rate_batch / rate_loop:.1f}x")
    for n in (500, 8000):  # numpy's per-call overhead is amortised over the batch
        t_n, _ = batch(model, np.linspace(1.55, 1.70, n))
        print(f"  batched RK4, {n} runs: {n * samples / t_n:,.0f} plant-samples/s")
    diff = np.abs(x_batch[pick] - x_loop).max(axis=(0, 2))
    print(
        f"batched RK4 against LSODA, largest state difference: {diff[0]:.2e} at t = 2.0 s "
        f"(target <= 4e-7), {diff[1]:.2e} at t = 3.0 s (RK4's 1 ms steps on the steep "
        "low-speed friction of the braked motor)"
    )
    peer = python_control(model, t1s[pick])
    if peer is None:
        print("python-control: not installed (pip install -e '.[bench]'): peer skipped")
        return
    t_peer, x_peer = peer
    rate_peer = N_LOOP * samples / t_peer
    print(
        f"python-control input_output_response per run ({N_LOOP} runs): "
        f"{rate_peer:,.0f} plant-samples/s"
    )
    print(f"ratio batched / python-control: {rate_batch / rate_peer:.1f}x")
    print(
        f"python-control against LSODA, largest state difference: "
        f"{np.abs(x_peer - x_loop[:, -1]).max():.2e} at t = 3.0 s"
    )


if __name__ == "__main__":
    main()
