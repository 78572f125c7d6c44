"""exp5's costs on the rig integrate the control that reaches the motor (after the saturation
and the dead zone), Eq. (10) of paper A with its Q = diag(50, 1) and R = 240: the fast tier's
one run of exp5 (3 s with its kernels compiled, 15 s compiling them; the reproduction tier
shares it)."""

import numpy as np
import pytest
from conftest import experiment


def test_exp5_rig_costs_integrate_the_applied_control():
    result = experiment("exp5")
    m, x1f = result.metrics, result.spec.param("x1f")
    for name in ("rig_lq", "rig_opt"):
        tr = result.trajectories[name]
        x1, x2, u = tr.x[0, :, 0], tr.x[0, :, 1], tr.u[0]
        assert np.abs(tr.u_cmd[0]).max() > np.abs(u).max()  # saturation and dead zone take theirs
        h = np.diff(tr.t)
        state = 0.5 * (50.0 * (x1 - x1f) ** 2 + x2**2)
        S = np.sum(h * (state[1:] + state[:-1]) / 2) + np.sum(h * 120.0 * u[:-1] ** 2)
        assert m[f"{name}.S"] == pytest.approx(S, rel=1e-12)
