"""The contract between the core and a paper: every kind is a typed object of servo_cli.kinds.kind,
loaded from its one lazy reference, and mypy pairs each options model with its functions."""

import textwrap
import typing
from pathlib import Path

import pytest
from mypy import api as mypy_api

from servo_cli.kinds import registry
from servo_cli.kinds.kind import AnalysisKind, ControllerKind, FigureKind, PlantKind
from servo_cli.kinds.options import KindOptions
from servo_cli.sim.simulate import Plant
from servo_cli.spec.schema import ExperimentSpec, RunSpec

ROOT = Path(__file__).resolve().parents[1]
CLASSES = {
    "plant": PlantKind,
    "controller": ControllerKind,
    "analysis": AnalysisKind,
    "plot": FigureKind,
}


def violations(paper):
    """Return what in a paper's list of kinds breaks the contract, one line each."""
    found = []
    for group, refs in paper.groups().items():
        for name, ref in refs.items():
            try:
                kind = registry.load(ref, CLASSES[group])
            except registry.SpecError as exc:
                found.append(f"{group}.{name}: {exc}")
                continue
            if isinstance(kind, ControllerKind | AnalysisKind) and not issubclass(
                kind.options, KindOptions
            ):
                found.append(f"{group}.{name}: its options are no KindOptions")
    return found


@pytest.mark.parametrize("key", sorted(registry.papers()))
def test_every_listed_kind_loads_as_an_object_of_its_class(key):
    assert violations(registry.paper(key)) == []


def test_a_misspelled_reference_or_an_object_of_another_class_is_found():
    paper = registry.paper("A")
    broken = registry.Paper(
        key="broken",
        title="",
        params={},
        controllers={
            "t1": "servo_cli.papers.gorczyca.kinds.controllers:BANG_BANGG",
            "t2": "servo_cli.papers.gorczyca.kinds.plants:RIG",
        },
        figures={"f": "servo_cli.papers.gorczyca.kinds.nowhere:STATES"},
    )
    found = violations(broken)
    assert [line.split(":")[0] for line in found] == ["controller.t1", "controller.t2", "plot.f"]
    assert "is a PlantKind, not a ControllerKind" in found[1]
    assert violations(paper) == []


@pytest.mark.parametrize("key", sorted(registry.papers()))
def test_every_plant_kind_builds_a_plant(key):
    # the plants are cheap dataclasses: build each from its paper's table and check the Protocol
    paper = registry.paper(key)
    params = {k: v.value for k, v in paper.params.items()}
    for name in paper.plants:
        plant = registry.plant_kind(name)[1].build(params)
        assert isinstance(plant, Plant), name
        assert len(plant.state_labels) == plant.nx, name


def _mypy(tmp_path, body):
    """Run mypy (the project's configuration and cache: `make test` has just filled it) on one
    module and return its exit status and report."""
    path = tmp_path / "kind_module.py"
    path.write_text(textwrap.dedent(body))
    out, err, status = mypy_api.run(
        [
            "--config-file",
            str(ROOT / "pyproject.toml"),
            "--cache-dir",
            str(ROOT / ".mypy_cache"),
            str(path),
        ]
    )
    return status, out + err


KIND_MODULE = """
    from typing import Literal

    from servo_cli.kinds.context import RunContext
    from servo_cli.kinds.kind import ControllerKind
    from servo_cli.kinds.options import KindOptions
    from servo_cli.sim.simulate import Controller, Trajectory


    class HoldOptions(KindOptions):
        kind: Literal["hold"]
        u0: float = 0.0


    class OtherOptions(KindOptions):
        kind: Literal["other"]


    def build(options: HoldOptions, ctx: RunContext) -> Controller:
        raise NotImplementedError(options.u0)


    def metrics(options: HoldOptions, ctx: RunContext, tr: Trajectory) -> dict[str, float]:
        return {"u0": options.u0}


    def names(options: HoldOptions) -> tuple[str, ...]:
        return ("u0",)


    HOLD = ControllerKind(options=OPTIONS, build=build, metrics=metrics, metric_names=names)
"""


def test_mypy_refuses_a_kind_registered_with_another_options_model(tmp_path):
    status, report = _mypy(tmp_path, KIND_MODULE.replace("OPTIONS", "OtherOptions"))
    assert status == 1 and 'Argument "build" to "ControllerKind"' in report, report
    # and it passes where nothing is wrong: the same module with its own options model
    status, report = _mypy(tmp_path, KIND_MODULE.replace("OPTIONS", "HoldOptions"))
    assert status == 0, report


def _mentions_any(tp):
    return tp is typing.Any or any(_mentions_any(a) for a in typing.get_args(tp))


def test_a_run_and_an_experiment_type_every_field():
    # RunSpec.controller and ExperimentSpec.analyses are KindOptions, not Any (issue 21)
    for model in (RunSpec, ExperimentSpec):
        loose = [n for n, f in model.model_fields.items() if _mentions_any(f.annotation)]
        assert loose == [], model.__name__
    assert _mentions_any(dict[str, typing.Any])  # the check sees an Any inside a generic
