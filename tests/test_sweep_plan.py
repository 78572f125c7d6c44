"""A sweep plan's bookkeeping: its time estimate in closed form, its key, its summary's order
(servo_cli.record.sweeps), and the verdict's boundaries (servo_cli.spec.placeholders.verdict)."""

import pandas as pd
import pytest

from servo_cli.record.budget import LANE_STEPS_PER_S, PER_SAMPLE_S, PER_SUBSTEP_S
from servo_cli.record.sweeps import (
    Vary,
    estimate_seconds,
    make_plan,
    summarise,
)
from servo_cli.spec.loading import read, spec_path
from servo_cli.spec.placeholders import verdict

EXP4 = spec_path("exp4")


def _plan(vary, seeds=2, batch_size=4, overrides=("t_final=3.0",)):
    return make_plan(read(EXP4), str(EXP4), list(overrides), [vary], seeds, batch_size)


def test_the_time_estimate_is_its_closed_form():
    # 3 values x 2 seeds = 6 points in batches of 4: two batches, the second of 2 points.
    # A rig field shares one simulation per batch; t_final gives every point its own.
    shared, alone = _plan("rig.dead_zone=0:0.04:3"), _plan("t_final=3:5:3")
    assert len(shared.points) == len(alone.points) == 6
    samples, substeps = 300, 4
    steps = samples * substeps
    one = samples * PER_SAMPLE_S + steps * PER_SUBSTEP_S  # one simulation, whatever its width
    for batches, points in ((1, 4), (2, 6), (5, 6)):  # at most the points there are
        want = batches * one + points * steps / LANE_STEPS_PER_S
        assert estimate_seconds(shared, samples, substeps, batches) == pytest.approx(want)
        want = points * one + points * steps / LANE_STEPS_PER_S
        assert estimate_seconds(alone, samples, substeps, batches) == pytest.approx(want)
    plant = _plan("runs.optimal.plant=rig,nonlinear")
    assert estimate_seconds(plant, samples, substeps, 1) == pytest.approx(
        4 * one + 4 * steps / LANE_STEPS_PER_S
    )


def test_the_estimate_of_exp8s_sweep_is_seconds_not_half_a_minute():
    # issue 30: 3 points of exp8 (its three runs: 3,600 samples a point at 60 substeps, one
    # batch; what servo sweep passes) took 1.5 s; the old per-step constant said "about 27 s".
    # Within a factor of 4 of what was measured.
    from servo_cli.spec.loading import read as read_spec

    plan = make_plan(read_spec(spec_path("exp8")), "exp8", [], ["rig.dead_zone=0:0.05:3"], 1, 64)
    samples, substeps = 3600, 60
    assert 1.5 / 4 <= estimate_seconds(plan, samples, substeps, 1) <= 1.5 * 4


def test_the_key_names_the_sweep_and_nothing_else():
    a = _plan("rig.dead_zone=0:0.04:3")
    assert a.key() == _plan("rig.dead_zone=0:0.04:3").key()  # the same sweep, the same key
    others = [
        _plan("rig.dead_zone=0:0.04:4"),
        _plan("rig.dead_zone=0:0.04:3", seeds=3),
        _plan("rig.dead_zone=0:0.04:3", batch_size=5),
        _plan("rig.dead_zone=0:0.04:3", overrides=("t_final=4.0",)),
    ]
    assert len({a.key(), *(p.key() for p in others)}) == 5
    # the spec data in another key order is the same sweep (sorted keys)
    data = read(EXP4)
    turned = dict(reversed(list(data.items())))
    b = make_plan(turned, str(EXP4), ["t_final=3.0"], ["rig.dead_zone=0:0.04:3"], 2, 4)
    assert list(turned) != list(data) and b.key() == a.key()


def test_the_summary_is_in_the_order_of_the_grid_whatever_the_order_of_the_rows():
    rows = pd.DataFrame(
        [
            {"a": a, "run": r, "seed": s, "point": 0, "m": a + s}
            for a in (3.0, 1.0, 2.0)
            for r in ("q", "p")
            for s in (1, 0)
        ]
    )
    summary = summarise(rows, (Vary("a", (1.0, 2.0, 3.0)),))
    assert list(zip(summary["a"], summary["run"], strict=True)) == [
        (1.0, "p"),
        (1.0, "q"),
        (2.0, "p"),
        (2.0, "q"),
        (3.0, "p"),
        (3.0, "q"),
    ]
    assert list(summary["m.mean"]) == [1.5, 1.5, 2.5, 2.5, 3.5, 3.5]


@pytest.mark.parametrize(
    ("t", "effect", "code"),
    [
        (-2.0, 0.05, 1.0),  # t at -z, effect at the margin: holds (both bounds included)
        (-2.0, 0.0499, 0.5),  # the claim's way, below the margin
        (2.0, -0.05, -1.0),  # t at +z, effect at minus the margin: the opposite
        (2.0, -0.0499, -0.5),  # the other way, within the margin
        (1.999, 1.0, 0.0),  # inside the threshold: no difference, whatever the effect
        (float("nan"), 1.0, 0.0),
    ],
)
def test_the_verdict_at_its_boundaries(t, effect, code):
    assert verdict(t, effect, z=2.0, margin=0.05) == code


def test_a_builtin_plan_is_the_sweep_servo_sweep_name_runs_and_results_sweeps_holds():
    # servo sweep NAME: the spec file as the source, --batch-size at its default; the key
    # and batch count those give are the ones the committed results/sweeps/NAME/sweep.json
    # records (a plan of another batch size would rerun every batch)
    import inspect
    import json

    from servo_cli.cli.sweep import sweep
    from servo_cli.defaults import results_dir, sweeps_dir
    from servo_cli.record.sweeps import builtin_plan
    from servo_cli.spec.loading import load_sweep

    default = inspect.signature(sweep).parameters["batch_size"].default
    names = sorted(p.stem for p in sweeps_dir().glob("*.toml"))
    assert len(names) == 7
    for name in (n for n in names if n != "exp3_encoder"):  # its 484 points validate in 10 s
        plan = builtin_plan(name)
        record = json.loads((results_dir() / "sweeps" / name / "sweep.json").read_text())
        assert (plan.key(), plan.n_batches) == (record["key"], record["n_batches"]), name
        assert plan.source == str(spec_path(load_sweep(name).experiment))
        assert plan.batch_size == default == 64
