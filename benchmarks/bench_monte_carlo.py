"""Benchmark: exp9-type paired Monte Carlo claims, before and after the compiled rig.

exp9 runs the minimum-variance and pole-placement self-tuners on paper B's third-order motor
over N paired seeds per condition (angle noise, load torque; each with the 4 s and the 1.5 s
pulse): 8 runs of N replicates and 4 noise-free runs, 12 s each at 60 RK4 substeps per 10 ms
sample. This benchmark times ``servo_cli.run("exp9")`` with N = 20 (the spec before issue 20)
and N = 200 (the committed spec), after a warm-up run that loads numba's cache, each in a
process of its own:

* **after**: this checkout;
* **before**: the code of ``BASELINE`` (the last commit before the compiled rig), checked out
  into a temporary git worktree and run the same way in the same run of this benchmark.

Each is timed ``REPEATS`` times, the three in turn (so that a load on the machine falls on all
of them alike), and the shortest time counts (the others include waits for the CPU).
It prints the wall time and the paired replicates per second of each, and the ratios: the
target of issue 20 is 200 replicates in no more wall time than 20 took before (a ratio of the
throughputs of at least 10). Without git or the baseline commit (an installed copy) only the
"after" rows are printed.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BASELINE = "4e73f9e"
REPEATS = 3
RUNS = [
    f"{law}_{cond}{fast}"
    for law in ("mv", "pp")
    for cond in ("noise", "load")
    for fast in ("", "_fast")
]

_TIMED = """
import json, sys, time
import servo_cli
n = int(sys.argv[1])
runs = sys.argv[2].split(",")
servo_cli.run("exp8")  # imports, numba's cache
start = time.perf_counter()
servo_cli.run("exp9", overrides=[f"runs.{r}.replicates={n}" for r in runs])
print(json.dumps({"n": n, "wall": time.perf_counter() - start}))
"""


def timed(tree: Path, n: int) -> float:
    """Wall time [s] of exp9 with ``n`` replicates per disturbed run, code of ``tree``."""
    proc = subprocess.run(
        [sys.executable, "-c", _TIMED, str(n), ",".join(RUNS)],
        cwd=tree,
        env={**os.environ, "PYTHONPATH": str(tree)},
        capture_output=True,
        text=True,
        check=True,
    )
    return float(json.loads(proc.stdout.strip().splitlines()[-1])["wall"])


def baseline_tree(tmp: Path) -> Path | None:
    """Check ``BASELINE`` out into ``tmp`` (a detached worktree); None if that is impossible."""
    tree = tmp / "baseline"
    proc = subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(tree), BASELINE],
        capture_output=True,
        text=True,
        check=False,
    )
    return tree if proc.returncode == 0 else None


def main() -> None:
    """Print the table and the ratios."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="servo-bench-mc-") as tmp:
        before = baseline_tree(Path(tmp))
        try:
            if before is None:
                print(f"no git worktree of {BASELINE} (an installed copy?): after only")
            cases = [("before", before, 20)] if before is not None else []
            cases += [("after", ROOT, 20), ("after", ROOT, 200)]
            walls = [[timed(tree, n) for _, tree, n in cases] for _ in range(REPEATS)]
            rows = [(code, n, min(w[i] for w in walls)) for i, (code, _, n) in enumerate(cases)]
        finally:
            if before is not None:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(before)],
                    capture_output=True,
                    check=False,
                )
    print(f"{'code':8s} {'replicates':>10s} {'wall [s]':>9s} {'paired replicates/s':>20s}")
    for code, n, wall in rows:
        print(f"{code:8s} {n:10d} {wall:9.2f} {n / wall:20.2f}")
    after = {n: wall for code, n, wall in rows if code == "after"}
    print(f"after, 200 against 20 replicates: {after[200] / after[20]:.2f} x the wall time")
    if rows[0][0] == "before":
        wall20 = rows[0][2]
        print(
            f"200 replicates after / 20 before: {after[200] / wall20:.2f} x the wall time "
            "(target <= 1)"
        )
        print(
            f"throughput after (200) / before (20): {(200 / after[200]) / (20 / wall20):.1f} "
            "(target >= 10)"
        )


if __name__ == "__main__":
    main()
