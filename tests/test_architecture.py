"""The house rules, checked: a core that knows no paper, no import cycle, small files, a third
paper without a core edit."""

import ast
import sys
from datetime import UTC, datetime
from pathlib import Path

import pytest

from servo_cli.kinds import registry
from servo_cli.record import outputs, runner
from servo_cli.spec.loading import load

PACKAGE = Path(__file__).resolve().parents[1] / "servo_cli"
TESTS = Path(__file__).resolve().parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _imports(path: Path, name: str) -> set[str]:
    """Every servo_cli module ``path`` imports, at the top or inside a function."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            found.add(base)
            found |= {f"{base}.{a.name}" for a in node.names}
    return {m for m in found if m.startswith("servo_cli")}


def test_no_module_outside_the_papers_names_a_paper():
    # neither an import nor a "module:attribute" string: the core finds papers by entry point
    for name, path in _modules().items():
        if name.startswith("servo_cli.papers"):
            continue
        assert not {m for m in _imports(path, name) if m.startswith("servo_cli.papers")}, name
        text = path.read_text()
        assert "papers.gorczyca" not in text and "papers.mirsalim" not in text, name


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """Return one cycle of a directed graph as a path of nodes, or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return [*stack[stack.index(m) :], m]
            if m not in state and (found := visit(m)):
                return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (found := visit(n)):
            return found
    return None


def import_graph() -> dict[str, set[str]]:
    """servo_cli's modules and the servo_cli modules each imports (top level or in a function).

    A package's ``__init__`` importing its own submodules is left out (no cycle of ideas).
    """
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        deps = {m for m in _imports(path, name) if m in modules and m != name}
        if path.name == "__init__.py":
            deps = {m for m in deps if not m.startswith(name + ".")}
        graph[name] = deps
    return graph


def test_the_import_graph_has_no_cycle():
    graph = import_graph()
    assert len(graph) > 40 and "servo_cli.record.runner" in graph[
        "servo_cli.cli.common"
    ] | set().union(*graph.values())
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_cycle_search_finds_a_cycle():
    # the check can fail: a back-edge (the runner importing the CLI) is found
    graph = import_graph()
    graph["servo_cli.record.runner"] = graph["servo_cli.record.runner"] | {"servo_cli.cli.main"}
    cycle = find_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1] and "servo_cli.record.runner" in cycle


def test_no_file_is_over_400_lines():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 400}  # fmt: skip
    assert not long, long


@pytest.fixture
def toy_paper(monkeypatch):
    monkeypatch.syspath_prepend(str(TESTS))
    from toy_paper import PAPER

    registry.register(PAPER)
    yield PAPER
    registry.unregister(PAPER.key)


def test_a_third_paper_is_a_package_and_a_spec(toy_paper, tmp_path):
    spec = load(TESTS / "toy_paper" / "toy.toml")
    result = runner.run(spec)
    # the closed forms of the spec's reported values, to the integrator's accuracy
    assert set(result.comparison.status) == {"reproduced"}
    assert result.metrics["step.x1_final"] == pytest.approx(0.7545789097221836, abs=1e-9)
    files = outputs.write(result, tmp_path / "toy", datetime.now(UTC))
    assert {p.name for p in files} >= {"angle.png", "comparison.csv", "manifest.json"}
    # three states with the plant's names, the sensors on the states it names (not the first)
    import pandas as pd

    table = pd.read_csv(tmp_path / "toy" / "trajectories.csv")
    assert list(table.columns)[2:7] == ["z [s]", "x1 [rad]", "x2 [rad/s]", "y1 [rad]",
                                        "y2 [rad/s]"]  # fmt: skip
    assert (table["y1 [rad]"] == table["x1 [rad]"]).all()
    assert table["z [s]"].iloc[-1] == pytest.approx(2.0)


def test_kind_names_belong_to_one_paper(toy_paper):
    clash = registry.Paper(key="clash", title="", params={},
                           plants={"rig": registry.PlantKind("x:y")})  # fmt: skip
    with pytest.raises(registry.SpecError, match="plant kind 'rig' belongs to paper 'A' already"):
        registry.register(clash)


def test_validating_every_spec_imports_no_numerics_and_no_runner():
    # the registry names functions as strings: loading a spec imports option models only, so
    # servo list and servo show stay fast (a fresh interpreter: this session has imported all)
    import subprocess

    code = (
        "import sys\n"
        "from servo_cli.defaults import shipped_experiments, spec_files\n"
        "from servo_cli.spec.loading import load\n"
        "[load(p) for p in spec_files(shipped_experiments())]\n"
        "heavy = {'numpy', 'pandas', 'scipy', 'matplotlib', 'servo_cli.record.runner',\n"
        "         'servo_cli.sim.resolve'}\n"
        "print(sorted(heavy & set(sys.modules)))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_code_named_in_specs_and_readme_exists():
    # a module, file or function named in prose (spec descriptions, reasons, README) must still
    # be there: three spec descriptions and the README named servo_cli/timeoptimal.py and
    # servo_cli/optimal for a year after their code moved into servo_cli/papers/gorczyca
    import importlib
    import re

    root = Path(__file__).resolve().parents[1]
    texts = [root / "README.md", *sorted((root / "experiments").rglob("*.toml")),
             *sorted(PACKAGE.rglob("*.py"))]  # fmt: skip
    missing = []
    for path in texts:
        text = path.read_text()
        for name in set(re.findall(r"servo_cli(?:/\w+)+(?:\.py)?", text)):
            if name == "servo_cli/experiments":  # the wheel's copy of experiments/ (pyproject)
                continue
            if not (root / name).exists():
                missing.append(f"{path.name}: {name}")
        for dotted in set(re.findall(r"servo_cli(?:\.\w+)+", text)):
            parts = dotted.split(".")
            for cut in range(len(parts), 0, -1):  # the longest importable module, then attributes
                try:
                    obj = importlib.import_module(".".join(parts[:cut]))
                except ImportError:
                    continue
                for attr in parts[cut:]:
                    obj = getattr(obj, attr, None)
                if obj is None:
                    missing.append(f"{path.name}: {dotted}")
                break
    assert not missing, "named but not there:\n" + "\n".join(sorted(missing))
