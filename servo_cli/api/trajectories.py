"""The trajectories of a ``RunResult``: each run by name, its replicates, tables and plots.

``servo_cli.run(...).trajectories`` is a ``Trajectories`` (a mapping of run names to
``RunTrajectory``); the arrays are the simulator's (``Trajectory``: N replicates of K + 1
samples) without the replicate dimension, one row per sample.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from servo_cli.kinds.context import Result
    from servo_cli.sim.simulate import Trajectory


@dataclass(frozen=True, repr=False)
class RunTrajectory:
    """One run's sampled trajectory: arrays of its first replicate, and a table.

    The arrays have one row per sample: ``x`` is (K + 1, number of states), ``y`` is
    (K + 1, number of outputs), ``t``, ``u_cmd`` and ``u`` are (K + 1,); ``labels`` names each
    column. python-control orders a response the other way, (signal, time): ``to_control``
    returns one. ``replicate(i)`` gives the other replicates of a run with noise seeds.
    """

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
        return {
            "t": "t [s]",
            "x": list(tr.state_labels),
            "y": list(tr.output_labels),
            "u_cmd": f"u_cmd [{self.u_unit}]",
            "u": f"u [{self.u_unit}]",
        }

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
        """Return replicate ``i`` of the run (0 is what ``.x``, ``.y``, ``.u`` show).

        ``i`` counts as a Python index: ``-1`` is the last replicate.

        Raises
        ------
        IndexError
            ``i`` is not in ``-replicates <= i < replicates``.
        """
        n = self.replicates
        if not -n <= i < n:
            raise IndexError(
                f"{self.name} has {n} replicate{'s' if n != 1 else ''}: "
                f"replicate(i) takes 0 <= i < {n} (or {-n} <= i < 0); got {i}"
            )
        return RunTrajectory(f"{self.name}[{i % n}]", self.trajectory.lane(i % n), self.u_unit)

    @property
    def x(self):
        """True states of the first replicate, (K + 1, number of states): one row per sample,
        one column per state (``labels["x"]``: x1 [rad], x2 [rad/s], ...)."""
        return self.trajectory.x[0]

    @property
    def y(self):
        """Measured outputs of the first replicate, (K + 1, number of outputs): one row per
        sample, one column per sensor (``labels["y"]``: y1 [rad] the encoder, ...)."""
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

    def to_control(self) -> Any:
        """Return the first replicate as a python-control ``TimeResponseData``.

        python-control's order, (signal, time): ``.states`` is ``x.T``, ``.outputs`` is
        ``y.T``, ``.inputs`` the applied control ``u``; the signals carry their names and
        units. Needs python-control (``pip install control``).
        """
        try:
            import control
        except ImportError:
            raise ImportError("to_control needs python-control: pip install control") from None
        tr = self.trajectory
        return control.TimeResponseData(
            self.t,
            self.y.T,
            states=self.x.T,
            inputs=self.u,
            output_labels=list(tr.output_labels),
            state_labels=list(tr.state_labels),
            input_labels=[f"u [{self.u_unit}]"],
            sysname=self.name,
        )

    def __repr__(self) -> str:
        n, tr = self.replicates, self.trajectory
        x = f"x {self.x.shape}: {', '.join(tr.state_labels)}"
        y = f"y {self.y.shape}: {', '.join(tr.output_labels)}"
        return (
            f"<RunTrajectory {self.name}: {self.t.size} samples, {n} replicate"
            f"{'s' if n != 1 else ''}; {x}; {y}; u_cmd, u {self.u.shape} [{self.u_unit}]>"
        )


class Trajectories(Mapping[str, RunTrajectory]):
    """The runs of an experiment by name, and all of them as one table (``to_pandas``).

    A name that is no run raises ``KeyError`` naming the runs and the nearest.
    """

    def __init__(self, result: Result) -> None:
        self._runs = {
            n: RunTrajectory(n, tr, result.u_unit) for n, tr in result.trajectories.items()
        }
        self._result = result

    def __getitem__(self, name: str) -> RunTrajectory:
        if name in self._runs:
            return self._runs[name]
        near = difflib.get_close_matches(str(name), list(self._runs), n=1, cutoff=0.5)
        hint = f"did you mean {near[0]!r}?; " if near else ""
        raise KeyError(
            f"no run {name!r} in {self._result.spec.id} ({hint}runs: {', '.join(self._runs)})"
        )

    def __iter__(self) -> Iterator[str]:
        return iter(self._runs)

    def __len__(self) -> int:
        return len(self._runs)

    def to_pandas(self) -> pd.DataFrame:
        """Return every run in long format: ``run, t [s], x1 [rad], ...`` (``trajectories.csv``)."""
        from servo_cli.record.outputs import trajectory_frame

        return trajectory_frame(self._result)

    def __repr__(self) -> str:
        return (
            f"<Trajectories of {self._result.spec.id}: {len(self)} runs: {', '.join(self._runs)}>"
        )
