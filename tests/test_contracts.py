"""Every kind a paper registers resolves to what servo_cli.kinds.contracts declares (issue 21)."""

import dataclasses
import inspect
import typing

import pytest

from servo_cli.kinds import contracts, registry
from servo_cli.kinds.options import KindOptions
from servo_cli.sim.simulate import Plant
from servo_cli.spec.schema import ExperimentSpec, RunSpec


def _hooks(paper):
    """(where, "module:attribute", Protocol or KindOptions) of every string the paper registers."""
    for name, k in paper.plants.items():
        yield f"plants.{name}.build", k.build, contracts.BuildPlant
    for name, k in paper.controllers.items():
        yield f"controllers.{name}.options", k.options, KindOptions
        yield f"controllers.{name}.build", k.build, contracts.BuildController
        yield f"controllers.{name}.metrics", k.metrics, contracts.RunMetrics
        yield f"controllers.{name}.metric_names", k.metric_names, contracts.MetricNames
    for name, k in paper.analyses.items():
        yield f"analyses.{name}.options", k.options, KindOptions
        yield f"analyses.{name}.analyse", k.analyse, contracts.Analyse
        if k.metric_names is not None:
            yield f"analyses.{name}.metric_names", k.metric_names, contracts.MetricNames
    for name, target in paper.figures.items():
        yield f"figures.{name}", target, contracts.DrawFigure


def _positional(fn):
    """The number of parameters a call must give positionally (no default, not keyword-only)."""
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    params = inspect.signature(fn).parameters.values()
    return sum(p.kind in kinds and p.default is inspect.Parameter.empty for p in params)


def violations(paper):
    """Return what in a paper's registration breaks the contract, one line each."""
    found = []
    for where, target, expected in _hooks(paper):
        try:
            obj = registry.resolve(target)
        except (ImportError, AttributeError) as exc:
            found.append(f"{where}: {target!r} does not resolve ({exc})")
            continue
        if expected is KindOptions:
            if not (isinstance(obj, type) and issubclass(obj, KindOptions)):
                found.append(f"{where}: {target!r} is no KindOptions subclass")
            continue
        if not callable(obj):
            found.append(f"{where}: {target!r} is not callable")
            continue
        want = _positional(expected.__call__) - 1  # without self
        got = _positional(obj)
        if got != want:
            found.append(f"{where}: {target!r} takes {got} arguments, {expected.__name__} {want}")
        if inspect.signature(obj).return_annotation is inspect.Signature.empty:
            found.append(f"{where}: {target!r} declares no return type")
    return found


@pytest.mark.parametrize("key", sorted(registry.papers()))
def test_every_registered_kind_resolves_to_its_protocol(key):
    assert violations(registry.paper(key)) == []


@pytest.mark.parametrize("key", sorted(registry.papers()))
def test_every_plant_kind_builds_a_plant(key):
    # the plants are cheap dataclasses: build each from its paper's table and check the Protocol
    paper = registry.paper(key)
    params = {k: v.value for k, v in paper.params.items()}
    for name, kind in paper.plants.items():
        plant = registry.resolve(kind.build)(params)
        assert isinstance(plant, Plant), name
        assert len(plant.state_labels) == plant.nx, name


def test_a_misspelled_or_misshapen_kind_is_found():
    paper = registry.paper("A")
    kind = paper.controllers["bang_bang"]
    typo = dataclasses.replace(kind, build=kind.build.replace("loops:", "loop:"))
    shape = dataclasses.replace(kind, metrics=kind.build)  # build takes 2 arguments, metrics 3
    options = dataclasses.replace(kind, options="servo_cli.spec.schema:RigSpec")  # no KindOptions
    broken = dataclasses.replace(
        paper, controllers={"t1": typo, "t2": shape, "t3": options}, plants={}, analyses={},
        figures={"f": "servo_cli.papers.gorczyca.figures.runs:plot_phase_plan"},
    )  # fmt: skip
    found = violations(broken)
    assert [line.split(":")[0] for line in found] == [
        "controllers.t1.build", "controllers.t2.metrics", "controllers.t3.options", "figures.f"
    ]  # fmt: skip


def _mentions_any(tp):
    return tp is typing.Any or any(_mentions_any(a) for a in typing.get_args(tp))


def test_a_run_and_an_experiment_type_every_field():
    # RunSpec.controller and ExperimentSpec.analyses are KindOptions, not Any (issue 21)
    for model in (RunSpec, ExperimentSpec):
        loose = [n for n, f in model.model_fields.items() if _mentions_any(f.annotation)]
        assert loose == [], model.__name__
    assert _mentions_any(dict[str, typing.Any])  # the check sees an Any inside a generic
