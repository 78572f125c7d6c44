"""The Python API: the same experiments as the ``servo`` command, for notebooks and scripts.

>>> import servo_cli
>>> spec = servo_cli.load("exp4", overrides=["rig.dead_zone=0"])
>>> result = servo_cli.run("exp4", overrides=["rig.dead_zone=0"], seed=7)
>>> result.comparison            # paper against reproduced, with statuses
>>> result.metrics               # metric, value, unit
>>> result.trajectories.to_pandas()          # every run, long format
>>> result.trajectories["optimal"].to_pandas()  # one run
>>> figures = result.plot()      # the spec's figures, name -> matplotlib Figure
>>> result.write("out/exp4")     # the files ``servo run --out out/exp4`` writes

The command line is a thin layer over the same functions (``servo_cli.spec.schema``,
``servo_cli.record.runner``, ``servo_cli.record.outputs``); nothing here prints.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from servo_cli.kinds.context import Result
    from servo_cli.sim.simulate import Trajectory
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
    return message.replace("--set ", "overrides item ").replace("--vary ", "vary item ")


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

    Nothing is written; ``RunResult.write`` writes the files.
    """
    from servo_cli.record import runner
    from servo_cli.spec.schema import ExperimentSpec

    spec = (
        experiment if isinstance(experiment, ExperimentSpec) else load(experiment, overrides, seed)
    )
    return RunResult(runner.run(spec))


@dataclass(frozen=True)
class RunTrajectory:
    """One run's sampled trajectory: arrays without the batch dimension, and a table."""

    name: str
    trajectory: Trajectory
    u_unit: str

    @property
    def t(self):
        """Sample times (K + 1,) [s]."""
        return self.trajectory.t

    @property
    def labels(self) -> dict[str, object]:
        """Names and units of the signals: ``x`` (one per state), ``y`` (the two sensors),
        ``u_cmd`` and ``u``."""
        tr = self.trajectory
        return {"t": "t [s]", "x": list(tr.state_labels), "y": list(tr.output_labels),
                "u_cmd": f"u_cmd [{self.u_unit}]", "u": f"u [{self.u_unit}]"}  # fmt: skip

    def plot(self) -> Figure:
        """Return a figure of the run (first replicate): each state and what the sensors read,
        then the commanded and the applied control, against t."""
        import matplotlib.pyplot as plt

        from servo_cli.record.outputs import STYLE

        tr = self.trajectory
        nx = tr.x.shape[2]
        states = tr.state_labels or tuple(f"x{i + 1}" for i in range(nx))
        with plt.rc_context(STYLE):
            fig, axes = plt.subplots(nx + 1, 1, sharex=True, figsize=(7.0, 1.9 * (nx + 1) + 0.6))
            for i, ax in enumerate(axes[:-1]):
                ax.plot(tr.t, tr.x[0, :, i], label=states[i])
                ax.set_ylabel(states[i])
            for j, output in enumerate(tr.output_labels):  # what each sensor read, beside it
                unit = output.partition(" ")[2]
                match = [k for k, label in enumerate(states) if label.endswith(unit)]
                if match:
                    axes[match[0]].plot(tr.t, tr.y[0, :, j], lw=0.8, alpha=0.8, label=output)
            for ax in axes[:-1]:
                ax.legend(loc="best", fontsize=7)
            u_cmd, u = f"u_cmd [{self.u_unit}]", f"u [{self.u_unit}]"
            axes[-1].step(tr.t, tr.u_cmd[0], where="post", lw=0.8, label=u_cmd)
            axes[-1].step(tr.t, tr.u[0], where="post", label=u)
            axes[-1].set_ylabel(u)
            axes[-1].set_xlabel("t [s]")
            axes[-1].legend(loc="best", fontsize=7)
            fig.suptitle(self.name)
        return fig

    @property
    def replicates(self) -> int:
        """Number of replicates (noise seeds) of the run; ``.x`` and the others are the first's,
        ``replicate(i)`` gives the others."""
        return self.trajectory.n_runs

    def replicate(self, i: int) -> RunTrajectory:
        """Return replicate ``i`` of the run (0 is what ``.x``, ``.y``, ``.u`` show)."""
        return RunTrajectory(f"{self.name}[{i}]", self.trajectory.lane(i), self.u_unit)

    @property
    def x(self):
        """True states (K + 1, nx) of the first replicate: x1 [rad], x2 [rad/s], ..."""
        return self.trajectory.x[0]

    @property
    def y(self):
        """Measured outputs (K + 1, 2) of the first replicate: y1 [rad] (encoder), y2 [rad/s]."""
        return self.trajectory.y[0]

    @property
    def u_cmd(self):
        """Commanded control (K + 1,) of the first replicate, before saturation and dead zone."""
        return self.trajectory.u_cmd[0]

    @property
    def u(self):
        """Control applied to the plant (K + 1,) of the first replicate."""
        return self.trajectory.u[0]

    def to_pandas(self) -> pd.DataFrame:
        """Return the run as a table with units in the headers (as ``trajectories.csv``).

        A run with replicates gives its first (``replicate(i)`` the others).
        """
        return self.trajectory.lane(0).to_frame([self.name], self.u_unit)


class Trajectories(Mapping[str, RunTrajectory]):
    """The runs of an experiment by name, and all of them as one table (``to_pandas``)."""

    def __init__(self, result: Result) -> None:
        from servo_cli.kinds import registry

        u_unit = registry.paper(result.spec.paper).u_unit
        self._runs = {n: RunTrajectory(n, tr, u_unit) for n, tr in result.trajectories.items()}
        self._result = result

    def __getitem__(self, name: str) -> RunTrajectory:
        return self._runs[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._runs)

    def __len__(self) -> int:
        return len(self._runs)

    def to_pandas(self) -> pd.DataFrame:
        """Return every run in long format: ``run, t [s], x1 [rad], ...`` (``trajectories.csv``)."""
        from servo_cli.record.outputs import trajectory_frame

        return trajectory_frame(self._result)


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

        return metrics_frame(self._result.metrics, with_units=True)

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
            raise SpecError(f"{self.spec.id}: no run {run!r} among the spec's [[runs]] (an "
                            f"analysis's runs build their plants themselves; {known})")  # fmt: skip
        plant, _ = build_plant(self.spec, runs[run])
        linear = plant.linearised()
        if linear is None:
            raise SpecError(f"{self.spec.id}: run {run!r}: {type(plant).__name__} has no "
                            "linearisation about rest")  # fmt: skip
        A, B = linear
        states = list(plant.state_labels)
        return control.ss(A, B, np.eye(len(states)), np.zeros((len(states), 1)),
                          states=states, outputs=states,
                          inputs=[f"u [{self.trajectories[run].u_unit}]"], name=run)  # fmt: skip

    def write(self, folder: str | Path) -> list[Path]:
        """Write the files of ``servo run --out FOLDER`` and return their paths."""
        from servo_cli.record.outputs import write

        return write(self._result, Path(folder), datetime.now(UTC))

    def __repr__(self) -> str:
        counts = self.comparison["status"].value_counts().to_dict()
        return f"<RunResult {self.spec.id}: {counts}>"
