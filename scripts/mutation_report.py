"""Print the kill rate of the last ``mutmut run`` (make test-mutation) and list the survivors.

mutmut keeps each mutant's exit code in ``mutants/**/*.py.meta``: 0 the tests passed (the mutant
survived), 33 no test reaches it (it survives too), 34 skipped, -24 (SIGXCPU) the tests ran out
of mutmut's CPU-time limit (counted as killed, as mutmut counts a timeout, and listed by name),
another negative code the child was ended by that signal from outside (not counted: not run,
listed by name), anything else a test failed (it was killed).
``tests/mutation_equivalents.toml`` names the mutants that change nothing a test could observe,
each with the reason; they are left out of the rate. Exit 1 below ``TARGET`` or while mutants
are still to run.
"""

from __future__ import annotations

import json
import sys
import tomllib
from pathlib import Path

TARGET = 0.95
_TIMEOUT = (-24, 152)  # SIGXCPU, as the child's signal or as a shell's 128 + 24
ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    """Print the counts, the rate and the survivors; return the exit code."""
    codes: dict[str, int | None] = {}
    for meta in sorted((ROOT / "mutants").rglob("*.py.meta")):
        codes |= json.loads(meta.read_text()).get("exit_code_by_key", {})
    if not codes:
        print("no mutmut results under mutants/: run `make test-mutation`")
        return 1
    path = ROOT / "tests" / "mutation_equivalents.toml"
    equivalent = tomllib.loads(path.read_text()) if path.is_file() else {}
    pending = [k for k, v in codes.items() if v is None]
    skipped = [k for k, v in codes.items() if v == 34]
    timed_out = sorted(k for k, v in codes.items() if v in _TIMEOUT and k not in equivalent)
    ended = sorted(k for k, v in codes.items() if v is not None and v < 0 and v not in _TIMEOUT)
    counted = {
        k: v
        for k, v in codes.items()
        if v not in (None, 34) and k not in equivalent and k not in ended
    }
    survivors = sorted(k for k, v in counted.items() if v in (0, 33))
    killed = len(counted) - len(survivors)
    rate = killed / len(counted) if counted else 0.0
    modules: dict[str, list[int]] = {}
    for k, v in counted.items():
        module = k.rsplit(".", 1)[0]
        tally = modules.setdefault(module, [0, 0])
        tally[0] += v not in (0, 33)
        tally[1] += 1
    for module, (k, n) in sorted(modules.items()):
        print(f"{module:45s} {k:5d} of {n:5d} killed ({100 * k / n:5.1f} %)")
    print(
        f"{len(codes)} mutants: {killed} killed, {len(survivors)} survived, "
        f"{len([k for k in codes if k in equivalent])} equivalent (named in {path.name}), "
        f"{len(skipped)} skipped, {len(ended)} ended by a signal, "
        f"{len(pending)} not run yet"
    )
    print(
        f"kill rate of the non-equivalent mutants: {100 * rate:.1f} % (target {100 * TARGET:g} %)"
    )
    for name in survivors:
        print(f"  survived: {name}   (mutmut show {name})")
    for name in timed_out:
        print(f"  timed out (counted as killed): {name}")
    for name in ended:
        print(f"  ended by a signal (not counted): {name}")
    return 0 if rate >= TARGET and not pending else 1


if __name__ == "__main__":
    sys.exit(main())
