"""Paper B's tracking numbers are measured on the true angle x, not on the encoder's reading y
(``tracking.tracking_metrics``, ``claims.per_seed_table``: "on the true angle"): a reading off by
a constant 0.1 rad changes none of them."""

from types import MappingProxyType

import numpy as np
import pytest

from servo_cli.kinds.context import AnalysisContext, context
from servo_cli.papers.mirsalim.analyses.claims import per_seed_table
from servo_cli.papers.mirsalim.analyses.tracking import tracking_metrics
from servo_cli.papers.mirsalim.kinds.analyses import PairedClaimsOptions
from servo_cli.sim.simulate import Trajectory
from servo_cli.spec.loading import load, spec_path


def _pulse_run() -> Trajectory:
    """8 s of a +-pi/2 pulse of period 4 s, the angle following 0.2 s late, read 0.1 rad high."""
    t = np.arange(801) * 0.01
    u_c = np.where((t // 2.0) % 2.0 == 0.0, np.pi / 2, -np.pi / 2)
    x = np.concatenate((np.zeros(20), u_c[:-20]))
    states = np.column_stack((x, np.zeros_like(x), np.zeros_like(x)))[None]
    y = np.column_stack((x + 0.1, np.zeros_like(x)))[None]
    zero = np.zeros((1, t.size))
    return Trajectory(
        t=t,
        x=states,
        y=y,
        u_cmd=zero,
        u=zero,
        signals={"u_c": u_c[None], "q": np.ones((1, t.size, 6))},
    )


def _rms_from(tr: Trajectory, t_from: float) -> float:
    late = tr.t >= t_from - 1e-9
    return float(np.sqrt(np.mean((tr.x[0, late, 0] - tr.signals["u_c"][0, late]) ** 2)))


def test_tracking_metrics_read_the_true_angle():
    spec = load(spec_path("exp8"))
    run = spec.runs[0]
    tr = _pulse_run()
    out = tracking_metrics(run.controller, context(spec, run), tr)
    assert out["rms_error"] == pytest.approx(_rms_from(tr, spec.param("pulse_period")), rel=1e-12)


def test_the_claims_read_the_true_angle():
    spec = load(spec_path("exp9"))
    tr = _pulse_run()
    names = [
        f"{law}_{cond}{s}"
        for law in ("mv", "pp")
        for cond in ("clean", "noise", "load")
        for s in ("", "_fast")
    ]
    ctx = AnalysisContext(
        spec=spec,
        params=MappingProxyType(spec.params_of("B")),
        trajectories=MappingProxyType(dict.fromkeys(names, tr)),
        metrics=MappingProxyType({}),
    )
    table = per_seed_table(PairedClaimsOptions(kind="paired_claims"), ctx)
    t_from = spec.metric_settings("self_tuner")["t_from"] or spec.param("pulse_period")
    assert len(table) == 12
    assert table["rms_error"].to_numpy() == pytest.approx(_rms_from(tr, t_from), rel=1e-12)
    assert (table["dev_rms"] == 0.0).all()
