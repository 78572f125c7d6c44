"""What a kind is given: a controller its ``RunContext``, an analysis its ``AnalysisContext``.

An analysis kind (``servo_cli.kinds.registry.AnalysisKind``) is a function
``analyse(options, ctx) -> Output``: it reads the spec, its paper's parameters and the runs'
trajectories and per-run metrics from ``ctx`` and returns new metrics, tables and trajectories.
It changes nothing it is given; the runner merges its output and refuses a name that is taken.
A controller kind builds its controller and measures its run from a ``RunContext`` (``context``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from servo_cli.errors import SpecError
from servo_cli.kinds import registry

if TYPE_CHECKING:
    import pandas as pd

    from servo_cli.sim.simulate import Trajectory
    from servo_cli.spec.schema import ExperimentSpec, RigSpec, RunSpec


@dataclass(frozen=True)
class AnalysisContext:
    """What an analysis sees.

    Attributes
    ----------
    spec : ExperimentSpec
        The resolved spec.
    params : Mapping of str to float
        The parameter table of the analysis' paper (``ExperimentSpec.params_of``).
    trajectories : Mapping of str to Trajectory
        The runs' trajectories (all replicates), by run name.
    metrics : Mapping of str to float
        The metrics so far (per-run metrics, and those of earlier analyses).
    """

    spec: ExperimentSpec
    params: Mapping[str, float]
    trajectories: Mapping[str, Trajectory]
    metrics: Mapping[str, float]


@dataclass
class Output:
    """What an analysis (or a run) adds to the results.

    Attributes
    ----------
    metrics : dict of str to float
        ``name.metric`` values.
    tables : dict of str to pandas.DataFrame
        Tables written as ``NAME.csv``.
    trajectories : dict of str to Trajectory
        Further trajectories (written with the runs' in ``trajectories.csv``).
    """

    metrics: dict[str, float] = field(default_factory=dict)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    trajectories: dict[str, Trajectory] = field(default_factory=dict)

    def merge(self, other: Output, source: str) -> None:
        """Add ``other`` to this output; a name already present is an error.

        Raises
        ------
        SpecError
            ``other`` has a metric, table or trajectory name this output has already.
        """
        for group in ("metrics", "tables", "trajectories"):
            mine, theirs = getattr(self, group), getattr(other, group)
            taken = sorted(set(mine) & set(theirs))
            if taken:
                raise SpecError(
                    f"{source}: {group[:-1]} name {taken[0]!r} is taken "
                    f"({len(taken)} name(s) in all); rename the run or the analysis"
                )
            mine.update(theirs)


@dataclass(frozen=True)
class RunContext:
    """What a controller kind sees when it builds its controller or measures its run.

    Attributes
    ----------
    spec : ExperimentSpec
        The whole spec.
    run : RunSpec
        The run.
    params : Mapping of str to float
        The parameter table of the controller's paper (``ExperimentSpec.params_of``).
    rig : RigSpec
        The run's rig (``[rig]`` with the run's overrides).
    settings : Mapping of str to float or None
        The ``[metrics]`` settings the controller kind reads (``ExperimentSpec.metric_settings``).
    """

    spec: ExperimentSpec
    run: RunSpec
    params: Mapping[str, float]
    rig: RigSpec
    settings: Mapping[str, Any]

    @property
    def t_final(self) -> float:
        """Length of the run [s]."""
        return self.run.t_final or self.spec.t_final


def rig_spec(spec: ExperimentSpec, run: RunSpec | None = None) -> RigSpec:
    """Return the spec's ``[rig]`` with a run's own overrides."""
    return spec.rig.model_copy(update=run.rig) if run is not None else spec.rig


def context(spec: ExperimentSpec, run: RunSpec) -> RunContext:
    """Return the context of a run's controller kind."""
    paper, _ = registry.kind("controllers", run.controller.kind)
    return RunContext(spec=spec, run=run, params=spec.params_of(paper.key),
                      rig=rig_spec(spec, run),
                      settings=spec.metric_settings(run.controller.kind))  # fmt: skip
