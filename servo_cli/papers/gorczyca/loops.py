"""Paper A's plant and controller kinds: builders and per-run metrics
(``servo_cli.kinds.registry``).

The plant kinds are the linear model (Eqs. 2-3) and the nonlinear model (Eqs. 15-16) as nominal
models with ideal measurements (``linear``, ``nonlinear``), and the nonlinear model behind the
rig's effects (``rig``). The controller kinds are the open-loop bang-bang schedule (Sec. 3.3)
and the switching-curve regulator of Eq. (14) with its time-suboptimal variant (Sec. 3.1).
"""

from __future__ import annotations

from collections.abc import Mapping

from servo_cli.kinds.context import RunContext
from servo_cli.papers.gorczyca.controllers import OpenLoopBangBang, SwitchingCurveRegulator
from servo_cli.papers.gorczyca.kinds import BangBangSpec, SwitchingCurveSpec
from servo_cli.papers.gorczyca.metrics import run_metrics
from servo_cli.papers.gorczyca.plants import (
    LinearServo,
    NonlinearServo,
    linear_model,
    nonlinear_model,
)
from servo_cli.sim.simulate import Trajectory


def linear_plant(p: Mapping[str, float]) -> LinearServo:
    """Plant kind ``linear``: Eqs. (2)-(3)."""
    return linear_model(p)


def nonlinear_plant(p: Mapping[str, float]) -> NonlinearServo:
    """Plant kinds ``nonlinear`` and ``rig``: Eqs. (15)-(16) with the corrected Table 1."""
    return nonlinear_model(p)


def bang_bang(options: BangBangSpec, ctx: RunContext) -> OpenLoopBangBang:
    """Controller kind ``bang_bang``: +1 on [0, t1), -1 on [t1, T), 0 afterwards."""
    return OpenLoopBangBang(t1=options.t1, T=options.T)


def switching_curve(options: SwitchingCurveSpec, ctx: RunContext) -> SwitchingCurveRegulator:
    """Controller kind ``switching_curve``: Eq. (14) on the linear model, with ``M`` Sec. 3.1."""
    lin = linear_model(ctx.params)
    return SwitchingCurveRegulator(a=lin.a, b=lin.b, x1f=ctx.params["x1f"],
                                   x2f=ctx.params["x2f"], M=options.M,
                                   decay=options.decay)  # fmt: skip


def set_point_metrics(
    options: BangBangSpec | SwitchingCurveSpec, ctx: RunContext, tr: Trajectory
) -> dict[str, float]:
    """Per-run metrics of a rest-to-rest run to x1f (``metrics.run_metrics``)."""
    s = ctx.settings
    T = options.T if isinstance(options, BangBangSpec) else None
    return run_metrics(tr.t, tr.y[0], tr.u[0], ctx.params["x1f"], ctx.params["x2f"],
                       s["u_off"], s["band_x1"], s["band_x2"], T)  # fmt: skip
