"""The house rules, checked: a core that knows no paper, layers that import only downwards, no
import cycle, small files, a third paper and a new kind without a core edit."""

import ast
import dataclasses
import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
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


def _is_type_checking(node: ast.AST) -> bool:
    return isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test)


def _import_nodes(tree: ast.AST, at_import_time: bool) -> list[ast.Import | ast.ImportFrom]:
    """The import statements that run: never those under ``if TYPE_CHECKING``; with
    ``at_import_time`` only those the module runs when it is imported (not in a function)."""
    found: list[ast.Import | ast.ImportFrom] = []
    for node in ast.iter_child_nodes(tree):
        if _is_type_checking(node):
            continue
        if isinstance(node, ast.Import | ast.ImportFrom):
            found.append(node)
        elif not (at_import_time and isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)):
            found += _import_nodes(node, at_import_time)
    return found


def _imports(path: Path, name: str, at_import_time: bool = False) -> set[str]:
    """Every servo_cli module ``path`` imports when it runs (``_import_nodes``)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in _import_nodes(ast.parse(path.read_text()), at_import_time):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        else:
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            found.add(base)
            found |= {f"{base}.{a.name}" for a in node.names}
    return {m for m in found if m.startswith("servo_cli")}


LAYERS = ("numerics", "kinds", "spec", "sim", "record", "verify", "report", "cli", "api")
"""The core's layers, lowest first: the way the data flows (spec -> kinds -> simulation ->
record -> verification -> report -> commands). A module imports only its own layer and those
below it; ``errors`` and ``defaults`` sit below all of them. The papers are plugins above
``record`` (they never import verify, report or the commands). Type-only imports (``if
TYPE_CHECKING``) name the types a contract connects and are not counted."""


def _layer(module: str) -> int | None:
    if module == "servo_cli":  # the package's face: its API, imported lazily
        return LAYERS.index("api")
    part = module.split(".")[1] if module.count(".") else ""
    if part in ("errors", "defaults", ""):
        return -1
    if part == "__main__":
        return LAYERS.index("cli")
    if part == "papers":
        return None
    return LAYERS.index(part)


def layer_violations() -> list[str]:
    """Every runtime import of a core module or a paper that points to a higher layer."""
    found = []
    for name, path in _modules().items():
        mine = _layer(name)
        ceiling = LAYERS.index("record") if mine is None else mine
        # the package itself (``from servo_cli import __version__``) is no layer's
        for dep in _imports(path, name) & set(_modules()) - {"servo_cli"}:
            theirs = _layer(dep)
            if theirs is not None and theirs > ceiling:
                found.append(f"{name} -> {dep}")
    return sorted(found)


def test_every_module_imports_only_its_layer_and_those_below():
    assert layer_violations() == []


def test_the_layer_check_finds_an_upward_import(monkeypatch):
    # it can fail: the simulator importing the runner (sim -> record) is an upward import
    real = _imports

    def with_back_edge(path, name, at_import_time=False):
        extra = {"servo_cli.record.runner"} if name == "servo_cli.sim.simulate" else set()
        return real(path, name, at_import_time) | extra

    monkeypatch.setattr(sys.modules[__name__], "_imports", with_back_edge)
    assert layer_violations() == ["servo_cli.sim.simulate -> servo_cli.record.runner"]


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
    """servo_cli's modules and the servo_cli modules each imports when it is imported (a lazy
    import in a function, such as a kind's call of the code behind it, runs later and cannot
    close a cycle of imports).

    A package's ``__init__`` importing its own submodules is left out (no cycle of ideas).
    """
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        deps = {m for m in _imports(path, name, at_import_time=True) if m in modules and m != name}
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
    # the check can fail: a back-edge (the simulator importing the runner, which imports the
    # simulator when it is imported) is found
    graph = import_graph()
    assert "servo_cli.sim.simulate" in graph["servo_cli.record.runner"]
    graph["servo_cli.sim.simulate"] = graph["servo_cli.sim.simulate"] | {"servo_cli.record.runner"}
    cycle = find_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1] and "servo_cli.record.runner" in cycle


def test_no_file_is_over_400_lines():
    long = {
        str(p.relative_to(PACKAGE)): n
        for p in PACKAGE.rglob("*.py")
        if (n := len(p.read_text().splitlines())) > 400
    }
    assert not long, long


def _code_lines(function: ast.FunctionDef | ast.AsyncFunctionDef, lines: list[str]) -> int:
    """The lines of ``function`` that hold code: its docstring, blank and comment lines not."""
    first = function.body[0]
    is_doc = isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
    is_doc = is_doc and isinstance(first.value.value, str)
    doc = range(first.lineno, (first.end_lineno or 0) + 1) if is_doc else range(0)
    numbers = range(function.lineno, (function.end_lineno or 0) + 1)
    code = [lines[i - 1].strip() for i in numbers if i not in doc]
    return sum(1 for line in code if line and not line.startswith("#"))


def long_functions(root: Path, limit: int) -> dict[str, int]:
    """Each function of the modules under ``root`` over ``limit`` lines of code: ``file:name``."""
    long = {}
    for path in sorted(root.rglob("*.py")):
        text = path.read_text()
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                if (n := _code_lines(node, text.splitlines())) > limit:
                    long[f"{path.relative_to(root).as_posix()}:{node.name}"] = n
    return long


# The functions still over 60 lines of code, each to be split by idea (the list only shrinks):
# all in files other hands were editing (cli/, papers/gorczyca/mse/, mirsalim's claims.py).
LONG_FUNCTIONS = {
    "cli/sweep.py:sweep": "its typer options, the plan, the run and the display in one body",
    "cli/check.py:check": "its typer options, the drift of experiments and sweeps, the display",
    "cli/main.py:run": "its typer options, the workers, the runs and the display in one body",
    "papers/gorczyca/mse/direct.py:direct_quadratic": "the shooting problem and its Newton loop",
    "papers/gorczyca/mse/direct.py:direct_time_optimal": "the shooting problem and its solve",
    "papers/gorczyca/mse/direct.py:_radau_intervals": "the Radau IIA step and its derivatives",
    "papers/gorczyca/mse/bvp.py:solve_structure": "the multi-arc problem, its solve and check",
    "papers/gorczyca/mse/minimum_time.py:solve_time_optimal": "the structure's evolution loop",
    "papers/gorczyca/mse/quadratic_level.py:solve_level": "one level's solve and its switching",
    "papers/gorczyca/mse/adjoint_sweep.py:state_adjoint_sweep": "the state and adjoint passes",
    "papers/mirsalim/analyses/claims.py:claims_table": "the paired statistics and the verdicts",
}


def test_no_function_is_over_60_lines_of_code():
    long = long_functions(PACKAGE, 60)
    print("\n".join(f"{n:4d} {name}" for name, n in sorted(long.items(), key=lambda kv: -kv[1])))
    assert long.keys() <= LONG_FUNCTIONS.keys(), sorted(long.keys() - LONG_FUNCTIONS.keys())
    assert LONG_FUNCTIONS.keys() <= long.keys(), ("now short", LONG_FUNCTIONS.keys() - long.keys())


def test_the_function_count_finds_a_61_line_function(tmp_path):
    # a docstring, blank lines and comments are not code: 'def' and 59 or 60 statements are
    for statements in (59, 60):
        body = "".join(f"    x{i} = {i}\n\n    # {i}\n" for i in range(statements))
        path = tmp_path / f"m{statements}.py"
        path.write_text(f'def f():\n    """Once.\n\n    Twice.\n    """\n{body}')
    assert long_functions(tmp_path, 60) == {"m60.py:f": 61}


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
    assert list(table.columns)[2:8] == [
        "z [s]",
        "x1 [rad]",
        "x2 [rad/s]",
        "y1 [rad]",
        "y2 [rad/s]",
        "y3 [s]",
    ]
    assert (table["y1 [rad]"] == table["x1 [rad]"]).all()
    assert (table["y3 [s]"] == table["z [s]"]).all()  # the third sensor, no core edit
    assert table["z [s]"].iloc[-1] == pytest.approx(2.0)


PD_KIND_MODULE = '''
"""A PD controller for the toy paper, written as a new kind: this module and one line."""

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from servo_cli.kinds.kind import ControllerKind
from servo_cli.kinds.options import KindOptions


class PDOptions(KindOptions):
    kind: Literal["toy_pd"]
    kp: float
    kd: float


@dataclass
class PD:
    kp: float
    kd: float
    x1f: float
    _n: int = field(default=1, init=False)

    def reset(self, n_runs):
        self._n = n_runs

    def __call__(self, t, y):
        return self.kp * (self.x1f - y[:, 0]) - self.kd * y[:, 1]

    def signals(self):
        return {}


def build(options, ctx):
    return PD(kp=options.kp, kd=options.kd, x1f=1.0)


def metrics(options, ctx, tr):
    return {"x1_final": float(tr.x[0, -1, 1])}


PD_KIND = ControllerKind(
    options=PDOptions, build=build, metrics=metrics, metric_names=lambda o: ("x1_final",)
)
'''


def test_a_new_controller_kind_is_its_module_and_one_line_of_the_list(
    toy_paper, tmp_path, monkeypatch
):
    # the kind module and one more line in the paper's list; the core is not touched
    (tmp_path / "toy_pd.py").write_text(PD_KIND_MODULE)
    monkeypatch.syspath_prepend(str(tmp_path))
    registry.unregister(toy_paper.key)
    registry.register(
        dataclasses.replace(
            toy_paper, controllers={**toy_paper.controllers, "toy_pd": "toy_pd:PD_KIND"}
        )
    )
    text = (
        (TESTS / "toy_paper" / "toy.toml")
        .read_text()
        .replace(
            'controller = { kind = "toy_constant" }',
            'controller = { kind = "toy_pd", kp = 0.5, kd = 0.5 }',
        )
    )
    spec_file = tmp_path / "toy_pd.toml"
    spec_file.write_text(text.split("[reported.x1_final]")[0])
    result = runner.run(load(spec_file))
    # x1'' + (k + kd) x1' + kp x1 = kp from rest, k = 2 (|u| <= 0.5 stays inside the bound):
    # x1 = 1 + A exp(r1 t) + B exp(r2 t) with r1, r2 the roots of s^2 + 2.5 s + 0.5, held to
    # the zero-order hold's error at ts = 0.01 s
    r1, r2 = np.roots([1.0, 2.5, 0.5])
    A = r2 / (r1 - r2)
    B = -1.0 - A
    x1 = result.trajectories["step"].x[0, :, 1]
    assert x1[-1] == pytest.approx(1.0 + A * np.exp(2.0 * r1) + B * np.exp(2.0 * r2), rel=5e-3)
    assert result.metrics["step.x1_final"] == x1[-1]


def test_kind_names_belong_to_one_paper(toy_paper):
    clash = registry.Paper(key="clash", title="", params={}, plants={"rig": "x:y"})
    with pytest.raises(registry.SpecError, match="plant kind 'rig' belongs to paper 'A' already"):
        registry.register(clash)


def test_validating_every_spec_imports_no_numerics_and_no_runner():
    # a paper lists its kinds as lazy references, and the kind modules import the numerics only
    # when a kind's function is called: loading a spec imports option models only, so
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
