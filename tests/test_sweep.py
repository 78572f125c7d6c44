"""Sweeps: batched points equal single runs, batching and workers do not change results."""

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.errors import SolverError, SpecError
from servo_cli.record import runner
from servo_cli.record.sweeps import MAX_POINTS, Vary, iter_batches, make_plan, run_batch, summarise
from servo_cli.sim.resolve import generators, run_metrics, seed_sequences
from servo_cli.spec.loading import read, spec_path

EXP4 = spec_path("exp4")
SHORT = ["t_final=3.0"]  # keeps the tests quick; the physics is the same


def _plan(batch_size, seeds=2, varies=("rig.dead_zone=0:0.04:3",)):
    return make_plan(read(EXP4), str(EXP4), SHORT, list(varies), seeds, batch_size)


def _all(plan, **kw):
    frames = dict(iter_batches(plan, list(range(plan.n_batches)), **kw))
    return pd.concat([frames[b] for b in range(plan.n_batches)], ignore_index=True)


def test_vary_parses_a_linear_range_and_rejects_nonsense():
    assert Vary.parse("rig.dead_zone=0:0.04:3").values == (0.0, 0.02, 0.04)
    assert Vary.parse("rig.encoder_counts=0:2000:5").values == (0, 500, 1000, 1500, 2000)
    assert Vary.parse("rig.tach_noise=0.0001:0.01:3:log").values == pytest.approx(
        (1e-4, 1e-3, 1e-2)
    )
    assert Vary.parse("runs.optimal.plant=rig,nonlinear").values == ("rig", "nonlinear")
    assert Vary.parse("rig.encoder_counts=500,1000").values == (500, 1000)
    with pytest.raises(SpecError, match="a log range needs start and stop > 0"):
        Vary.parse("rig.tach_noise=0:0.01:3:log")
    with pytest.raises(SpecError, match=r"expected key\.path=start:stop:count"):
        Vary.parse("rig.dead_zone=0:0.04:3:lin")
    with pytest.raises(SpecError, match=r"expected key\.path=start:stop:count"):
        Vary.parse("rig.dead_zone=0:0.04")
    with pytest.raises(SpecError, match=r"--vary rig\.dead_zome=0: unknown key"):
        make_plan(read(EXP4), str(EXP4), [], ["rig.dead_zome=0:1:2"], 1, 1)
    with pytest.raises(SpecError, match=r"--vary rig\.dead_zone=1: Input should be less than 1"):
        make_plan(read(EXP4), str(EXP4), [], ["rig.dead_zone=0:2:3"], 1, 1)


@pytest.mark.parametrize(
    "item",
    ["rig.dead_zone", "=0:0.04:3", "rig.dead_zone=", "rig.dead_zone=0:0.04:0",
     "rig.dead_zone=0:inf:3", "rig.dead_zone=nan:0.04:3"],
)  # fmt: skip
def test_vary_names_the_form_it_expects_for_a_malformed_item(item):
    # no '=', no key, no range, no values, an end that is not finite: one line quoting the item
    with pytest.raises(SpecError) as exc:
        Vary.parse(item)
    assert str(exc.value) == (
        f"--vary {item!r}: expected key.path=start:stop:count[:log] or key.path=v1,v2,..."
    )


def test_vary_splits_at_the_first_equals_sign_and_keeps_whole_numbers_only_when_all_are():
    assert Vary.parse("runs.optimal.plant=a=b") == Vary(path="runs.optimal.plant", values=("a=b",))
    values = Vary.parse("rig.dead_zone=0:1:3").values
    assert values == (0.0, 0.5, 1.0) and all(isinstance(v, float) for v in values)
    assert all(isinstance(v, float) for v in Vary.parse("rig.dead_zone=0.0:2:3").values)
    with pytest.raises(SpecError, match="a log range needs start and stop > 0"):
        Vary.parse("rig.tach_noise=0.001:0:3:log")


def test_a_range_may_have_as_many_values_as_a_sweep_may_have_points_and_no_more():
    assert len(Vary.parse(f"rig.dead_zone=0:0.04:{MAX_POINTS}").values) == MAX_POINTS
    with pytest.raises(SpecError, match=f"{MAX_POINTS + 1:,} values, over the {MAX_POINTS:,}"):
        Vary.parse(f"rig.dead_zone=0:0.04:{MAX_POINTS + 1}")


def test_make_plan_refuses_each_impossible_sweep_in_one_line():
    data, source, one = read(EXP4), str(EXP4), ["rig.dead_zone=0.01"]
    for seeds, batch in ((0, 1), (1, 0)):
        with pytest.raises(SpecError, match=r"^--seeds and --batch-size must be at least 1$"):
            make_plan(data, source, [], one, seeds, batch)
    with pytest.raises(SpecError, match=r"^a sweep needs at least one --vary key\.path="):
        make_plan(data, source, [], [], 1, 1)
    twice = ["rig.encoder_counts=500", "rig.dead_zone=0:0.02:2", "rig.dead_zone=0.01"]
    with pytest.raises(SpecError, match=r"^--vary rig\.dead_zone: given twice"):
        make_plan(data, source, [], twice, 1, 1)
    make_plan(data, source, [], one, MAX_POINTS, 1)  # grid x seeds at the limit: accepted
    with pytest.raises(SpecError, match=f"over {MAX_POINTS:,}$"):
        make_plan(data, source, [], one, MAX_POINTS + 1, 1)
    with pytest.raises(SpecError, match="one point of a swept run holds 601 samples"):
        make_plan(data, source, [], one, 1, 1, max_samples=100)
    with pytest.raises(SpecError, match=f"^{source}: no run named 'nope' to sweep$"):
        make_plan(data, source, [], one, 1, 1, ["nope"])
    with pytest.raises(SpecError, match=f"^{source}: seed: "):  # an error of the file itself
        make_plan(data | {"seed": "x"}, source, [], one, 1, 1)


def test_every_point_carries_the_fixed_overrides_and_takes_one_value_per_field():
    plan = make_plan(read(EXP4), str(EXP4), ["rig.encoder_counts=500"], ["rig.dead_zone=0:0.02:2"],
                     1, 1)  # fmt: skip
    assert plan.spec_of((0.02,)).rig.encoder_counts == 500
    assert plan.spec_of((0.02,)).rig.dead_zone == 0.02
    with pytest.raises(ValueError, match="zip"):
        plan.spec_of((0.0, 0.02))


def test_points_are_numbered_across_batches_and_rows_come_in_order_with_a_fresh_index():
    # two runs per point: rows are made run by run and sorted by point, then renumbered
    plan = make_plan(read(EXP4), str(EXP4), ["t_final=2.5"], ["rig.dead_zone=0:0.02:2"], 2, 2,
                     ["optimal", "suboptimal"])  # fmt: skip
    for batch in (0, 1):
        rows = run_batch(plan, batch)
        assert rows["point"].tolist() == [2 * batch] * 2 + [2 * batch + 1] * 2
        assert rows["run"].tolist() == ["optimal", "suboptimal"] * 2
        assert rows.index.equals(pd.RangeIndex(4))


def test_each_batched_point_equals_the_single_run_simulator():
    # point (dead_zone = 0.02, seed index 1) against runner.simulate_run with the same spec and
    # the same generator: the batch stacks parameters into arrays, nothing else changes
    plan = _plan(batch_size=6)
    rows = run_batch(plan, 0)
    spec = plan.spec_of((0.02,))
    for run in spec.runs:
        tr = runner.simulate_run(spec, run, generators(seed_sequences(spec, run, 1)))
        expected = run_metrics(spec, run, tr)
        got = rows[(rows["rig.dead_zone"] == 0.02) & (rows.seed == 1) & (rows.run == run.name)]
        assert len(got) == 1
        for key, value in expected.items():
            np.testing.assert_allclose(got.iloc[0][key], value, rtol=1e-12, atol=1e-12,
                                       err_msg=f"{run.name}.{key}")  # fmt: skip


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
            expected = run_metrics(spec, run, tr)
            key = plan.varies[0].path
            got = rows[
                (rows[key] == values[0]) & (rows.seed == seed_index) & (rows.run == run.name)
            ]
            assert len(got) == 1
            for name, value in expected.items():
                np.testing.assert_allclose(got.iloc[0][name], value, rtol=1e-12, atol=1e-12,
                                           err_msg=f"{vary}: {run.name}.{name}")  # fmt: skip


@pytest.mark.parametrize("plants", [("rig", "nonlinear"), ("linear", "nonlinear")])
def test_a_list_of_plants_sweeps_each_as_its_single_run(plants):
    # a categorical field: the rig and the nominal model in one sweep, each equal to its run;
    # the linear and the nonlinear model are different classes (one simulation each)
    plan = make_plan(read(EXP4), str(EXP4), ["t_final=2.5"],
                     [f"runs.optimal.plant={','.join(plants)}"], 1, 2, ["optimal"])  # fmt: skip
    rows = run_batch(plan, 0)
    for plant in plants:
        spec = plan.spec_of((plant,))
        run = spec.runs[0]
        expected = run_metrics(
            spec, run, runner.simulate_run(spec, run, generators(seed_sequences(spec, run, 0)))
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
    args = ["sweep", "exp3", "--vary", "rig.dead_zone=0.01:0.03:3", "--seeds", "2",
            "--out", str(tmp_path), "--batch-size", "2", "--set", "t_final=2.5",
            "--metric", "rel_err_T"]  # fmt: skip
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
    plan = make_plan(read(exp8), str(exp8), ["t_final=3.0", "metrics.t_from=2.0"],
                     ["rig.dead_zone=0:0.05:2"], 2, 4,
                     ["mv"])  # fmt: skip
    assert plan.n_batches == 1
    rows = run_batch(plan, 0)
    assert len(rows) == 4
    for values, seed_index in plan.points:
        spec = plan.spec_of(values)
        run = spec.runs[0]
        tr = runner.simulate_run(spec, run, generators(seed_sequences(spec, run, seed_index)))
        expected = run_metrics(spec, run, tr)
        got = rows[(rows["rig.dead_zone"] == values[0]) & (rows.seed == seed_index)].iloc[0]
        for name, value in expected.items():
            np.testing.assert_allclose(got[name], value, rtol=1e-12, atol=1e-12, err_msg=name)
    # the dead zone moves the response: the two grid values differ
    assert rows.groupby("rig.dead_zone")["rms_error"].mean().diff().abs().iloc[-1] > 0


def test_a_two_field_sweep_is_drawn_as_small_multiples():
    # one panel per value of the second field, sharing the y-axis; 12 lines in one axes before
    from servo_cli.record.sweep_plots import plot_sweep

    rows = pd.DataFrame(
        [{"a": a, "b": b, "run": "r", "seed": s, "point": 0, "m": a * b + 0.01 * s}
         for a in (1.0, 2.0, 3.0) for b in (10, 20, 30, 40, 50) for s in range(2)]
    )  # fmt: skip
    fig = plot_sweep(summarise(rows, (Vary("a", (1.0, 2.0, 3.0)), Vary("b", (10, 20)))), "a",
                     "m", "t")  # fmt: skip
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == 5 and shown[0].get_title() == "b = 10"
    assert all(len(ax.get_lines()) == 1 for ax in shown)
    assert shown[0].get_shared_y_axes().joined(shown[0], shown[-1])


def test_a_sweep_plot_marks_where_the_experiment_stands():
    # the swept field's value in the committed spec is a vertical line, named: M = 0.1 rad in
    # exp4 (a run's controller), c = 2.99 in the parameter table of exp2
    from servo_cli.record.sweep_plots import plot_sweep
    from servo_cli.spec.loading import load, spec_path, value_at
    from servo_cli.spec.schema import resolved

    exp4 = load(spec_path("exp4"))
    assert value_at(resolved(exp4), "runs.suboptimal.controller.M") == 0.1
    assert value_at(resolved(load(spec_path("exp2"))), "params.c") == 2.99
    assert value_at(resolved(exp4), "runs.nothing.controller.M") is None
    rows = pd.DataFrame([{"runs.suboptimal.controller.M": M, "run": "suboptimal", "seed": 0,
                          "point": 0, "steady_err": M} for M in (0.05, 0.1, 0.2)])  # fmt: skip
    summary = summarise(rows, (Vary("runs.suboptimal.controller.M", (0.05, 0.1, 0.2)),))
    fig = plot_sweep(summary, "runs.suboptimal.controller.M", "steady_err", "t", exp4)
    marks = [ln for ln in fig.axes[0].get_lines() if str(ln.get_label()).startswith("exp4 as")]
    assert len(marks) == 1 and list(marks[0].get_xdata()) == [0.1, 0.1]


def test_a_run_whose_own_field_is_swept_says_so_the_others_keep_their_labels():
    # exp3_t1: nl_t162's label states t1 = 1.62 s, which the sweep varies; sim_nl_t162's holds
    from servo_cli.record.sweep_plots import plot_sweep
    from servo_cli.spec.loading import load, spec_path

    exp3 = load(spec_path("exp3"))
    x = "runs.nl_t162.controller.t1"
    rows = pd.DataFrame([{x: t1, "run": run, "seed": 0, "point": 0, "rel_err_T": t1}
                         for t1 in (1.6, 1.62) for run in ("nl_t162", "sim_nl_t162")])  # fmt: skip
    fig = plot_sweep(summarise(rows, (Vary(x, (1.6, 1.62)),)), x, "rel_err_T", "t", exp3)
    names = {str(ln.get_label()).split(" (all")[0] for ln in fig.axes[0].get_lines()}
    assert f"{exp3.run('nl_t162').label} as committed, its t1 swept" in names
    assert exp3.run("sim_nl_t162").label in names and exp3.run("nl_t162").label not in names


def test_a_dense_two_field_grid_also_gets_a_heat_map(tmp_path):
    # 3 x 4 numeric values: METRIC.heatmap.png beside the small multiples, one panel per run,
    # a point that is not finite left out of the colours (masked), not drawn as a value
    from matplotlib.collections import QuadMesh

    from servo_cli.record.sweep_files import pending_batches, write_sweep
    from servo_cli.record.sweep_heatmap import plot_heatmap

    rows = pd.DataFrame(
        [{"a": a, "b": b, "run": r, "seed": 0, "point": 0,
          "m": np.nan if (a, b, r) == (2.0, 20, "p") else a * b}
         for a in (1.0, 2.0, 3.0) for b in (10, 20, 30, 40) for r in ("p", "q")]
    )  # fmt: skip
    summary = summarise(rows, (Vary("a", (1.0, 2.0, 3.0)), Vary("b", (10, 20, 30, 40))))
    fig = plot_heatmap(summary, "a", "b", "m", "t")
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    meshes = [c for ax in panels for c in ax.collections if isinstance(c, QuadMesh)]
    assert len(panels) == 2 and len(meshes) == 2  # one panel per run
    cells = meshes[0].get_array()
    assert cells.shape == (4, 3) and int(np.ma.count_masked(cells)) == 1
    assert cells[1, 1] is np.ma.masked and cells[3, 2] == 120.0  # (b = 20, a = 2), (40, 3)
    pending_batches(tmp_path, "a sweep", 1)  # the folder is a sweep's: it has its sweep.json
    paths = write_sweep(tmp_path, rows, summary, "a", ["m"], "t")
    assert {p.name for p in paths} >= {"m.png", "m.heatmap.png"}
    two = summarise(rows[rows.b <= 20], (Vary("a", (1.0, 2.0, 3.0)), Vary("b", (10, 20))))
    write_sweep(tmp_path, rows[rows.b <= 20], two, "a", ["m"], "t")  # 3 x 2: small multiples
    assert not (tmp_path / "m.heatmap.png").exists()


def test_summary_quantiles_interpolate_linearly_between_order_statistics():
    # Hyndman & Fan's type 7 (numpy's and pandas' default): q_p of 0, 1, 2, 3 is 3 p
    rows = pd.DataFrame({"point": [0] * 4, "rig.dead_zone": [0.0] * 4, "seed": range(4),
                         "run": ["r"] * 4, "m": [3.0, 0.0, 2.0, 1.0]})  # fmt: skip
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
        c for c in summary.columns
        if c.endswith(".q95") and np.isfinite(summary.loc[3, c]) and summary.loc[3, c] != 0.0
    )  # fmt: skip
    summary.loc[3, column] *= 1 + 1e-6
    summary.to_csv(mine / "sweeps" / "exp4_M" / "summary.csv", index=False, float_format="%.10g")
    result = cli.invoke(app, args)
    assert result.exit_code == 1 and f"summary.csv[3].{column}" in result.output


class _FakeDask:
    """dask.distributed's LocalCluster, Client and as_completed, recording how they are called
    and running each submitted batch in the test's process."""

    def __init__(self) -> None:
        self.cluster: dict[str, object] | None = None
        self.client: tuple[object, float] | None = None
        self.closed: list[str] = []
        fake = self

        class Cluster:
            def __init__(self, **options: object) -> None:
                fake.cluster = options

            def close(self) -> None:
                fake.closed.append("cluster")

        class Future:
            def __init__(self, value: pd.DataFrame) -> None:
                self.value = value

            def result(self) -> pd.DataFrame:
                return self.value

        class Client:
            def __init__(self, address: object, timeout: float) -> None:
                fake.client = (address, timeout)

            def submit(self, f, *args, pure: bool) -> Future:  # type: ignore[no-untyped-def]
                assert pure is False  # every batch is run, never taken from dask's cache
                return Future(f(*args))

            def close(self) -> None:
                fake.closed.append("client")

        self.LocalCluster, self.Client = Cluster, Client
        self.as_completed = lambda futures: list(futures)


@pytest.fixture
def fake_dask(monkeypatch: pytest.MonkeyPatch) -> _FakeDask:
    import dask.distributed

    fake = _FakeDask()
    for name in ("LocalCluster", "Client", "as_completed"):
        monkeypatch.setattr(dask.distributed, name, getattr(fake, name))

    def run_batch(plan: object, b: int) -> pd.DataFrame:
        return pd.DataFrame({"batch": [b], "plan": [id(plan)]})

    monkeypatch.setattr("servo_cli.record.sweeps.run_batch", run_batch)
    return fake


def test_iter_batches_runs_in_process_starts_the_cluster_asked_for_or_reaches_the_scheduler(
    fake_dask: _FakeDask,
) -> None:
    """No workers and no scheduler: every batch in this process, no cluster; --workers N: a
    LocalCluster of N single-threaded processes with its dashboard on a free loopback port,
    reached with the default 10 s timeout and closed after; --scheduler: that address, no
    cluster of its own (the options are those of iter_batches' docstring and the README)."""
    plan = object()
    got = [(b, rows["batch"].tolist()) for b, rows in iter_batches(plan, [3, 5])]  # type: ignore[arg-type]
    assert got == [(3, [3]), (5, [5])]
    assert fake_dask.cluster is None and fake_dask.client is None
    done = list(iter_batches(plan, [1, 2], workers=2))  # type: ignore[arg-type]
    assert [(b, rows["batch"].tolist(), rows["plan"].tolist()) for b, rows in done] == [
        (1, [1], [id(plan)]),
        (2, [2], [id(plan)]),
    ]
    assert fake_dask.cluster == {"n_workers": 2, "threads_per_worker": 1, "processes": True,
                                 "dashboard_address": "127.0.0.1:0"}  # fmt: skip
    assert fake_dask.client is not None and fake_dask.client[1] == 10.0
    assert fake_dask.closed == ["client", "cluster"]
    fake_dask.cluster = None
    list(iter_batches(plan, [1], scheduler="tcp://10.0.0.1:8786"))  # type: ignore[arg-type]
    assert fake_dask.cluster is None and fake_dask.client == ("tcp://10.0.0.1:8786", 10.0)


def test_a_whole_spec_sweep_seeds_each_replicate_from_its_own_spawn_key():
    # exp7 has no runs and draws the rig's angle noise: replicate s of a point runs the whole
    # spec with the seed SeedSequence(seed, spawn_key=(s,)).generate_state(1)[0], so the two
    # replicates differ and each equals its single run (exp6, which draws nothing, cannot tell)
    exp7 = spec_path("exp7")
    plan = make_plan(read(exp7), str(exp7), ["t_final=1.0"], ["rig.angle_noise=0.002:0.002:1"],
                     2, 2)  # fmt: skip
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


@pytest.mark.parametrize(
    ("error", "said"),
    [(OSError("timed out after 10 s\nTraceback ..."), "timed out after 10 s"),
     (TimeoutError(""), "TimeoutError"), (ValueError("  \n"), "ValueError")],
)  # fmt: skip
def test_an_unreachable_scheduler_is_one_line_naming_the_first_line_of_why(
    fake_dask: _FakeDask, monkeypatch: pytest.MonkeyPatch, error: Exception, said: str
) -> None:
    """The error's first line, or its type when it says nothing; the cluster is closed."""
    import dask.distributed

    def refuse(address: object, timeout: float) -> None:
        raise error

    monkeypatch.setattr(dask.distributed, "Client", refuse)
    with pytest.raises(SolverError) as caught:
        list(iter_batches(object(), [0], workers=2))  # type: ignore[arg-type]
    assert str(caught.value) == f"cannot reach the Dask scheduler None: {said}"
    assert fake_dask.closed == ["cluster"]
