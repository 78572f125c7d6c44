"""The one simulator: a continuous plant between samples, a discrete controller at the samples.

At each sample t_k = k ts the rig measures the state, the controller computes a command, the rig
saturates it and applies its dead zone, and the control is held constant (zero-order hold) while
the plant is integrated to t_{k+1} by the classical fourth-order Runge-Kutta method with
``substeps`` steps per sample (compiled: ``servo_cli.numerics.rk4.advance``). All runs of a batch
advance together, each on its own, so one call simulates one run or thousands and a run's result
does not depend on its batch.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from servo_cli.errors import SpecError
from servo_cli.numerics.rk4 import NO_INPUT, Integrator, RhsFunction, on_cores
from servo_cli.sim.effects import Rig

Array = NDArray[np.float64]


Sensor = Literal["encoder", "tachogenerator", "ideal"]
"""How the rig reads an output: the encoder (quantised, with the angle noise), the
tachogenerator (with the velocity noise), or an ideal sensor (the state itself)."""


@dataclass(frozen=True)
class Measurement:
    """A measured output of a plant: the state it reads, by the state's name, and its sensor.

    Attributes
    ----------
    state : str
        The name of the state read (``x1`` of the label ``x1 [rad]``).
    sensor : {"encoder", "tachogenerator", "ideal"}
        The rig's sensor on it (``servo_cli.sim.effects.Rig.measure``).
    """

    state: str
    sensor: Sensor


@runtime_checkable
class Plant(Protocol):
    """A continuous model: state rows ``x`` (angle, velocity, ...), one control per run.

    ``kernel()`` returns its compiled right-hand side and constants (``servo_cli.numerics.rk4``),
    which ``simulate`` integrates; ``rhs(x, u, w)`` evaluates the same code on arrays (``x`` of
    shape (N, nx), ``u`` and the external input ``w`` of shape (N,)). A plant that can carry an
    external load torque (``Rig.load_torque``) has ``takes_load = True``; one with a stability
    limit on the RK4 step has ``max_step`` [s].

    ``state_labels`` names each state with its unit, in the paper's symbols (``x1 [rad]``,
    ``theta [rad]``, ``I [A]``); ``measured`` gives the states the two sensors read: the encoder
    (quantised, with angle noise) and the tachogenerator (with velocity noise).
    """

    @property
    def nx(self) -> int:
        """Number of states (a read-only field of the frozen plant dataclasses)."""
        ...

    @property
    def state_labels(self) -> tuple[str, ...]:
        """Each state's name and unit, ``NAME [UNIT]``."""
        ...

    @property
    def outputs(self) -> tuple[Measurement, ...]:
        """The measured outputs, in the order of the rows ``y``."""
        ...

    @property
    def takes_load(self) -> bool:
        """Whether the plant carries the rig's load torque."""
        ...

    @property
    def max_step(self) -> float | None:
        """The largest stable RK4 step [s], or None."""
        ...

    def linearised(self) -> tuple[Array, Array] | None:
        """Return (A, B) of the model linearised about rest, or None."""
        ...

    def kernel(self) -> tuple[RhsFunction, Array]:
        """Return the compiled right-hand side (``servo_cli.numerics.rk4.RHS``) and its
        constants."""
        ...

    def integrator(self) -> Integrator:
        """Return the compiled integrator of one sample period
        (``servo_cli.numerics.rk4.Integrator``)."""
        ...

    def rhs(self, x: Array, u: Array, w: float | Array = 0.0) -> Array:
        """Return dx/dt for states ``x`` (N, nx), controls ``u`` (N,) and inputs ``w``."""
        ...


@runtime_checkable
class Controller(Protocol):
    """A sampled controller: ``reset(n_runs)`` before a simulation, then ``u = controller(t, y)``
    at each sample with the measured outputs ``y`` (N, n_outputs), in the order of the plant's
    ``outputs``; ``u`` has shape (N,). ``signals()`` returns its internal signals worth keeping
    (a reference, estimates), arrays (N, K + 1, ...) over the samples of the last run, or {}.
    """

    def reset(self, n_runs: int) -> None:
        """Clear the internal state for a simulation of ``n_runs`` runs."""
        ...

    def __call__(self, t: float, y: Array) -> Array:
        """Return the commanded control at time ``t`` for measurements ``y`` (N, n_outputs)."""
        ...

    def signals(self) -> dict[str, Array]:
        """Return the internal signals of the last simulation by name ({} for none)."""
        ...


@dataclass(frozen=True)
class Trajectory:
    """Sampled trajectories of N runs.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times, shape (K + 1,) [s].
    x : numpy.ndarray
        True plant states at the samples, shape (N, K + 1, nx).
    y : numpy.ndarray
        Measured outputs, shape (N, K + 1, n_outputs), in the order of the plant's ``outputs``.
    state_labels, output_labels : tuple of str
        Names and units of the states (the plant's) and of the outputs (``y1 [UNIT]``, ``y2
        [UNIT]``, ..., in the units of the states they read).
    u_cmd : numpy.ndarray
        Commanded control at each sample, shape (N, K + 1).
    u : numpy.ndarray
        Control applied to the plant on [t_k, t_{k+1}) after saturation and dead zone.
    """

    t: Array
    x: Array
    y: Array
    u_cmd: Array
    u: Array
    signals: dict[str, Array] = field(default_factory=dict)
    state_labels: tuple[str, ...] = ()
    output_labels: tuple[str, ...] = ()

    @property
    def n_runs(self) -> int:
        """Number of runs (lanes) in the batch."""
        return int(self.u.shape[0])

    def lanes(self, start: int, n: int) -> Trajectory:
        """Return runs ``start`` to ``start + n`` of the batch (signals included)."""
        sl = slice(start, start + n)
        return Trajectory(
            t=self.t,
            x=self.x[sl],
            y=self.y[sl],
            u_cmd=self.u_cmd[sl],
            u=self.u[sl],
            signals={k: v[sl] for k, v in self.signals.items()},
            state_labels=self.state_labels,
            output_labels=self.output_labels,
        )

    def lane(self, i: int) -> Trajectory:
        """Return run ``i`` of the batch as a one-run trajectory (signals included)."""
        return self.lanes(i, 1)

    def to_frame(self, run_names: list[str], u_unit: str = "-") -> pd.DataFrame:
        """Return a long-format table, one row per sample and run, units in the headers.

        ``u_unit`` is the unit of the control: ``-`` for paper A's scaled control, ``V`` for
        paper B's voltage.
        """
        n_runs, n_t = self.u.shape
        states = self.state_labels or tuple(f"x{i + 1}" for i in range(self.x.shape[2]))
        outputs = self.output_labels or tuple(f"y{i + 1}" for i in range(self.y.shape[2]))
        columns: dict[str, object] = {
            "run": np.repeat(run_names, n_t),
            "t [s]": np.tile(self.t, n_runs),
        }
        columns |= {label: self.x[:, :, i].ravel() for i, label in enumerate(states)}
        columns |= {label: self.y[:, :, i].ravel() for i, label in enumerate(outputs)}
        columns |= {f"u_cmd [{u_unit}]": self.u_cmd.ravel(), f"u [{u_unit}]": self.u.ravel()}
        return pd.DataFrame(columns)


def sample_times(ts: float, t_final: float) -> Array:
    """The sampling instants k ts, k = 0 .. round(t_final / ts), of a run."""
    return np.arange(round(t_final / ts) + 1, dtype=np.float64) * ts


def _rk4_step(plant: Plant, ts: float, substeps: int) -> float:
    """The RK4 step ts / substeps, or a ``SpecError`` if it is above the plant's stable step."""
    h = ts / substeps
    max_step = plant.max_step
    if max_step is not None and h > max_step:
        need = math.ceil(ts / max_step * (1.0 - 1e-12))
        raise SpecError(
            f"substeps = {substeps} gives RK4 steps of {1e3 * h:.3g} ms, above the "
            f"{1e3 * max_step:.3g} ms that keep RK4 stable on {type(plant).__name__}; "
            f"it needs substeps >= {need}"
        )
    return h


def simulate(
    plant: Plant,
    controller: Controller,
    rig: Rig,
    x0: Array,
    ts: float,
    t_final: float,
    rngs: list[np.random.Generator],
    substeps: int = 10,
    progress: Callable[[int, int], None] | None = None,
) -> Trajectory:
    """Simulate ``len(rngs)`` runs of a sampled control loop.

    Parameters
    ----------
    plant : Plant
        Continuous model, integrated between samples.
    controller : Controller
        Discrete controller, called once per sample with the measured outputs.
    rig : Rig
        Actuator and sensor effects.
    x0 : numpy.ndarray
        Initial state, shape (nx,) for all runs or (N, nx).
    ts : float
        Sample period [s].
    t_final : float
        Length of the run [s]; the last sample is at round(t_final / ts) ts.
    rngs : list of numpy.random.Generator
        One generator per run (its sensor noise).
    substeps : int
        Runge-Kutta steps per sample period.
    progress : callable, optional
        Told ``(k, K)``, the sample reached of K, a hundred times per simulation.
    """
    n_runs = len(rngs)
    t = sample_times(ts, t_final)
    n_steps = t.size - 1
    x = np.broadcast_to(np.asarray(x0, dtype=float), (n_runs, plant.nx)).copy()
    xs = np.empty((n_runs, n_steps + 1, plant.nx))
    names = [label.partition(" [")[0] for label in plant.state_labels]
    read = [names.index(out.state) for out in plant.outputs]
    sensors = tuple(out.sensor for out in plant.outputs)
    ys = np.empty((n_runs, n_steps + 1, len(read)))
    u_cmds = np.empty((n_runs, n_steps + 1))
    us = np.empty((n_runs, n_steps + 1))
    e = rig.noise_draws(rngs, n_steps + 1)
    load = rig.load_schedule(rngs, t_final)
    if load is not None and not plant.takes_load:
        raise SpecError(f"{type(plant).__name__} takes no load torque (rig.load_torque > 0)")
    h = _rk4_step(plant, ts, substeps)
    _, p = plant.kernel()
    levels, t_switch = NO_INPUT if load is None else (load.levels, load.t_switch)
    levels = np.ascontiguousarray(levels, dtype=np.float64)
    t_switch = np.ascontiguousarray(t_switch, dtype=np.float64)
    controller.reset(n_runs)
    every = max(n_steps // 100, 1)
    with on_cores(plant.integrator(), n_runs) as integrate:
        for k in range(n_steps + 1):
            y = rig.measure(x[:, read], sensors, e[:, k])
            u_cmd = controller(float(t[k]), y)
            u = rig.actuate(u_cmd)
            xs[:, k], ys[:, k], u_cmds[:, k], us[:, k] = x, y, u_cmd, u
            if k < n_steps:
                u = np.ascontiguousarray(u, dtype=np.float64)
                x = integrate(p, x, u, levels, t_switch, float(t[k]), h, substeps)
            if progress is not None and k % every == 0:
                progress(k, n_steps)
    signals = controller.signals()
    units = [label.partition("[")[2].rstrip("]") for label in plant.state_labels]
    outputs = tuple(f"y{i + 1} [{units[j]}]" for i, j in enumerate(read))
    return Trajectory(
        t=t,
        x=xs,
        y=ys,
        u_cmd=u_cmds,
        u=us,
        signals=signals,
        state_labels=tuple(plant.state_labels),
        output_labels=outputs,
    )
