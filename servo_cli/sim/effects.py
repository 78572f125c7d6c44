"""The laboratory rig between the controller and the plant.

Each effect is a small pure function; ``Rig`` composes them in the order of the real signal path:
controller command -> saturation (amplifier, |u| <= 1, Eq. 1 of paper A) -> dead zone (the
amplifier and motor do not move for small voltages) -> plant, with an optional random load
torque on the shaft; plant -> incremental encoder (quantised angle) and tachogenerator
(velocity with Gaussian noise) -> controller.
Every random draw takes an explicit ``numpy.random.Generator``. Each field of ``Rig`` may be a
scalar or an array with one value per run (a batch of runs with different rigs).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from servo_cli.sim.simulate import Sensor

Array = NDArray[np.float64]


def saturate(u: Array, bound: float | Array) -> Array:
    """Clip ``u`` to ``[-bound, bound]`` (the amplifier's saturation, Eq. (1) of paper A)."""
    return np.clip(u, -bound, bound)


def dead_zone(u: Array, width: float | Array) -> Array:
    """Return 0 inside ``|u| <= width`` and ``u - width sgn(u)`` outside.

    The standard continuous dead zone: a command must exceed ``width`` before anything moves,
    and the full command ``|u| = 1`` delivers ``1 - width``. ``width = 0`` switches it off.
    ``width`` may hold one value per run.
    """
    if np.all(width == 0.0):
        return u
    return np.sign(u) * np.maximum(np.abs(u) - width, 0.0)


def quantise(x: Array, step: float | Array) -> Array:
    """Round ``x`` down to a whole number of encoder increments of size ``step``.

    An incremental encoder counts whole increments, so the reading is ``floor(x / step) * step``
    (a bias of half a step on average, never more than one step). ``step = 0`` switches it off;
    ``step`` may hold one value per run.
    """
    if np.all(step == 0.0):
        return x
    if np.all(step > 0.0):
        return np.floor(x / step) * step
    safe = np.where(step > 0.0, step, 1.0)
    return np.where(step > 0.0, np.floor(x / safe) * safe, x)


def add_noise(x: Array, std: float | Array, e: Array) -> Array:
    """Add Gaussian noise ``std * e`` to ``x``; ``e`` holds standard-normal draws.

    The draws are made beforehand, one stream per run (``Rig.noise_draws``), so a run's noise
    does not depend on which other runs share its batch. ``std = 0`` switches the noise off.
    """
    if np.all(std == 0.0):
        return x
    return x + std * e


@dataclass(frozen=True)
class LoadSchedule:
    """A piecewise-constant load torque, one level sequence per run.

    The torque on run i is ``levels[i, j]`` on ``[t_switch[j-1], t_switch[j])`` (with
    ``t_switch[-1] = -inf`` and ``t_switch[M] = +inf``).

    Attributes
    ----------
    t_switch : numpy.ndarray
        Increasing switch times, shape (M,) [s].
    levels : numpy.ndarray
        Torque levels, shape (N, M + 1) [N m].
    """

    t_switch: Array
    levels: Array

    def at(self, t: float) -> Array:
        """Return the torque of every run at time ``t`` [N m], shape (N,)."""
        return self.levels[:, int(np.searchsorted(self.t_switch, t, side="right"))]


@dataclass(frozen=True)
class Rig:
    """The rig's imperfections, as set in a spec's ``[rig]`` section.

    Attributes
    ----------
    u_bound : float
        Saturation bound of the scaled control, |u| <= u_bound (paper A, Eq. 1).
    dead_zone : float
        Dead-zone half-width in scaled control units; 0 switches it off.
    encoder_step : float
        Angle increment of the encoder [rad] (2 pi / counts per revolution); 0 switches it off.
    tach_noise_std : float
        Standard deviation of the tachogenerator noise [rad/s]; 0 switches it off.
    angle_noise_std : float
        Standard deviation of noise on the angle reading, after the encoder [rad] (paper B's
        "environmental noise" on the measured output); 0 switches it off.
    load_torque : float
        Amplitude of a random load torque on the shaft [N m] (paper B's load disturbance): a new
        level, uniform in [-load_torque, load_torque], every ``load_interval`` seconds from
        ``load_interval + load_offset`` on; 0 switches it off.
    load_interval, load_offset : float
        Seconds between level changes, and the shift of the switch times (off the sampling
        grid: changes asynchronous with the controller).
    """

    u_bound: float | Array = 1.0
    dead_zone: float | Array = 0.0
    encoder_step: float | Array = 0.0
    tach_noise_std: float | Array = 0.0
    angle_noise_std: float | Array = 0.0
    load_torque: float | Array = 0.0
    load_interval: float = 0.5
    load_offset: float = 0.0

    def actuate(self, u_cmd: Array) -> Array:
        """Return the control reaching the plant for the commanded ``u_cmd``."""
        return dead_zone(saturate(u_cmd, self.u_bound), self.dead_zone)

    def noise_draws(self, rngs: list[np.random.Generator], n_samples: int) -> Array:
        """Return standard-normal draws (len(rngs), n_samples, 2): angle and velocity noise.

        Each generator fills its own run's draws, and only if that run has noise switched on, so
        a run's draws (and what its generator draws next, a load torque) do not depend on its
        batch; the other runs get zeros.
        """
        n = len(rngs)
        noisy = (np.broadcast_to(self.tach_noise_std, (n,)) != 0.0) | (
            np.broadcast_to(self.angle_noise_std, (n,)) != 0.0
        )
        out = np.zeros((n, n_samples, 2))
        for i in np.flatnonzero(noisy):
            out[i] = rngs[i].standard_normal((n_samples, 2))
        return out

    def load_schedule(self, rngs: list[np.random.Generator], t_final: float) -> LoadSchedule | None:
        """Return the load torque of each run, drawn from its generator after its noise draws.

        ``None`` when no run has a load torque. Each run's levels come from its own generator
        (``rng.uniform(-1, 1)`` scaled by its ``load_torque``), so they do not depend on the batch.
        """
        if np.all(self.load_torque == 0.0):
            return None
        t_switch = np.arange(self.load_interval, t_final, self.load_interval) + self.load_offset
        unit = np.stack([rng.uniform(-1.0, 1.0, len(t_switch) + 1) for rng in rngs])
        amplitude = np.broadcast_to(np.asarray(self.load_torque, dtype=float), (len(rngs),))
        return LoadSchedule(t_switch=t_switch, levels=amplitude[:, None] * unit)

    def measure(self, x: Array, sensors: tuple[Sensor, ...], e: Array) -> Array:
        """Return the measured rows (N, n_outputs) of the read states ``x`` (N, n_outputs).

        Column i is read by ``sensors[i]``: the encoder (quantised, then the angle noise, draw
        ``e[:, 0]``), the tachogenerator (the velocity noise, draw ``e[:, 1]``) or an ideal
        sensor (the state itself). The rig has one source of each noise, so two outputs on one
        kind of sensor read the same draw.
        """
        columns = []
        for i, sensor in enumerate(sensors):
            if sensor == "encoder":
                read = quantise(x[:, i], self.encoder_step)
                columns.append(add_noise(read, self.angle_noise_std, e[:, 0]))
            elif sensor == "tachogenerator":
                columns.append(add_noise(x[:, i], self.tach_noise_std, e[:, 1]))
            else:
                columns.append(x[:, i])
        return np.column_stack(columns)
