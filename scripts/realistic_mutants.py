"""Plant each hand-made bug of ``tests/realistic_mutants.toml`` and run the fast tests on it.

Each mutant is an ``old``/``new`` pair of code snippets in one file, the kind of bug a tired
developer makes (a sign, a lost factor, a wrong signal, an off-by-one seed), not an operator
swap. The script makes a detached git worktree of HEAD per worker (``--jobs``, two by default),
replaces the one occurrence of ``old`` by ``new``, runs the fast tier there (``pytest -m "not
reproduction and not fuzz and not slow" -x``: the mutant's ``tests`` first, then the rest of the
tier), restores the file and records killed or survived with the time. The snippets are matched with
whitespace, a trailing comma before a closing bracket and ``# fmt: skip`` ignored, so a patch
survives ``ruff format``; a snippet that does not match exactly once stops the script before any
test runs. An entry with ``equivalent`` (its reason) is not run and not counted. Prints one line
per mutant and the kill rate; exit 1 below ``TARGET`` or when a snippet does not match.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

TARGET = 0.95
ROOT = Path(__file__).resolve().parents[1]
MUTANTS = ROOT / "tests" / "realistic_mutants.toml"
FAST = "not reproduction and not fuzz and not slow"
_SKIP = re.compile(r"#\s*fmt:\s*skip")
_WORD = re.compile(r"\w")
IGNORE = ("--ignore=tests/test_realistic_mutants.py",)
"""Left out of a mutant's run: it checks that each ``old`` snippet is in its file, which a planted
mutant removes. ``MUTANT_UNDER_TEST`` (as under mutmut) lifts the one other check that any edit
fails, that the committed manifests name the sources' hash."""


@dataclass(frozen=True)
class Mutant:
    """One hand-made bug: ``old`` replaced by ``new`` in ``file``."""

    id: str
    what: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...] = ()
    equivalent: str = ""


def normalise(text: str) -> tuple[str, list[int]]:
    """Return ``text`` without layout, and the index in ``text`` of each character kept.

    Dropped: ``# fmt: skip`` markers, whitespace (one space kept between two word characters)
    and a comma before a closing bracket (ruff's magic trailing comma).
    """
    text = _SKIP.sub(lambda m: " " * len(m.group()), text)
    out: list[str] = []
    where: list[int] = []
    i = 0
    while i < len(text):
        c = text[i]
        if c.isspace():
            j = i
            while j < len(text) and text[j].isspace():
                j += 1
            if out and j < len(text) and _WORD.match(out[-1]) and _WORD.match(text[j]):
                out.append(" ")
                where.append(i)
            i = j
            continue
        if c in ")]}" and out and out[-1] == ",":
            out.pop()
            where.pop()
        out.append(c)
        where.append(i)
        i += 1
    return "".join(out), where


def locate(source: str, old: str) -> list[tuple[int, int]]:
    """Return the spans of ``source`` that match ``old`` up to layout (``normalise``)."""
    flat, where = normalise(source)
    needle = normalise(old)[0]
    spans = []
    start = flat.find(needle)
    while needle and start >= 0:
        spans.append((where[start], where[start + len(needle) - 1] + 1))
        start = flat.find(needle, start + 1)
    return spans


def patched(source: str, mutant: Mutant) -> str:
    """Return ``source`` with the one match of ``mutant.old`` replaced by ``mutant.new``.

    The lines of ``new`` after its first take the indentation of the line the match starts on.
    """
    spans = locate(source, mutant.old)
    if len(spans) != 1:
        raise ValueError(
            f"{mutant.id}: the old snippet matches {len(spans)} times in {mutant.file} "
            "(it must match exactly once: update tests/realistic_mutants.toml)"
        )
    a, b = spans[0]
    line_start = source.rfind("\n", 0, a) + 1
    head = source[line_start:a]
    indent = head[: len(head) - len(head.lstrip(" \t"))]
    lines = textwrap.dedent(mutant.new).strip("\n").splitlines()
    new = "\n".join([lines[0].lstrip(), *(indent + line if line else line for line in lines[1:])])
    return source[:a] + new + source[b:]


def load(path: Path) -> list[Mutant]:
    """Read the mutants of ``path`` (``[[mutant]]`` tables)."""
    entries = tomllib.loads(path.read_text())["mutant"]
    mutants = [Mutant(**{**e, "tests": tuple(e.get("tests", ()))}) for e in entries]
    ids = [m.id for m in mutants]
    if len(set(ids)) != len(ids):
        raise ValueError("duplicate mutant ids in tests/realistic_mutants.toml")
    return mutants


def _env(tree: Path, cache: Path, name: str) -> dict[str, str]:
    return os.environ | {
        "PYTHONPATH": str(tree),
        "MPLBACKEND": "Agg",
        "NUMBA_CACHE_DIR": str(cache),
        "MUTANT_UNDER_TEST": name,
    }


def baseline(tree: Path, python: str) -> list[str]:
    """Run the whole fast tier on HEAD unmutated; return the tests that fail there.

    They are left out of every mutant's run (a test failing without a mutant kills nothing).
    """
    cache = Path(tempfile.mkdtemp(prefix="numba-", dir=tree.parent))
    args = [python, "-m", "pytest", "-q", "-rfE", "-p", "no:cacheprovider", "-m", FAST, *IGNORE]
    try:
        done = subprocess.run(
            args, cwd=tree, env=_env(tree, cache, "baseline"), capture_output=True, text=True
        )
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    if done.returncode not in (0, 1):
        raise RuntimeError(f"the fast tier does not run on HEAD: {done.stdout[-500:]}")
    return re.findall(r"^(?:FAILED|ERROR) (\S+)", done.stdout, re.MULTILINE)


def run_one(
    tree: Path, mutant: Mutant, python: str, broken: tuple[str, ...] = ()
) -> tuple[str, float, str]:
    """Apply ``mutant`` in the worktree ``tree``, run the fast tier, restore the file.

    ``broken`` are the tests that fail on HEAD (``baseline``), left out. Returns the outcome
    (``killed``, ``survived`` or ``error``), the seconds and the first failing test. numba's
    cache is named by the hash of the package's sources (``servo_cli.numerics.compiled``), so a
    mutant compiles its kernels afresh, into a temporary folder removed afterwards.
    """
    path = tree / mutant.file
    original, stat = path.read_bytes(), path.stat()
    path.write_text(patched(original.decode(), mutant))
    cache = Path(tempfile.mkdtemp(prefix="numba-", dir=tree.parent))
    first = [t for t in mutant.tests if (tree / t.partition("::")[0]).exists()]
    rest = [f"--deselect={t}" if "::" in t else f"--ignore={t}" for t in first]
    base = [python, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-m", FAST, *IGNORE]
    base += [f"--deselect={t}" for t in broken]
    start = time.monotonic()
    passed = 0
    try:
        for args in ([*base, *first], [*base, *rest]) if first else ([*base],):
            done = subprocess.run(
                args, cwd=tree, env=_env(tree, cache, mutant.id), capture_output=True, text=True
            )
            passed += sum(int(n) for n in re.findall(r"(\d+) passed", done.stdout[-300:]))
            if done.returncode != 0:
                break
    finally:
        path.write_bytes(original)
        os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))
        shutil.rmtree(cache, ignore_errors=True)
    seconds = time.monotonic() - start
    failed = re.search(r"^(?:FAILED|ERROR) (\S+)", done.stdout, re.MULTILINE)
    if done.returncode == 0:
        return "survived", seconds, f"({passed} tests passed)"
    if done.returncode in (1, 2) and failed:
        return "killed", seconds, failed.group(1)
    tail = " ".join(done.stdout.strip().splitlines()[-1:])
    return "error", seconds, f"(pytest exit {done.returncode}: {tail[:100]})"


def _worktree(base: Path) -> Path:
    tree = Path(tempfile.mkdtemp(prefix="mutant-", dir=base))
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree), "HEAD"], check=True
    )
    return tree


def _stop(signum: int, frame: object) -> None:
    """End on SIGTERM through the ``finally`` that removes the worktrees."""
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Run every mutant (or those named) and print the outcomes and the kill rate."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("ids", nargs="*", help="run only these mutants")
    parser.add_argument("--jobs", type=int, default=int(os.environ.get("MUTANT_JOBS", "2")))
    parser.add_argument("--check", action="store_true", help="only check the snippets match")
    parser.add_argument(
        "--broken",
        nargs="*",
        help="the tests that fail on HEAD, named: no baseline run of the fast tier first",
    )
    args = parser.parse_args(argv)
    mutants = load(MUTANTS)
    bad = []
    for m in mutants:
        try:
            patched((ROOT / m.file).read_text(), m)
        except (ValueError, OSError) as error:
            bad.append(str(error))
    if bad:
        print("realistic mutants: SNIPPETS NO LONGER MATCH (fix tests/realistic_mutants.toml):")
        print("\n".join(f"  {line}" for line in bad))
        return 1
    if args.check:
        print(f"realistic mutants: all {len(mutants)} snippets match exactly once")
        return 0
    chosen = [m for m in mutants if not args.ids or m.id in args.ids]
    to_run = [m for m in chosen if not m.equivalent]
    base = Path(tempfile.mkdtemp(prefix="servo-mutants-"))
    trees = [_worktree(base) for _ in range(max(1, min(args.jobs, len(to_run))))]
    free = list(trees)
    outcomes: dict[str, tuple[str, float, str]] = {}
    broken: tuple[str, ...] = ()

    def work(m: Mutant) -> None:
        tree = free.pop()
        try:
            outcomes[m.id] = run_one(tree, m, sys.executable, broken)
        finally:
            free.append(tree)
        state, seconds, test = outcomes[m.id]
        print(f"  {m.id}: {state} in {seconds:.0f} s {test}", flush=True)

    start = time.monotonic()
    signal.signal(signal.SIGTERM, _stop)
    try:
        broken = tuple(baseline(trees[0], sys.executable) if args.broken is None else args.broken)
        if broken:
            print(f"realistic mutants: {len(broken)} fast tests FAIL ON HEAD itself, left out:")
            print("\n".join(f"  {t}" for t in broken), flush=True)
        with ThreadPoolExecutor(len(trees)) as pool:
            list(pool.map(work, to_run))
    finally:
        for tree in trees:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=False
            )
        shutil.rmtree(base, ignore_errors=True)
    return report(chosen, outcomes, time.monotonic() - start)


def report(mutants: list[Mutant], outcomes: dict[str, tuple[str, float, str]], wall: float) -> int:
    """Print one line per mutant and the kill rate; return 1 below ``TARGET``."""
    print("realistic mutants (tests/realistic_mutants.toml), fast tier alone:")
    for m in mutants:
        if m.equivalent:
            print(f"  {m.id:24s} equivalent   {m.what} ({m.equivalent})")
            continue
        state, seconds, test = outcomes[m.id]
        by = {"killed": f"by {test}", "survived": f"SURVIVED {test}"}.get(state, f"NOT RUN {test}")
        print(f"  {m.id:24s} {state:9s} {seconds:5.0f} s  {m.what}; {by}")
    counted = [outcomes[m.id][0] for m in mutants if not m.equivalent]
    killed = counted.count("killed")
    rate = killed / len(counted) if counted else 0.0
    print(
        f"realistic mutants: {killed} of {len(counted)} killed by the fast tests "
        f"({100 * rate:.1f} %; target {100 * TARGET:.0f} %), "
        f"{len(mutants) - len(counted)} equivalent, {wall:.0f} s wall"
    )
    return 0 if rate >= TARGET else 1


if __name__ == "__main__":
    sys.exit(main())
