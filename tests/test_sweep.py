"""Sweeps: batched points equal single runs, batching and workers do not change results."""

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.record import runner
from servo_cli.record.sweeps import Vary, iter_batches, make_plan, run_batch, summarise
from servo_cli.sim.resolve import generators, resolve_run, seed_sequences
from servo_cli.spec.loading import read, spec_path

EXP4 = spec_path("exp4")
SHORT = ["t_final=3.0"]  # keeps the tests quick; the physics is the same


def _plan(batch_size, seeds=2, varies=("rig.dead_zone=0:0.04:3",)):
    return make_plan(read(EXP4), str(EXP4), SHORT, list(varies), seeds, batch_size)


def _all(plan, **kw):
    frames = dict(iter_batches(plan, list(range(plan.n_batches)), **kw))
    return pd.concat([frames[b] for b in range(plan.n_batches)], ignore_index=True)


def test_each_batched_point_equals_the_single_run_simulator():
    # point (dead_zone = 0.02, seed index 1) against runner.simulate_run with the same spec and
    # the same generator: the batch stacks parameters into arrays, nothing else changes
    plan = _plan(batch_size=6)
    rows = run_batch(plan, 0)
    spec = plan.spec_of((0.02,))
    for run in spec.runs:
        tr = runner.simulate_run(spec, run, generators(seed_sequences(spec, run, 1)))
        expected = resolve_run(spec, run).measure(tr)
        got = rows[(rows["rig.dead_zone"] == 0.02) & (rows.seed == 1) & (rows.run == run.name)]
        assert len(got) == 1
        for key, value in expected.items():
            np.testing.assert_allclose(
                got.iloc[0][key], value, rtol=1e-12, atol=1e-12, err_msg=f"{run.name}.{key}"
            )


@pytest.mark.parametrize(
    "vary",
    [
        "ts=0.01:0.02:2",  # the sampling grid
        "t_final=2.4:2.5:2",  # the run length
        "substeps=5:10:2",  # the integrator
        "runs.optimal.controller.T=2.2:2.3:2",  # a horizon
        "runs.optimal.controller.t1=1.6:1.64:2",  # a switching time
        "runs.suboptimal.controller.M=0.05:0.15:2",  # a regulator's band
        "rig.dead_zone=0:0.04:2",  # the rig
        "rig.encoder_counts=1000:2000:2",
        "params.c=2.9:3.1:2",  # the plant's parameters
        "params.x1f=3.0:3.5:2",  # the target
        "metrics.u_off=0.01:0.05:2",  # a metric's definition
    ],
)
def test_every_sweepable_field_gives_each_point_its_single_run(vary):
    # one batch holds both grid points and two seeds; each point must equal the single run of
    # its own spec (a batch once gave every point the first point's ts and t_final)
    only = ["suboptimal"] if "suboptimal" in vary else ["optimal"]
    plan = make_plan(read(EXP4), str(EXP4), ["t_final=2.5"], [vary], 2, 4, only)
    rows = run_batch(plan, 0)
    assert len(set(rows.point)) == 4
    for values, seed_index in plan.points:
        spec = plan.spec_of(values)
        for run in spec.runs:
            if run.name not in only:
                continue
            tr = runner.simulate_run(spec, run, generators(seed_sequences(spec, run, seed_index)))
            expected = resolve_run(spec, run).measure(tr)
            key = plan.varies[0].path
            got = rows[
                (rows[key] == values[0]) & (rows.seed == seed_index) & (rows.run == run.name)
            ]
            assert len(got) == 1
            for name, value in expected.items():
                np.testing.assert_allclose(
                    got.iloc[0][name],
                    value,
                    rtol=1e-12,
                    atol=1e-12,
                    err_msg=f"{vary}: {run.name}.{name}",
                )


@pytest.mark.parametrize("plants", [("rig", "nonlinear"), ("linear", "nonlinear")])
def test_a_list_of_plants_sweeps_each_as_its_single_run(plants):
    # a categorical field: the rig and the nominal model in one sweep, each equal to its run;
    # the linear and the nonlinear model are different classes (one simulation each)
    plan = make_plan(
        read(EXP4),
        str(EXP4),
        ["t_final=2.5"],
        [f"runs.optimal.plant={','.join(plants)}"],
        1,
        2,
        ["optimal"],
    )
    rows = run_batch(plan, 0)
    for plant in plants:
        spec = plan.spec_of((plant,))
        run = spec.runs[0]
        expected = resolve_run(spec, run).measure(
            runner.simulate_run(spec, run, generators(seed_sequences(spec, run, 0)))
        )
        got = rows[rows["runs.optimal.plant"] == plant].iloc[0]
        assert got["x1_final"] == pytest.approx(expected["x1_final"], rel=1e-12)
    assert rows["x1_final"].nunique() == 2


def test_batch_size_does_not_change_the_results():
    varies = ("rig.dead_zone=0:0.04:2",)
    a = _all(_plan(batch_size=1, varies=varies))
    b = _all(_plan(batch_size=3, varies=varies))
    pd.testing.assert_frame_equal(a, b, rtol=1e-12, atol=1e-12)


def test_seeds_matter_only_through_noise():
    rows = _all(_plan(batch_size=6))
    opt = rows[rows.run == "optimal"].groupby("rig.dead_zone")
    # the seeds change the tachogenerator reading at T, but in the open loop the noise never
    # reaches the motor, so the encoder angle at T is the same for every seed
    assert opt["x2_T"].nunique().min() == 2
    assert opt["x1_T"].nunique().max() == 1


def test_summary_statistics():
    rows = _all(_plan(batch_size=6, seeds=3))
    summary = summarise(rows, _plan(6, 3).varies)
    one = summary[(summary["rig.dead_zone"] == 0.0) & (summary.run == "suboptimal")].iloc[0]
    values = rows[(rows["rig.dead_zone"] == 0.0) & (rows.run == "suboptimal")]["x1_final"]
    assert one["n"] == 3
    assert one["x1_final.mean"] == pytest.approx(values.mean())
    assert one["x1_final.std"] == pytest.approx(values.std(ddof=1))
    assert one["x1_final.q50"] == pytest.approx(values.median())


def test_local_cluster_gives_the_in_process_results():
    pytest.importorskip("dask.distributed")
    plan = _plan(batch_size=2, varies=("rig.dead_zone=0:0.04:2",))
    pd.testing.assert_frame_equal(_all(plan), _all(plan, workers=2), rtol=0, atol=0)


def test_cli_sweep_writes_tables_and_plot_and_resumes(tmp_path):
    args = [
        "sweep",
        "exp3",
        "--vary",
        "rig.dead_zone=0.01:0.03:3",
        "--seeds",
        "2",
        "--out",
        str(tmp_path),
        "--batch-size",
        "2",
        "--set",
        "t_final=2.5",
        "--metric",
        "rel_err_T",
    ]
    cli = CliRunner()
    result = cli.invoke(app, args)
    assert result.exit_code == 0, result.output
    for name in ("runs.csv", "summary.csv", "rel_err_T.png", "sweep.json"):
        assert (tmp_path / name).is_file(), name
    rows = pd.read_csv(tmp_path / "runs.csv")
    assert len(rows) == 3 * 2 * 6  # grid x seeds x runs of exp3
    # not a terminal: a line per finished batch instead of a progress bar
    assert [ln.split(",")[0] for ln in result.output.splitlines() if "done (" in ln] == [
        f"sweep exp3: batch {b} done ({b + 1}/3)" for b in range(3)
    ]
    # a plot the sweep no longer draws (an earlier definition's, listed in sweep.json as servo
    # wrote it) does not stay beside the new ones
    (tmp_path / "old_metric.png").write_bytes(b"")
    marker = json.loads((tmp_path / "sweep.json").read_text())
    marker["files"].append("old_metric.png")
    (tmp_path / "sweep.json").write_text(json.dumps(marker))
    # remove one finished batch: the rerun recomputes only that one and gives the same table
    (tmp_path / "batches" / "batch_00001.csv").unlink()
    result = cli.invoke(app, args)
    assert result.exit_code == 0 and "(2 batches reused)" in result.output
    pd.testing.assert_frame_equal(rows, pd.read_csv(tmp_path / "runs.csv"))
    assert not (tmp_path / "old_metric.png").exists() and (tmp_path / "rel_err_T.png").is_file()
    # a plot of the user's, which sweep.json does not list, stops the sweep and stays
    (tmp_path / "mine.png").write_bytes(b"mine")
    result = cli.invoke(app, args)
    assert result.exit_code == 2 and "mine.png" in result.output
    assert (tmp_path / "mine.png").read_bytes() == b"mine"


def test_a_spec_without_runs_is_run_whole_at_each_point():
    # exp6 (paper B) does all its work in analyses: each point is a whole experiment, seeded
    # from SeedSequence(seed, spawn_key=(s,)), and records every metric of the experiment
    exp6 = spec_path("exp6")
    plan = make_plan(
        read(exp6), str(exp6), [], ["analyses.discrete_models.input_voltage=2:3:2"], 1, 2
    )
    rows = run_batch(plan, 0)
    assert len(rows) == 2 and set(rows.run) == {"exp6"}
    spec = plan.spec_of((3.0,))
    seed = int(np.random.SeedSequence(spec.seed, spawn_key=(0,)).generate_state(1)[0])
    alone = runner.run(spec.model_copy(update={"seed": seed})).metrics
    got = rows[rows["analyses.discrete_models.input_voltage"] == 3.0].iloc[0]
    for key, value in alone.items():
        np.testing.assert_allclose(got[key], value, rtol=1e-12, err_msg=key)


def test_a_self_tuner_sweep_is_batched_and_each_point_is_its_single_run():
    # paper B's closed loops are runs now: exp8's self-tuner over the rig's dead zone and two
    # seeds in one batch (one simulation per run), each point equal to its own single run
    exp8 = spec_path("exp8")
    plan = make_plan(
        read(exp8),
        str(exp8),
        ["t_final=3.0", "metrics.t_from=2.0"],
        ["rig.dead_zone=0:0.05:2"],
        2,
        4,
        ["mv"],
    )
    assert plan.n_batches == 1
    rows = run_batch(plan, 0)
    assert len(rows) == 4
    for values, seed_index in plan.points:
        spec = plan.spec_of(values)
        run = spec.runs[0]
        tr = runner.simulate_run(spec, run, generators(seed_sequences(spec, run, seed_index)))
        expected = resolve_run(spec, run).measure(tr)
        got = rows[(rows["rig.dead_zone"] == values[0]) & (rows.seed == seed_index)].iloc[0]
        for name, value in expected.items():
            np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=1e-12, err_msg=name)
    # the dead zone moves the response: the two grid values differ
    assert rows.groupby("rig.dead_zone")["rms_error"].mean().diff().abs().iloc[-1] > 0


def test_summary_quantiles_interpolate_linearly_between_order_statistics():
    # Hyndman & Fan's type 7 (numpy's and pandas' default): q_p of 0, 1, 2, 3 is 3 p
    rows = pd.DataFrame(
        {
            "point": [0] * 4,
            "rig.dead_zone": [0.0] * 4,
            "seed": range(4),
            "run": ["r"] * 4,
            "m": [3.0, 0.0, 2.0, 1.0],
        }
    )
    summary = summarise(rows, (Vary.parse("rig.dead_zone=0:0.1:2"),)).iloc[0]
    assert summary["m.q05"] == pytest.approx(0.15, abs=1e-15)
    assert summary["m.q50"] == pytest.approx(1.5, abs=1e-15)
    assert summary["m.q95"] == pytest.approx(2.85, abs=1e-15)
    assert summary["m.std"] == pytest.approx((5.0 / 3.0) ** 0.5)


def test_a_changed_committed_sweep_summary_fails_the_check(tmp_path):
    import shutil

    from servo_cli.defaults import shipped_experiments

    root = shipped_experiments().parent / "results"
    mine = tmp_path / "results"
    shutil.copytree(root / "sweeps" / "exp4_M", mine / "sweeps" / "exp4_M")
    cli = CliRunner()
    args = ["--results", str(mine), "check", "--sweep", "exp4_M"]
    assert cli.invoke(app, args).exit_code == 0
    summary = pd.read_csv(mine / "sweeps" / "exp4_M" / "summary.csv")
    column = next(
        c
        for c in summary.columns
        if c.endswith(".q95") and np.isfinite(summary.loc[3, c]) and summary.loc[3, c] != 0.0
    )
    summary.loc[3, column] *= 1 + 1e-6
    summary.to_csv(mine / "sweeps" / "exp4_M" / "summary.csv", index=False, float_format="%.10g")
    result = cli.invoke(app, args)
    assert result.exit_code == 1 and f"summary.csv[3].{column}" in result.output


def test_a_whole_spec_sweep_seeds_each_replicate_from_its_own_spawn_key():
    # exp7 has no runs and draws the rig's angle noise: replicate s of a point runs the whole
    # spec with the seed SeedSequence(seed, spawn_key=(s,)).generate_state(1)[0], so the two
    # replicates differ and each equals its single run (exp6, which draws nothing, cannot tell)
    exp7 = spec_path("exp7")
    plan = make_plan(
        read(exp7), str(exp7), ["t_final=1.0"], ["rig.angle_noise=0.002:0.002:1"], 2, 2
    )
    rows = run_batch(plan, 0)
    assert rows["point"].tolist() == [0, 1]
    rows = rows.set_index("seed")
    noisy = [c for c in rows.columns if c.startswith("rls.rig.") and c.endswith("final_err")]
    assert noisy and not np.allclose(rows.loc[0, noisy], rows.loc[1, noisy], rtol=1e-9)
    spec = plan.spec_of((0.002,))
    seed = int(np.random.SeedSequence(spec.seed, spawn_key=(1,)).generate_state(1)[0])
    alone = runner.run(spec.model_copy(update={"seed": seed})).metrics
    for key in noisy:
        assert rows.loc[1, key] == pytest.approx(alone[key], rel=1e-12), key
