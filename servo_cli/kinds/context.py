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
from typing import TYPE_CHECKING

from servo_cli.errors import SpecError
from servo_cli.kinds import registry

if TYPE_CHECKING:
    import pandas as pd

    from servo_cli.kinds.kind import FigureKind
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
    u_unit : str
        Unit of the control of the spec's paper (``-``, ``V``).
    """

    spec: ExperimentSpec
    params: Mapping[str, float]
    trajectories: Mapping[str, Trajectory]
    metrics: Mapping[str, float]
    u_unit: str = "-"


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
    figures: dict[str, FigureKind] = field(default_factory=dict)
    u_unit: str = "-"
    metric_units: Mapping[str, str] = field(default_factory=dict)
    trajectories: dict[str, Trajectory] = field(default_factory=dict)

    def merge(self, other: Output, source: str) -> None:
        """Add ``other`` to this output; a name already present is an error.

        Raises
        ------
        SpecError
            ``other`` has a metric, table or trajectory name this output has already.
        """
        names = (
            ("metric", self.metrics.keys(), other.metrics.keys()),
            ("table", self.tables.keys(), other.tables.keys()),
            ("trajectory", self.trajectories.keys(), other.trajectories.keys()),
        )
        for group, mine, theirs in names:
            taken = sorted(mine & theirs)
            if taken:
                raise SpecError(
                    f"{source}: {group} name {taken[0]!r} is taken "
                    f"({len(taken)} name(s) in all); rename the run or the analysis"
                )
        self.metrics.update(other.metrics)
        self.tables.update(other.tables)
        self.trajectories.update(other.trajectories)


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
    plant_paper : str
        The key of the paper whose plant the run drives (a kind may run on another paper's).
    """

    spec: ExperimentSpec
    run: RunSpec
    params: Mapping[str, float]
    rig: RigSpec
    settings: Mapping[str, float | None]
    plant_paper: str = ""

    def setting(self, name: str) -> float:
        """Return ``[metrics]`` setting ``name``, which must have a value (given or default).

        Raises
        ------
        SpecError
            The setting's default is computed by the kind (``None``) and the spec gives none.
        """
        value = self.settings[name]
        if value is None:
            raise SpecError(f"metrics.{name}: no value (give it in [metrics])")
        return value

    @property
    def t_final(self) -> float:
        """Length of the run [s]."""
        return self.run.t_final or self.spec.t_final


def rig_spec(spec: ExperimentSpec, run: RunSpec | None = None) -> RigSpec:
    """Return the spec's ``[rig]`` with a run's own overrides."""
    return spec.rig.model_copy(update=run.rig) if run is not None else spec.rig


def context(spec: ExperimentSpec, run: RunSpec) -> RunContext:
    """Return the context of a run's controller kind."""
    paper, _ = registry.controller_kind(run.controller.kind)
    return RunContext(
        spec=spec,
        run=run,
        params=spec.params_of(paper.key),
        rig=rig_spec(spec, run),
        settings=spec.metric_settings(run.controller.kind),
        plant_paper=registry.owner("plant", run.plant)[0].key,
    )


@dataclass
class Result:
    """Everything an experiment produced, ready for ``servo_cli.record.outputs``.

    Attributes
    ----------
    spec : ExperimentSpec
        The resolved spec.
    trajectories : dict of str to Trajectory
        One trajectory per run name (all replicates), and those the analyses add.
    metrics : dict of str to float
        ``run.metric`` and ``analysis.metric`` values.
    comparison : pandas.DataFrame
        Paper versus reproduced (``servo_cli.record.comparison.COMPARISON_COLUMNS``).
    tables : dict of str to pandas.DataFrame
        Further tables written as CSV (e.g. ``errors`` for Fig. 5).
    figures : dict of str to FigureKind
        The kind of each of the spec's figures, by plot name (``servo_cli.record.outputs``).
    u_unit : str
        Unit of the control in the trajectory tables (``-``, ``V``).
    metric_units : Mapping of str to str
        Units of the per-run metrics by name.
    """

    spec: ExperimentSpec
    trajectories: dict[str, Trajectory] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    comparison: pd.DataFrame | None = None
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, FigureKind] = field(default_factory=dict)
    u_unit: str = "-"
    metric_units: Mapping[str, str] = field(default_factory=dict)
