"""The README and the user guide (docs/): links that resolve, and statements read from the code.

A statement that goes stale when the code moves (the file line limit, the shapes of the API's
arrays, the columns of a results file, a module's path) is checked here against the thing it
describes: the architecture test, the arrays of real runs, the headers of committed results.
"""

import importlib
import re
from pathlib import Path

import pytest

import servo_cli

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = sorted((ROOT / "docs").glob("*.md"))
TEXTS = [README, *PAGES]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def _prose(text: str) -> str:
    """``text`` without fenced code blocks and code spans (whose brackets are no links)."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


def _slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(path: Path) -> set[str]:
    text = re.sub(r"^```.*?^```", "", path.read_text(), flags=re.S | re.M)
    return {_slug(h) for h in re.findall(r"^#+ (.+)$", text, flags=re.M)}


def _links(path: Path) -> list[str]:
    return [t for t in LINK.findall(_prose(path.read_text())) if not re.match(r"\w+:", t)]


def test_the_readme_is_a_front_page_of_at_most_150_lines():
    text = README.read_text()
    assert len(text.splitlines()) <= 150
    # servo report fills the tally and the experiments table between these markers
    for marker in (
        "<!-- tally:start -->",
        "<!-- tally:end -->",
        "<!-- experiments:start -->",
        "<!-- experiments:end -->",
    ):
        assert text.count(marker) == 1, marker


def test_every_page_of_the_guide_is_linked_from_the_front_page():
    linked = {(README.parent / t.split("#")[0]).resolve() for t in _links(README)}
    assert PAGES and not [p.name for p in PAGES if p.resolve() not in linked]


@pytest.mark.parametrize("path", TEXTS, ids=[p.name for p in TEXTS])
def test_every_relative_link_resolves_to_a_file_and_its_anchor(path):
    broken = []
    for target in _links(path):
        file, _, anchor = target.partition("#")
        dest = (path.parent / file).resolve() if file else path
        if not dest.exists():
            broken.append(target)
        elif anchor and (dest.suffix != ".md" or anchor not in _anchors(dest)):
            broken.append(target)
    assert not broken, f"{path.name}: {broken}"


def test_the_link_check_finds_a_broken_link_and_a_broken_anchor(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# Top\n\n[a](nosuch.md) [b](#nowhere) [c](#top) `[d](x.md)` [e](https://x)\n")
    assert _links(page) == ["nosuch.md", "#nowhere", "#top"]
    assert _anchors(page) == {"top"} and _slug("The columns of `comparison.csv`") == (
        "the-columns-of-comparisoncsv"
    )


def test_the_line_limit_stated_is_the_architecture_tests():
    architecture = (ROOT / "tests" / "test_architecture.py").read_text()
    (limit,) = re.findall(r"def test_no_file_is_over_(\d+)_lines", architecture)
    assert re.search(rf"> {limit}\b", architecture)  # the name says what the test counts
    stated = [(p.name, n) for p in TEXTS for n in re.findall(r"over (\d+) lines", p.read_text())]
    assert stated and all(n == limit for _, n in stated), stated


def _table(page: str, first_cell: str) -> list[list[str]]:
    """The rows of the Markdown table of ``docs/page`` whose header starts with ``first_cell``."""
    lines = (ROOT / "docs" / page).read_text().splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_cell} |"))
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in line.strip("|").split(" | ")])
    return rows


def _evaluate(run, expression: str):
    """The value of ``run.a.b().c`` (attributes and calls without arguments) for ``run``."""
    parts = expression.split(".")
    assert parts[0] == "run", expression
    value = run
    for part in parts[1:]:
        value = getattr(value, part.removesuffix("()"))
        if part.endswith("()"):
            value = value()
    return value


@pytest.fixture(scope="module")
def three_runs():
    """A paper A run, a paper B run (three states) and a run of three replicates."""
    return [
        servo_cli.run("exp1").trajectories["reg_x0"],
        servo_cli.run("exp8", overrides=["t_final=0.5"]).trajectories["mv"],
        servo_cli.run("exp4", overrides=["runs.optimal.replicates=3"]).trajectories["optimal"],
    ]


def test_the_array_shapes_stated_are_those_of_real_runs(three_runs):
    rows = _table("python.md", "attribute")
    assert len(rows) >= 8
    for run in three_runs:
        sizes = {
            "K + 1": run.t.size,
            "N": run.replicates,
            "number of states": len(run.labels["x"]),
            "number of outputs": len(run.labels["y"]),
        }
        for expression, shape, _ in rows:
            dims = [d.strip() for d in shape.strip("()").split(",") if d.strip()]
            expected = tuple(sizes[d] for d in dims)
            assert _evaluate(run, expression.strip("`")).shape == expected, (run.name, expression)
    assert {r.replicates for r in three_runs} == {1, 3}
    assert {len(r.labels["x"]) for r in three_runs} == {2, 3}
    for path in TEXTS:  # the number of outputs is a name, not a 2
        assert "(K + 1, 2)" not in path.read_text(), path.name


def test_the_columns_stated_are_the_headers_of_real_results():
    text = (ROOT / "docs" / "outputs.md").read_text()
    stated = re.findall(r"`results/(exp\d+)/trajectories\.csv`\): `([^`]+)`", text)
    papers = set()
    for exp_id, columns in stated:
        header = (ROOT / "results" / exp_id / "trajectories.csv").open().readline().strip()
        assert columns.split(", ") == header.split(","), exp_id
        papers.add(servo_cli.load(exp_id).paper)
    assert papers == {"A", "B"}
    from servo_cli.record.comparison import COMPARISON_COLUMNS

    names = [n for row in _table("outputs.md", "column") for n in re.findall(r"`(\w+)`", row[0])]
    header = (ROOT / "results" / "exp1" / "comparison.csv").open().readline().strip()
    assert names == header.split(",") == COMPARISON_COLUMNS


def missing_names(text: str) -> list[str]:
    """The ``servo_cli`` paths (``servo_cli/x/y.py``) and dotted names (``servo_cli.x.y``, the
    longest importable module, then attributes) a text names that do not exist."""
    missing = [
        n
        for n in set(re.findall(r"servo_cli(?:/\w+)+(?:\.py)?", text))
        if n != "servo_cli/experiments" and not (ROOT / n).exists()  # experiments/: the wheel's
    ]
    for dotted in set(re.findall(r"servo_cli(?:\.\w+)+", text)):
        parts = dotted.split(".")
        for cut in range(len(parts), 0, -1):
            try:
                obj = importlib.import_module(".".join(parts[:cut]))
            except ImportError:
                continue
            for attr in parts[cut:]:
                obj = getattr(obj, attr, None)
            if obj is None:
                missing.append(dotted)
            break
    return sorted(missing)


@pytest.mark.parametrize("path", TEXTS, ids=[p.name for p in TEXTS])
def test_the_code_named_in_the_guide_exists(path):
    assert missing_names(path.read_text()) == [], path.name


def test_code_named_in_specs_and_readme_exists():
    # a module, file or function named in prose (spec descriptions, reasons, README) must still
    # be there: three spec descriptions and the README named servo_cli/timeoptimal.py and
    # servo_cli/optimal for a year after their code moved into servo_cli/papers/gorczyca
    texts = [
        ROOT / "README.md",
        *sorted((ROOT / "experiments").rglob("*.toml")),
        *sorted((ROOT / "servo_cli").rglob("*.py")),
    ]
    missing = [f"{path.name}: {n}" for path in texts for n in missing_names(path.read_text())]
    assert not missing, "named but not there:\n" + "\n".join(missing)
