"""The realistic mutants' table (``tests/realistic_mutants.toml``) and how its snippets match."""

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location(
    "realistic_mutants", ROOT / "scripts" / "realistic_mutants.py"
)
assert _spec is not None and _spec.loader is not None
rm = importlib.util.module_from_spec(_spec)
sys.modules["realistic_mutants"] = rm
_spec.loader.exec_module(rm)

SOURCE = """def f(a, b):
    return max(a.allowed.get(name, b), b)
"""
"""A line as written by hand."""

FORMATTED = """def f(a, b):
    return max(
        a.allowed.get(name, b),
        b,
    )  # fmt: skip
"""
"""The same line split by ``ruff format`` (magic trailing comma) with a ``# fmt: skip``."""


def _mutant(old: str, new: str) -> "rm.Mutant":
    return rm.Mutant(id="m", what="w", file="f.py", old=old, new=new)


def test_a_snippet_matches_its_line_after_reformatting():
    m = _mutant(
        "return max(a.allowed.get(name, b), b)", "return max(2 * a.allowed.get(name, b), b)"
    )
    assert rm.patched(SOURCE, m) == SOURCE.replace("max(a", "max(2 * a")
    assert "return max(2 * a.allowed.get(name, b), b)  # fmt: skip" in rm.patched(FORMATTED, m)


def test_a_multi_line_replacement_keeps_the_indentation():
    source = "def f(x):\n    y = 1\n    return x\n"
    out = rm.patched(source, _mutant("y = 1\nreturn x", "y = 2\nreturn x + y"))
    assert out == "def f(x):\n    y = 2\n    return x + y\n"


def test_words_stay_apart():
    """Whitespace between two word characters is kept: ``not x`` is not ``notx``."""
    assert rm.locate("if notx:\n", "not x") == []
    assert rm.locate("if not  x:\n", "not x") == [(3, 9)]


@pytest.mark.parametrize("source", ["y = 1\n", "x = 1\nx = 1\n"])
def test_a_snippet_matching_zero_or_two_times_is_refused(source):
    with pytest.raises(ValueError, match=r"matches [02] times"):
        rm.patched(source, _mutant("x = 1", "x = 2"))


def test_every_mutant_of_the_table_matches_its_file_once():
    """At least 30 mutants over the core and both papers, each snippet found exactly once."""
    mutants = rm.load(rm.MUTANTS)
    assert len(mutants) >= 30
    folders = {m.file.split("/")[1] for m in mutants} | {
        m.file.split("/")[2] for m in mutants if m.file.startswith("servo_cli/papers/")
    }
    assert {"sim", "record", "verify", "gorczyca", "mirsalim"} <= folders
    for m in mutants:
        assert m.what and m.new != m.old
        assert rm.patched((ROOT / m.file).read_text(), m) != (ROOT / m.file).read_text()
