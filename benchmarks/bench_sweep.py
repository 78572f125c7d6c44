"""Benchmark: sweep throughput in-process against a 2-worker Dask LocalCluster (same run).

The same plan (exp3 with its dead zone swept, several seeds) runs once in-process and once on a
LocalCluster of two single-threaded worker processes; the cluster's time includes its start-up.
"""

from __future__ import annotations

import time

from servo_cli.record.sweeps import iter_batches, make_plan
from servo_cli.spec.loading import read, spec_path

GRID, SEEDS, BATCH = "rig.dead_zone=0:0.05:16", 8, 16


def timed(plan, **kw) -> float:
    start = time.perf_counter()
    for _ in iter_batches(plan, list(range(plan.n_batches)), **kw):
        pass
    return time.perf_counter() - start


def main() -> None:
    path = spec_path("exp3")
    plan = make_plan(read(path), str(path), [], [GRID], SEEDS, BATCH)
    n_runs = len(plan.points) * len(plan.spec_of((0.0,)).runs)
    t_local = timed(plan)
    t_cluster = timed(plan, workers=2)
    print(
        f"sweep: {len(plan.points)} points x 6 runs = {n_runs} simulations, "
        f"{plan.n_batches} batches of {BATCH} points"
    )
    print(f"in-process:            {t_local:6.2f} s  ({n_runs / t_local:7.1f} runs/s)")
    print(f"LocalCluster, 2 procs: {t_cluster:6.2f} s  ({n_runs / t_cluster:7.1f} runs/s)")
    print(f"ratio cluster / in-process throughput: {t_local / t_cluster:.2f}x (2 cores)")


if __name__ == "__main__":
    main()
