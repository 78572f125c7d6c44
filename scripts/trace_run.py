"""Trace the modules ``servo run EXP`` passes through: the edges of its call graph between servo's
modules, and every registry lookup after the spec has been resolved (issue 28).

Usage: python scripts/trace_run.py [EXP] [--max-hops N]

A hop is a distinct (caller module -> callee module) pair of servo_cli modules, counted over the
whole run (loading, resolving, simulating, measuring, analysing, comparing, writing into a
temporary folder); a call inside one module is no hop, and the same pair counts once however
often it is taken. Lookups are calls into ``servo_cli.kinds.registry`` made after the first call
of ``servo_cli.sim.resolve.resolve`` has returned. Prints the hops and the lookups, and exits
1 if there are more hops than --max-hops or any lookup after resolution.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from datetime import UTC, datetime
from pathlib import Path
from types import FrameType

REGISTRY = "servo_cli.kinds.registry"
RESOLVE = ("servo_cli.sim.resolve", "resolve")


def _module(frame: FrameType | None) -> str | None:
    while frame is not None:
        name = frame.f_globals.get("__name__", "")
        if name.startswith("servo_cli"):
            return name
        frame = frame.f_back
    return None


def trace(exp_id: str) -> tuple[set[tuple[str, str]], list[str]]:
    """Run ``exp_id`` into a temporary folder; return its hops and the late registry lookups."""
    from servo_cli.record import outputs, runner
    from servo_cli.spec.loading import load, spec_path

    hops: set[tuple[str, str]] = set()
    late: list[str] = []
    resolved = [False]

    def profile(frame: FrameType, event: str, arg: object) -> None:
        if event not in ("call", "return"):
            return
        callee = frame.f_globals.get("__name__", "")
        if not callee.startswith("servo_cli"):
            return
        if event == "return":
            if (callee, frame.f_code.co_name) == RESOLVE:
                resolved[0] = True
            return
        caller = _module(frame.f_back)
        if caller is not None and caller != callee:
            hops.add((caller, callee))
        if resolved[0] and callee == REGISTRY and caller != REGISTRY:
            late.append(f"{caller} -> {REGISTRY}.{frame.f_code.co_name}")

    spec = load(spec_path(exp_id))
    with tempfile.TemporaryDirectory() as tmp:
        sys.setprofile(profile)
        try:
            result = runner.run(spec)
            outputs.write(result, Path(tmp) / exp_id, datetime.now(UTC), figures=False)
        finally:
            sys.setprofile(None)
    return hops, late


def main() -> int:
    """Print the trace of one experiment and judge it against the limits."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("exp", nargs="?", default="exp8")
    parser.add_argument("--max-hops", type=int, default=20)
    args = parser.parse_args()
    hops, late = trace(args.exp)
    modules = {m for hop in hops for m in hop}
    for caller, callee in sorted(hops):
        print(f"  {caller} -> {callee}")
    print(f"{args.exp}: {len(hops)} hops between {len(modules)} modules (limit {args.max_hops})")
    print(f"registry lookups after resolution: {len(late)}")
    for line in sorted(set(late)):
        print(f"  {line} ({late.count(line)}x)")
    return 0 if len(hops) <= args.max_hops and not late else 1


if __name__ == "__main__":
    sys.exit(main())
