"""The toy paper's kinds: plant, controller, per-run metric, analysis and figure."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from servo_cli.kinds.context import Output
from servo_cli.kinds.kind import AnalysisKind, ControllerKind, FigureKind, PlantKind
from servo_cli.kinds.options import KindOptions
from servo_cli.numerics.compiled import njit
from servo_cli.numerics.rk4 import RHS_SIGNATURE, CompiledPlant, constants
from servo_cli.sim.simulate import Measurement


@njit(RHS_SIGNATURE, cache=True)
def _rhs(x, u, w, p, out):
    out[0] = 1.0
    out[1] = x[2]
    out[2] = -p[0] * x[2] + u


@dataclass(frozen=True)
class Integrator(CompiledPlant):
    """dz = 1 (a clock), dx1 = x2, dx2 = -k x2 + u: three states, the rig's two sensors on the
    last two and a third, ideal one on the clock.

    A core that took the first two states for the angle and the velocity would read the clock;
    one that knew two outputs would drop the third.
    """

    k: float
    nx: int = 3
    state_labels = ("z [s]", "x1 [rad]", "x2 [rad/s]")
    outputs = (
        Measurement("x1", "encoder"),
        Measurement("x2", "tachogenerator"),
        Measurement("z", "ideal"),  # a third sensor, declared here only: the clock read as is
    )

    def kernel(self):
        return _rhs, constants(self.k)


def plant(p):
    return Integrator(k=p["k"])


PLANT = PlantKind(plant)


class ConstantSpec(KindOptions):
    kind: Literal["toy_constant"]


@dataclass
class Constant:
    u0: float
    _n: int = field(default=1, init=False)

    def reset(self, n_runs):
        self._n = n_runs

    def __call__(self, t, y):
        return np.full(self._n, self.u0)

    def signals(self):
        return {}


def build(options, ctx):
    return Constant(u0=ctx.params["u0"])


def metrics(options, ctx, tr):
    return {"x1_final": float(tr.y[0, -1, 0])}  # what the encoder reads: the angle x1


def metric_names(options):
    return ("x1_final",)


CONSTANT = ControllerKind(
    options=ConstantSpec, build=build, metrics=metrics, metric_names=metric_names
)


class PeakOptions(KindOptions):
    kind: Literal["toy_peak"]
    run: str

    def runs_named(self):
        return [self.run]


def peak(options, ctx):
    tr = ctx.trajectories[options.run]
    return Output(metrics={"peak.x2": float(tr.x[0, :, 2].max())})


PEAK = AnalysisKind(options=PeakOptions, analyse=peak, metric_names=lambda options: ("peak.x2",))


def figure(result, plot):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    for name in plot.runs:
        ax.plot(result.trajectories[name].t, result.trajectories[name].x[0, :, 1], label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("x1 [rad]")
    ax.legend()
    return fig


ANGLE = FigureKind(figure)
