"""servo sweep through typer's CliRunner: schedulers it cannot reach, its plots, its results
folder."""

from typer.testing import CliRunner

from servo_cli.cli.main import app

runner = CliRunner()


def test_an_unreachable_scheduler_is_one_line_within_the_connect_timeout(tmp_path):
    import time

    args = [
        "sweep",
        "exp3",
        "--vary",
        "params.c=2.9:3.1:2",
        "--scheduler",
        "tcp://127.0.0.1:1",
        "--connect-timeout",
        "2",
        "--out",
        str(tmp_path),
    ]
    t0 = time.perf_counter()
    result = runner.invoke(app, args)
    assert time.perf_counter() - t0 < 15
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert "cannot reach the Dask scheduler 'tcp://127.0.0.1:1'" in lines[-1]


def test_a_finished_sweep_reaches_no_scheduler(tmp_path):
    # every batch already on disk: nothing to submit, so no cluster is started or reached
    args = ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--out", str(tmp_path)]
    assert runner.invoke(app, args).exit_code == 0
    again = runner.invoke(
        app, [*args, "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1"]
    )
    assert again.exit_code == 0, again.output
    assert "0 of 1 batches to run" in again.output


def test_a_sweep_with_no_reported_run_metric_plots_the_first_and_names_the_others(tmp_path):
    # exp8's reported numbers are its analysis' claims, exp3's its readings: no run metric is
    # reported, so the first of the runs' metrics is drawn (the README's exp3 example drew none)
    args = [
        "sweep",
        "exp8",
        "--vary",
        "rig.dead_zone=0:0.05:2",
        "--run",
        "mv",
        "--set",
        "t_final=1",
        "--out",
        str(tmp_path / "exp8"),
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "plotting settling_mean, the first" in result.output
    assert "--metric: B_at_1_final, first." in result.output
    assert [p.name for p in (tmp_path / "exp8").glob("*.png")] == ["settling_mean.png"]
    args = [
        "sweep",
        "exp3",
        "--vary",
        "params.c=2.9:3.1:2",
        "--run",
        "nl_t162",
        "--out",
        str(tmp_path / "exp3"),
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert [p.name for p in (tmp_path / "exp3").glob("*.png")] == ["x1_final.png"]


def test_a_built_in_sweep_plots_under_its_own_title_with_its_fields(tmp_path, monkeypatch):
    # the plots said "exp4_M sweep", not the sweep's title; the plot learns the swept fields
    from servo_cli.record import sweep_files

    seen = {}
    write = sweep_files.write_sweep

    def spy(*args, **kwargs):
        seen["title"], seen["varies"] = args[5], args[7]
        return write(*args, **kwargs)

    monkeypatch.setattr(sweep_files, "write_sweep", spy)
    args = [
        "sweep",
        "exp4_M",
        "--vary",
        "runs.suboptimal.controller.M=0.01:0.1:2:log",
        "--seeds",
        "1",
        "--metric",
        "settled",
        "--out",
        str(tmp_path),
    ]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert seen["title"] == "exp4: time-suboptimal regulator against M"
    assert [(v.path, v.log) for v in seen["varies"]] == [("runs.suboptimal.controller.M", True)]


def test_sweep_takes_results_as_run_does(tmp_path):
    args = ["sweep", "exp3", "--vary", "params.c=2.9:3.1:2", "--results", str(tmp_path)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    (folder,) = (tmp_path / "sweeps").iterdir()
    assert folder.name.startswith("exp3-") and (folder / "runs.csv").is_file()
