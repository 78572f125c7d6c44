"""The analysis contract: what an analysis is given and what it gives back.

An analysis kind (``servo_cli.registry.AnalysisKind``) is a function
``analyse(options, ctx) -> Output``: it reads the spec, its paper's parameters and the runs'
trajectories and per-run metrics from ``ctx`` and returns new metrics, tables and trajectories.
It changes nothing it is given; the runner merges its output and refuses a name that is taken.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from servo_cli.errors import SpecError

if TYPE_CHECKING:
    import pandas as pd

    from servo_cli.simulate import Trajectory
    from servo_cli.spec import ExperimentSpec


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
