"""The Python API: the same experiments as the ``servo`` command, for notebooks and scripts.

``load`` validates a spec, ``run`` runs it (``RunResult``: comparison, metrics, trajectories,
tables, figures), ``sweep`` sweeps it; ``help(servo_cli.run)`` has an example. The command line
is a thin layer over the same functions; nothing here prints, and nothing is written until
``RunResult.write``.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from servo_cli.api.trajectories import Trajectories

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from servo_cli.kinds.context import Result
    from servo_cli.spec.schema import ExperimentSpec


def load(
    experiment: str | Path, overrides: list[str] | None = None, seed: int | None = None
) -> ExperimentSpec:
    """Load and validate a spec: a shipped experiment id (``"exp4"``) or a TOML file.

    Parameters
    ----------
    experiment : str or pathlib.Path
        Experiment id or path to a spec file.
    overrides : list of str, optional
        ``key.path=value`` items, as ``servo run --set``.
    seed : int, optional
        Replaces the spec's seed.

    Raises
    ------
    servo_cli.errors.SpecError
        The spec or an override is invalid (one-line message).
    """
    from servo_cli.errors import SpecError
    from servo_cli.spec.loading import load as load_spec
    from servo_cli.spec.loading import spec_path

    try:
        return load_spec(spec_path(str(experiment)), overrides, seed)
    except SpecError as exc:  # the messages name the command line's option; here it is Python
        raise SpecError(_for_python(str(exc))) from None


def _for_python(message: str) -> str:
    for option, argument in (
        ("--set ", "overrides item "),
        ("--vary ", "vary item "),
        ("--seed ", "seed="),
    ):
        message = message.replace(option, argument)
    return message


def sweep(
    experiment: str | Path,
    vary: list[str],
    seeds: int = 1,
    overrides: list[str] | None = None,
    runs: list[str] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Sweep spec fields over a grid and noise seeds, in this process; nothing is written.

    The same points, seeds and per-run metrics as ``servo sweep EXP --vary ... --seeds N``.

    Parameters
    ----------
    experiment : str or pathlib.Path
        Experiment id or spec file.
    vary : list of str
        ``key.path=start:stop:count``, ``start:stop:count:log`` or ``v1,v2,...`` per field.
    seeds : int
        Noise seeds per grid point.
    overrides : list of str, optional
        ``key.path=value`` items applied to every point.
    runs : list of str, optional
        Simulate only these runs.

    Returns
    -------
    tuple of pandas.DataFrame
        The rows (one per point, seed and run, as ``runs.csv``) and the summary (mean, std and
        quantiles per grid point and run, as ``summary.csv``).
    """
    import pandas as pd

    from servo_cli.errors import SpecError
    from servo_cli.record import sweeps as sw
    from servo_cli.spec.loading import read, spec_path

    try:
        path = spec_path(str(experiment))
        plan = sw.make_plan(read(path), str(path), overrides or [], vary, seeds, 64, runs)
    except SpecError as exc:
        raise SpecError(_for_python(str(exc))) from None
    parts = [rows for _, rows in sw.iter_batches(plan, list(range(plan.n_batches)))]
    rows = pd.concat(parts, ignore_index=True)
    return rows, sw.summarise(rows, plan.varies)


def run(
    experiment: str | Path | ExperimentSpec,
    overrides: list[str] | None = None,
    seed: int | None = None,
) -> RunResult:
    """Run an experiment (an id, a spec file or a loaded spec) and return its results.

    Nothing is written; ``RunResult.write`` writes the files of ``servo run --out``.

    Parameters
    ----------
    experiment : str, pathlib.Path or ExperimentSpec
        A shipped experiment id (``"exp4"``, see ``servo list``), a spec file, or a spec from
        ``load`` (then ``overrides`` and ``seed`` are not applied).
    overrides : list of str, optional
        ``key.path=value`` items, as ``servo run --set``, applied before validation. The value
        is read as TOML (``1.6``, ``true``, ``"text"``); a run is addressed by its name
        (``runs.NAME.controller.t1=1.62``), an unnamed list entry by its kind if that is unique
        (``analyses.datasheet.rel_tol=0.05``) or by its index (``analyses.0.rel_tol=0.05``).
    seed : int, optional
        Replaces the spec's seed (every random draw comes from it).

    Returns
    -------
    RunResult
        ``.comparison`` (paper against reproduced, one row per reported number, with its
        status, as ``comparison.csv``), ``.metrics`` (``metric, value, unit``),
        ``.trajectories`` (each run by name: ``RunTrajectory``), ``.tables`` (an experiment's
        own tables by name), ``.spec`` (the resolved spec), ``.plot()`` (the spec's figures)
        and ``.write(folder)``.

    Raises
    ------
    servo_cli.errors.SpecError
        The spec or an override is invalid (one line naming the override and the key).
    servo_cli.errors.SolverError
        A solver or a simulation failed (one line naming the run).

    Examples
    --------
    >>> import servo_cli
    >>> result = servo_cli.run("exp4", overrides=["rig.dead_zone=0"], seed=7)
    >>> result.comparison.set_index("quantity").status["control_time_optimal"]
    'by_construction'
    >>> result.metrics.columns.tolist()
    ['metric', 'value', 'unit']
    >>> optimal = result.trajectories["optimal"]
    >>> optimal.x.shape == (len(optimal.t), len(optimal.labels["x"]))  # (samples, states)
    True
    >>> optimal.labels["x"]
    ['x1 [rad]', 'x2 [rad/s]']
    """
    from servo_cli.record import runner
    from servo_cli.spec.schema import ExperimentSpec

    spec = (
        experiment if isinstance(experiment, ExperimentSpec) else load(experiment, overrides, seed)
    )
    return RunResult(runner.run(spec))


class RunResult:
    """What an experiment produced: comparison, metrics, trajectories, tables, figures."""

    def __init__(self, result: Result) -> None:
        self._result = result
        self.spec = result.spec
        self.trajectories = Trajectories(result)
        self.tables: dict[str, pd.DataFrame] = dict(result.tables)

    @property
    def comparison(self) -> pd.DataFrame:
        """Paper against reproduced, one row per reported number (``comparison.csv``)."""
        return self._result.comparison

    @property
    def metrics(self) -> pd.DataFrame:
        """Every metric with its unit where known (``metric, value, unit``)."""
        from servo_cli.record.outputs import metrics_frame

        return metrics_frame(self._result.metrics, self._result.metric_units)

    def plot(self, name: str | None = None) -> dict[str, Figure]:
        """Return the spec's figures (``[[plots]]``) by name, or only figure ``name``."""
        from servo_cli.record.outputs import draw_figures

        return draw_figures(self._result, name)

    def state_space(self, run: str) -> Any:
        """Return run ``run``'s plant, linearised about rest, as a python-control ``StateSpace``.

        Every state is an output; the states carry their names and units. Needs python-control
        (``pip install control``, or the project's ``bench`` extra). Paper A's nonlinear model
        has no linearisation at rest (its friction is not differentiable at x2 = 0).
        """
        try:
            import control
        except ImportError:
            raise ImportError("state_space needs python-control: pip install control") from None
        from servo_cli.errors import SpecError
        from servo_cli.sim.resolve import build_plant

        runs = {r.name: r for r in self.spec.runs}
        if run not in runs:
            known = f"[[runs]]: {', '.join(runs)}" if runs else "it has no [[runs]]"
            raise SpecError(
                f"{self.spec.id}: no run {run!r} among the spec's [[runs]] (an "
                f"analysis's runs build their plants themselves; {known})"
            )
        plant, _ = build_plant(self.spec, runs[run])
        linear = plant.linearised()
        if linear is None:
            raise SpecError(
                f"{self.spec.id}: run {run!r}: {type(plant).__name__} has no "
                "linearisation about rest"
            )
        A, B = linear
        states = list(plant.state_labels)
        return control.ss(
            A,
            B,
            np.eye(len(states)),
            np.zeros((len(states), 1)),
            states=states,
            outputs=states,
            inputs=[f"u [{self.trajectories[run].u_unit}]"],
            name=run,
        )

    def write(self, folder: str | Path) -> list[Path]:
        """Write the files of ``servo run --out FOLDER`` and return their paths."""
        from servo_cli.record.outputs import write

        return write(self._result, Path(folder), datetime.now(UTC))

    def __repr__(self) -> str:
        counts = self.comparison["status"].value_counts().to_dict()
        return f"<RunResult {self.spec.id}: {counts}>"
