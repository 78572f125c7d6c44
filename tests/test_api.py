"""The Python API as the README uses it: load, run, comparison, metrics, trajectories, plot."""

import numpy as np
import pandas as pd
import pytest

import servo_cli
from servo_cli.errors import SpecError


def test_the_readme_example(tmp_path):
    spec = servo_cli.load("exp1", overrides=["params.Ts=1.3"])
    assert spec.id == "exp1" and spec.param("Ts") == 1.3
    result = servo_cli.run("exp1")
    # the closed-form T of the printed parameters (Eq. 14, paper A): a deviation from 2.34 s
    row = result.comparison.set_index("quantity").loc["T"]
    assert row.status == "deviation" and row.reproduced == pytest.approx(2.302775, abs=1e-6)
    metrics = result.metrics.set_index("metric")
    assert list(result.metrics.columns) == ["metric", "value", "unit"]
    assert metrics.loc["reg_x0.arrival_time", "unit"] == "s"
    one = result.trajectories["reg_x0"]
    assert one.x.shape == (301, 2) and one.t.shape == (301,)  # no batch dimension
    assert one.to_pandas()["x1 [rad]"].iloc[-1] == pytest.approx(one.x[-1, 0])
    table = result.trajectories.to_pandas()
    assert set(table.run) == set(result.trajectories) == {"reg_x0", "reg_a", "reg_b", "reg_c"}
    figures = result.plot()
    assert list(figures) == ["phase_plane", "regulator", "g_characteristic"]
    assert result.plot("regulator")["regulator"].axes
    paths = result.write(tmp_path / "exp1")
    assert (tmp_path / "exp1" / "manifest.json") in paths


def test_a_bad_override_is_the_command_lines_one_line_error_in_pythons_words():
    with pytest.raises(SpecError, match=r"^overrides item ts=-1: Input should be greater than 0"):
        servo_cli.load("exp1", overrides=["ts=-1"])
    with pytest.raises(SpecError, match=r"^vary item"):
        servo_cli.sweep("exp4", ["rig.dead_zone=oops"])
    with pytest.raises(AttributeError):
        servo_cli.nosuch  # noqa: B018
    assert {"load", "run", "sweep", "RunResult"} <= set(dir(servo_cli))


def test_a_sweep_from_python_gives_the_rows_and_summary_of_servo_sweep(tmp_path):
    from typer.testing import CliRunner

    from servo_cli.cli.main import app

    args = ("exp4", ["rig.dead_zone=0:0.04:3"])
    rows, summary = servo_cli.sweep(*args, seeds=2, runs=["suboptimal"])
    out = tmp_path / "sw"
    result = CliRunner().invoke(app, ["sweep", args[0], "--vary", args[1][0], "--seeds", "2",
                                      "--run", "suboptimal", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    written = pd.read_csv(out / "runs.csv")
    assert list(written.columns) == list(rows.columns) and len(written) == len(rows) == 6
    np.testing.assert_allclose(written["x1_final"], rows["x1_final"], rtol=1e-9)
    assert len(summary) == 3 and "x1_final.q95" in summary.columns


def test_trajectories_carry_the_plants_names_and_units():
    # paper A's servo has the angle and velocity of Eqs. (2)-(3); paper B's arm also the
    # armature current of Eq. (3); the sensors read the first two
    a = servo_cli.run("exp1").trajectories["reg_x0"]
    assert a.labels["x"] == ["x1 [rad]", "x2 [rad/s]"]
    assert a.labels["y"] == ["y1 [rad]", "y2 [rad/s]"]
    b = servo_cli.run("exp8", overrides=["t_final=0.5"]).trajectories["mv"]
    assert b.labels["x"] == ["theta [rad]", "omega [rad/s]", "I [A]"] and b.x.shape[1] == 3
    assert list(b.to_pandas().columns[2:5]) == b.labels["x"]
    fig = b.plot()
    assert [ax.get_ylabel() for ax in fig.axes] == [*b.labels["x"], b.labels["u"]]
    assert fig.axes[-1].get_xlabel() == "t [s]"


def test_the_linearised_plants_are_the_jacobians_of_the_simulated_physics():
    from servo_cli.sim.resolve import build_plant

    result = servo_cli.run("exp1")
    sys = result.state_space("reg_x0")  # Eqs. (2)-(3): x1 / u = b / (s (s - a))
    plant, _ = build_plant(result.spec, result.spec.runs[0])
    assert sorted(np.real(sys.poles())) == pytest.approx(sorted([plant.a, 0.0]), abs=1e-12)
    assert sys.state_labels == ["x1 [rad]", "x2 [rad/s]"]
    # paper B, Eq. (3): A and B against central differences of the compiled right-hand side
    arm = servo_cli.run("exp8", overrides=["t_final=0.1"])
    run = arm.spec.runs[0]
    plant, _ = build_plant(arm.spec, run)
    rhs, p = plant.kernel()
    A, B = plant.linearised()

    def f(x, u):
        out = np.zeros(3)
        rhs(np.asarray(x, dtype=float), u, 0.0, p[0], out)  # one lane of the constants
        return out

    eps = 1e-6
    jac = np.column_stack([(f(eps * e, 0.0) - f(-eps * e, 0.0)) / (2 * eps) for e in np.eye(3)])
    assert A == pytest.approx(jac, rel=1e-7, abs=1e-9)
    assert B[:, 0] == pytest.approx((f(np.zeros(3), eps) - f(np.zeros(3), -eps)) / (2 * eps))
    with pytest.raises(SpecError, match="no run 'nosuch'"):
        arm.state_space("nosuch")
    with pytest.raises(SpecError, match="it has no \\[\\[runs\\]\\]"):
        servo_cli.run("exp7", overrides=["t_final=0.1"]).state_space("ideal")
