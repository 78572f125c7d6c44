"""The laboratory rig between the controller and the plant.

Each effect is a small pure function; ``Rig`` composes them in the order of the real signal path:
controller command -> saturation (amplifier, |u| <= 1, Eq. 1 of paper A) -> dead zone (the
amplifier and motor do not move for small voltages) -> plant; plant -> incremental encoder
(quantised angle) and tachogenerator (velocity with Gaussian noise) -> controller.
Every random draw takes an explicit ``numpy.random.Generator``. Each field of ``Rig`` may be a
scalar or an array with one value per run (a batch of runs with different rigs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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
    """

    u_bound: float | Array = 1.0
    dead_zone: float | Array = 0.0
    encoder_step: float | Array = 0.0
    tach_noise_std: float | Array = 0.0
    angle_noise_std: float | Array = 0.0

    def actuate(self, u_cmd: Array) -> Array:
        """Return the control reaching the plant for the commanded ``u_cmd``."""
        return dead_zone(saturate(u_cmd, self.u_bound), self.dead_zone)

    def noise_draws(self, rngs: list[np.random.Generator], n_samples: int) -> Array:
        """Return standard-normal draws (len(rngs), n_samples, 2): angle and velocity noise.

        Each generator fills its own run's draws, so a run's noise does not depend on its batch;
        nothing is drawn when no noise is switched on.
        """
        if np.all(self.tach_noise_std == 0.0) and np.all(self.angle_noise_std == 0.0):
            return np.zeros((len(rngs), n_samples, 2))
        return np.stack([rng.standard_normal((n_samples, 2)) for rng in rngs])

    def measure(self, x: Array, e: Array) -> Array:
        """Return the measured ``(y1, y2)`` rows for states ``x`` (N, nx) and draws ``e`` (N, 2)."""
        y1 = add_noise(quantise(x[:, 0], self.encoder_step), self.angle_noise_std, e[:, 0])
        y2 = add_noise(x[:, 1], self.tach_noise_std, e[:, 1])
        return np.column_stack((y1, y2))
