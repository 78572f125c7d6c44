"""Guards that multiply (issue 31): sample limits over every batch, linear validation, notes.

Each case was a traceback or a silent hang before: replicates x samples past the limit (29.8 GiB
asked of numpy), a switching-time search on a fine grid, a sweep batch of 100,000 points, a
states plot without runs, exp9 without noise (a division by PP's zero deviation), a list of
2,000 encoders (30 s of validation), a run of hours with no word.
"""

import math
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.defaults import shipped_experiments
from servo_cli.errors import SpecError
from servo_cli.record import budget, runner
from servo_cli.record.sweeps import make_plan
from servo_cli.spec.loading import load, read
from servo_cli.spec.placeholders import fill

EXP = shipped_experiments()


def _one_line_exit_2(result) -> str:
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    return lines[0]


def test_the_limit_counts_runs_times_replicates_times_samples():
    # exp4: five runs of t_final / ts + 1 = 601 samples, the first with 3 replicates: 7 x 601
    spec = load(EXP / "exp4.toml", ["runs.0.replicates=3"])
    assert budget.held_samples(spec) == 7 * 601
    runner.check_size(spec, max_samples=7 * 601)
    with pytest.raises(SpecError, match="7 trajectories"):
        runner.check_size(spec, max_samples=7 * 601 - 1)  # one trajectory (601) fits


def test_replicates_times_samples_past_the_limit_is_one_line(tmp_path):
    # was: numpy's "Unable to allocate 29.8 GiB for an array with shape (10000, 200001, 2)"
    out = tmp_path / "out"
    args = ["run", "exp4", "--set", "runs.0.replicates=10000", "--set", "t_final=2000"]
    line = _one_line_exit_2(CliRunner().invoke(app, [*args, "--out", str(out)]))
    # 10,000 + 4 trajectories of 200,001 samples, 6 floats of 8 bytes each
    assert "10,004 trajectories" in line and "--max-samples" in line
    assert f"{10_004 * 200_001 * 48 / 2**30:.3g} GiB" in line
    assert not out.exists()


def test_a_search_grid_counts_against_the_limit():
    # exp3's third analysis searches t1 on every sample k ts of its bracket: at ts = 0.1 ms and
    # [0.01, 3.9] s that is 38,901 trajectories of 40,001 samples (1.6e9, 70 GiB), while each
    # run alone is 40,001 samples
    sets = ["ts=0.0001", "analyses.2.bracket=[0.01, 3.9]"]
    spec = load(EXP / "exp3.toml", sets)
    a = spec.analyses[2]
    # the grid the analysis simulates (rig_analyses.switching_time_search)
    grid = np.arange(math.ceil(0.01 / spec.ts), math.floor(3.9 / spec.ts) + 1)
    assert a.simulated_lanes(spec.ts) == grid.size == 38_901
    with pytest.raises(SpecError, match="analysis 'switching_time_search': 38,901 trajectories"):
        runner.check_size(spec)


def test_a_sweep_batch_shrinks_to_fit_the_limit():
    # exp9's mv_noise: 200 replicates x 1,200 samples = 240,000 samples per point; 30 points in
    # one batch would hold 7.2e6 > 5e6: batches of 5e6 // 240,000 = 20 points
    path = EXP / "exp9.toml"
    plan = make_plan(
        read(path), str(path), [], ["rig.angle_noise=0:0.002:30"], 1, 1000, ["mv_noise"]
    )
    assert (plan.batch_size, plan.n_batches) == (20, 2)
    assert "batches of 20 points fit the limit" in plan.note and "\n" not in plan.note
    asked = make_plan(
        read(path), str(path), [], ["rig.angle_noise=0:0.002:3"], 1, 1000, ["mv_noise"]
    )
    assert (asked.batch_size, asked.note) == (1000, "")  # 3 points fit: nothing to say


def test_a_shrunk_sweep_says_so_in_one_line_and_runs(tmp_path):
    # 3 x 4 points of exp4's optimal run (601 samples each) with at most 2,000 samples held:
    # batches of 3 points, 4 of them
    args = [
        "sweep",
        "exp4",
        "--vary",
        "rig.dead_zone=0:0.05:3",
        "--seeds",
        "4",
        "--run",
        "optimal",
        "--batch-size",
        "100",
        "--max-samples",
        "2000",
        "--out",
        str(tmp_path / "s"),
    ]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    notes = [line for line in result.output.splitlines() if "fit the limit" in line]
    assert len(notes) == 1 and "batches of 3 points" in notes[0], result.output
    assert "of 4 batches to run" in result.output


def test_a_states_plot_without_runs_is_refused_when_the_spec_loads():
    # was: ValueError: min() arg is an empty sequence, in plot_states, after the whole run
    with pytest.raises(SpecError, match="'states' plot draws the runs it names"):
        load(EXP / "exp4.toml", ["plots.1.runs=[]"])
    load(EXP / "exp9.toml")  # its plots draw no named runs, and name none


def test_an_undefined_value_reads_as_undefined():
    assert fill("MV better by {e:.1%}", {"e": math.nan}) == "MV better by undefined"
    assert fill("MV better by {e:.1%}", {"e": 0.25}) == "MV better by 25.0%"


def test_exp9_without_noise_reports_the_undefined_effect():
    # was: ZeroDivisionError in claims_table: without noise PP's response moves 0 rad from its
    # noise-free run, and an effect relative to a zero mean has no value
    few = [
        f"runs.{r}.replicates=3"
        for c in ("mv", "pp")
        for k in ("noise", "load")
        for r in (f"{c}_{k}", f"{c}_{k}_fast")
    ]
    result = runner.run(load(EXP / "exp9.toml", ["rig.angle_noise=0", *few]))
    assert result.metrics["less_sensitive_dev.noise.pp"] == 0.0
    assert math.isnan(result.metrics["less_sensitive_dev.noise.effect"])
    claims = result.tables["claims"]
    row = claims[(claims["claim"] == "less_sensitive_dev") & (claims["condition"] == "noise")]
    assert "effect undefined: PP's mean dev_rms is 0" in row["verdict"].iloc[0]
    assert math.isnan(row["MV better by"].iloc[0])


def test_validation_is_linear_in_the_length_of_a_list():
    # was 30 s at 2,000 encoders (fnmatch recompiling ~32,000 patterns), over 300 s at 20,000
    counts = "[" + ", ".join(str(n) for n in range(1, 20_001)) + "]"
    started = time.perf_counter()
    spec = load(EXP / "exp3.toml", [f"analyses.0.encoder_counts={counts}"])
    assert time.perf_counter() - started < 10.0  # 1 s here (2 cores shared)
    assert len(spec.analyses[0].encoder_counts) == 20_000
    short = "[" + ", ".join(str(n) for n in range(1, 2_001)) + "]"
    started = time.perf_counter()
    with pytest.raises(
        SpecError, match=r"'encoder\.10000\.at_T\.lin_t162' \(nearest: encoder\.2000"
    ):
        load(EXP / "exp3.toml", [f"analyses.0.encoder_counts={short}"])
    assert time.perf_counter() - started < 5.0  # the hint too: a bounded search


def test_a_long_run_says_so_before_it_starts(tmp_path, monkeypatch):
    monkeypatch.setattr(budget, "SLOW_S", 0.0)  # every run is "long"
    result = CliRunner().invoke(app, ["run", "exp1", "--force", "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    notes = [line for line in lines if "estimated" in line]
    assert len(notes) == 1 and notes[0].startswith("exp1: estimated"), result.output
    assert lines.index(notes[0]) < next(i for i, x in enumerate(lines) if "ran in" in x)
    assert "%" not in "".join(lines[: lines.index(notes[0]) + 2])  # no progress in a pipe


def test_the_estimate_of_a_long_run_is_long():
    # exp4 at 1000 substeps for 8000 s: 5 runs of 800,001 samples, 4e9 RK4 steps per run
    spec = load(EXP / "exp4.toml", ["substeps=1000", "t_final=8000"])
    assert budget.estimate_seconds(spec) > 1000.0
    assert budget.estimate_seconds(load(EXP / "exp4.toml")) < budget.SLOW_S


@pytest.mark.parametrize("exp_id", ["exp1", "exp4"])  # exp4: runs that cannot be stacked
def test_the_runs_report_their_progress(exp_id):
    from conftest import fresh_run

    told: list[str] = []
    spec = load(EXP / f"{exp_id}.toml")
    fresh_run(spec, on_step=told.append)  # runner.run itself, not the session's cache
    shares = [float(t.rsplit(": ", 1)[1].rstrip(" %")) for t in told if t.endswith("%")]
    assert shares == sorted(shares) and shares[-1] == 100.0 and len(shares) >= 100


def test_a_parameter_whose_square_overflows_is_one_line(tmp_path):
    # was: OverflowError (34, 'Numerical result out of range') in paper B's J = Jm + m l**2
    args = ["run", "exp8", "--set", "params.l=1e308", "--out", str(tmp_path / "o")]
    line = _one_line_exit_2(CliRunner().invoke(app, args))
    assert "'third_order' plant overflows" in line
    assert not (tmp_path / "o").exists()


def test_an_experiment_the_estimate_cannot_model_is_estimated_by_its_last_run():
    # exp2 and exp5 solve their optimal controls without simulating a grid: 0 s modelled, about
    # 50 s each here; their last run's wall time (run.json) is the estimate then
    spec = load(EXP / "exp2.toml")
    assert budget.estimate_seconds(spec) == 0.0 and budget.slow_note(spec) == ""
    assert budget.slow_note(spec, last_s=56.6) == "exp2: estimated 57 s (its last run here)"
    assert budget.slow_note(spec, last_s=budget.SLOW_S) == ""  # a few seconds: nothing to say
