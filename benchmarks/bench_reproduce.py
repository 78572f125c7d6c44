"""Benchmark: wall time of `make reproduce` (every experiment, forced) against one experiment.

Runs, into temporary folders: `servo run --all --force --workers 2` (what `make reproduce` runs
before its report; target under 25 s on an idle 2-core machine, issue 11), every experiment in
its own process one after the other (target under 60 s, issue 6), and as the baseline measured
in the same run `servo run exp1 --force`; prints each, the ratios, and the targets.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

SERVO = [sys.executable, "-m", "servo_cli"]


def timed(args: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run([*SERVO, *args], check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = timed(["run", "exp1", "--force", "--out", str(Path(tmp) / "exp1")])
        both = timed(
            ["run", "--all", "--force", "--workers", "2", "--results", str(Path(tmp) / "all")]
        )
        experiments = sorted(p.stem for p in Path("experiments").glob("*.toml"))
        start = time.perf_counter()
        for exp in experiments:
            subprocess.run(
                [*SERVO, "run", exp, "--force", "--out", str(Path(tmp) / exp)],
                check=True,
                capture_output=True,
            )
        total = time.perf_counter() - start
    print(f"servo run --all --workers 2: {both:6.1f} s (target < 25 s)")
    print(
        f"all {len(experiments)} experiments, one process each in turn: {total:6.1f} s "
        "(target < 60 s)"
    )
    print(f"baseline, exp1 alone:  {base:6.1f} s")
    print(
        f"ratio --all --workers 2 / exp1: {both / base:.1f}x; in turn / exp1: {total / base:.1f}x"
    )


if __name__ == "__main__":
    main()
