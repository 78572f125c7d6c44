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
    result = CliRunner().invoke(
        app,
        [
            "sweep",
            args[0],
            "--vary",
            args[1][0],
            "--seeds",
            "2",
            "--run",
            "suboptimal",
            "--out",
            str(out),
        ],
    )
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


@pytest.fixture(scope="module")
def exp4():
    return servo_cli.run("exp4")


@pytest.mark.parametrize("i", [1, -2, 5])
def test_a_replicate_outside_the_run_is_an_index_error_naming_the_valid_range(exp4, i):
    # exp4's runs have one replicate: replicate(1) returned an empty run that failed only on .x
    one = exp4.trajectories["optimal"]
    assert one.replicates == 1
    with pytest.raises(
        IndexError,
        match=r"optimal has 1 replicate: replicate\(i\) takes "
        r"0 <= i < 1 \(or -1 <= i < 0\)",
    ):
        one.replicate(i)


def test_negative_replicates_count_from_the_end_as_in_python():
    runs = servo_cli.run("exp4", overrides=["runs.optimal.replicates=3"]).trajectories
    three = runs["optimal"]
    assert three.replicates == 3 and not np.array_equal(three.replicate(2).y, three.y)
    np.testing.assert_array_equal(three.replicate(-1).y, three.replicate(2).y)
    np.testing.assert_array_equal(three.replicate(-3).y, three.y)
    with pytest.raises(IndexError, match=r"0 <= i < 3 \(or -3 <= i < 0\); got -4"):
        three.replicate(-4)


def test_the_trajectories_print_names_and_shapes_not_arrays(exp4):
    runs = exp4.trajectories
    one = runs["optimal"]
    text = repr(one)
    assert text == (
        "<RunTrajectory optimal: 601 samples, 1 replicate; x (601, 2): x1 [rad], "
        "x2 [rad/s]; y (601, 2): y1 [rad], y2 [rad/s]; u_cmd, u (601,) [-]>"
    )
    assert repr(runs).startswith("<Trajectories of exp4: 5 runs: optimal, suboptimal, ")
    assert "0x" not in repr(runs) and len(repr(runs)) < 300


def test_a_bad_run_name_is_a_key_error_naming_the_runs_and_the_nearest(exp4):
    with pytest.raises(
        KeyError,
        match=r"no run 'optiml' in exp4 \(did you mean 'optimal'\?; "
        r"runs: optimal, suboptimal, ",
    ):
        exp4.trajectories["optiml"]
    assert "nope" not in exp4.trajectories and exp4.trajectories.get("nope") is None


def test_the_axis_orders_are_stated_and_python_controls_is_offered(exp4):
    one = exp4.trajectories["optimal"]
    for name in ("x", "y"):  # (samples, signals): each row is one sample
        doc = " ".join(type(one).__dict__[name].__doc__.split())
        assert "(K + 1, " in doc and "one row per sample" in doc
    response = one.to_control()  # python-control's TimeResponseData: (signal, time)
    np.testing.assert_array_equal(response.time, one.t)
    np.testing.assert_array_equal(response.states, one.x.T)
    np.testing.assert_array_equal(response.outputs, one.y.T)
    np.testing.assert_array_equal(response.inputs, one.u[np.newaxis])  # one input
    assert response.state_labels == one.labels["x"] and response.output_labels == one.labels["y"]


def test_help_of_run_documents_the_overrides_and_the_result():
    doc = servo_cli.run.__doc__
    for words in (
        "key.path=value",
        "runs.NAME",
        "RunResult",
        ".comparison",
        ".metrics",
        ".trajectories",
        ".tables",
        "Examples",
        ">>> ",
    ):
        assert words in doc, words
