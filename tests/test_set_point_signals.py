"""paper A's set-point metrics read the measured outputs y and the applied control u
(``servo_cli.papers.gorczyca.kinds.controllers.set_point_metrics``; the definitions of
``servo_cli.papers.gorczyca.metrics``): the true state and the command do not enter."""

import numpy as np
import pytest

from servo_cli.kinds.context import context
from servo_cli.papers.gorczyca.kinds.controllers import set_point_metrics
from servo_cli.sim.simulate import Trajectory
from servo_cli.spec.loading import load, spec_path


def test_set_point_metrics_read_the_measured_angle_and_the_applied_control():
    # 3 s at rest: the encoder reads 1 % above the true angle x1 = x1f, and a command of 0.05
    # that the dead zone stops (u = 0): steady_err = 1 %, control_time = 0 s
    spec = load(spec_path("exp3"))
    run = spec.run("lin_t160")
    ctx = context(spec, run)
    x1f = ctx.params["x1f"]
    t = np.arange(301) * 0.01
    x = np.column_stack((np.full(t.size, x1f), np.zeros(t.size)))[None]
    y = x * np.array([1.01, 1.0])
    tr = Trajectory(t=t, x=x, y=y, u_cmd=np.full((1, t.size), 0.05), u=np.zeros((1, t.size)))
    out = set_point_metrics(run.controller, ctx, tr)
    assert out["steady_err"] == pytest.approx(1.0, rel=1e-12)
    assert out["control_time"] == 0.0
