"""Sweep plots as a reader sees them (issue 30): axes, order, legend, labels, spread."""

from __future__ import annotations

from collections.abc import Callable

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from matplotlib.collections import PolyCollection

from servo_cli.record.sweep_plots import plot_sweep
from servo_cli.record.sweeps import Vary, summarise
from servo_cli.spec.loading import load, spec_path


def _summary(
    varies: tuple[Vary, ...], runs: tuple[str, ...], seeds: int, metric: Callable[..., float]
) -> pd.DataFrame:
    """The summary of a sweep whose metric ``m`` is ``metric(*values, run, seed)``."""
    grid = pd.MultiIndex.from_product([v.values for v in varies]).tolist()
    rows = pd.DataFrame(
        [
            {
                **{v.path: x for v, x in zip(varies, point, strict=True)},
                "run": run,
                "seed": s,
                "point": 0,
                "m": metric(*point, run, s),
            }
            for point in grid
            for run in runs
            for s in range(seeds)
        ]
    )
    return summarise(rows, varies)


def _legend(fig: plt.Figure) -> list[str]:
    (legend,) = fig.legends
    return [t.get_text() for t in legend.get_texts()]


def test_a_log_range_is_drawn_on_a_log_axis():
    log = Vary.parse("rig.tach_noise=0.0001:0.01:5:log")
    linear = Vary.parse("rig.tach_noise=0.0001:0.01:5")
    assert log.log and not linear.log
    assert log.values[2] == pytest.approx(1e-3, rel=1e-12)  # geometric: the middle is 10^-3
    for vary, scale in ((log, "log"), (linear, "linear")):
        summary = _summary((vary,), ("r",), 1, lambda v, r, s: v)
        fig = plot_sweep(summary, vary.path, "m", "t", varies=(vary,))
        assert fig.axes[0].get_xscale() == scale
        plt.close(fig)


def test_a_list_of_words_is_drawn_as_categories_in_the_given_order():
    # plant=rig,nonlinear: sorted, nonlinear came first and a line joined the two
    vary = Vary.parse("runs.optimal.plant=rig,nonlinear")
    assert vary.values == ("rig", "nonlinear")
    summary = _summary((vary,), ("optimal",), 1, lambda p, r, s: {"rig": 2.0, "nonlinear": 1.0}[p])
    assert list(summary[vary.path]) == ["nonlinear", "rig"]  # the summary sorts
    fig = plot_sweep(summary, vary.path, "m", "t", varies=(vary,))
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["rig", "nonlinear"]
    (line,) = ax.get_lines()
    assert line.get_linestyle() == "None"  # points, not joined
    assert list(line.get_xdata()) == [0.0, 1.0] and list(line.get_ydata()) == [2.0, 1.0]
    assert "over rig, nonlinear" in ax.get_title()
    plt.close(fig)


def test_every_mark_of_every_panel_is_named_in_the_one_legend():
    # exp4's M x dead zone: the "not finite" triangles of the first panel were in no legend
    M = Vary.parse("runs.suboptimal.controller.M=0.05,0.1,0.2")
    dz = Vary.parse("rig.dead_zone=0,0.02")
    summary = _summary(
        (M, dz), ("suboptimal",), 1, lambda m, d, r, s: np.inf if (m, d) == (0.05, 0) else m
    )
    fig = plot_sweep(summary, M.path, "m", "t", load(spec_path("exp4")), (M, dz))
    names = _legend(fig)
    labelled = {
        str(a.get_label())
        for ax in fig.axes
        for a in [*ax.get_lines(), *ax.collections]
        if not str(a.get_label()).startswith("_")
    }
    assert labelled == set(names) and len(names) == len(set(names))
    assert sum("not finite" in n for n in names) == 1
    plt.close(fig)


def test_runs_are_named_by_their_labels_and_equal_series_stay_visible():
    # exp3 over params.c: sim_nl_t162 was drawn over sim_lin_t162, both named by their ids
    exp3 = load(spec_path("exp3"))
    c = Vary.parse("params.c=2.9:3.1:3")
    runs = ("sim_lin_t162", "sim_nl_t162")
    fig = plot_sweep(_summary((c,), runs, 1, lambda v, r, s: v), c.path, "m", "t", exp3, (c,))
    names = _legend(fig)
    assert {exp3.run(r).label for r in runs} <= set(names)
    assert not [n for n in names for r in exp3.runs if r.name in n]  # no internal id
    drawn = [ln for ln in fig.axes[0].get_lines() if str(ln.get_label()) in names[:2]]
    assert len({ln.get_marker() for ln in drawn}) == len({ln.get_linestyle() for ln in drawn}) == 2
    assert all(ln.get_markerfacecolor() == "none" for ln in drawn)  # hollow: both show
    plt.close(fig)


def test_a_run_whose_label_states_the_swept_value_says_it_is_swept():
    # exp9's labels say "2 mrad" of the angle noise swept from 0.5 to 8 mrad; exp3's nl_t162
    # label says t1 = 1.62 s of the t1 swept
    exp9 = load(spec_path("exp9"))
    noise = Vary.parse("rig.angle_noise=0.0005:0.008:2")
    summary = _summary((noise,), ("mv_noise",), 1, lambda v, r, s: v)
    names = _legend(plot_sweep(summary, noise.path, "m", "t", exp9, (noise,)))
    assert f"{exp9.run('mv_noise').label} as committed, its rig.angle_noise swept" in names
    exp3 = load(spec_path("exp3"))
    t1 = Vary.parse("runs.nl_t162.controller.t1=1.6,1.62")
    summary = _summary((t1,), ("nl_t162",), 1, lambda v, r, s: v)
    names = _legend(plot_sweep(summary, t1.path, "m", "t", exp3, (t1,)))
    assert f"{exp3.run('nl_t162').label} as committed, its t1 swept" in names
    plt.close("all")


def test_the_encoder_of_zero_counts_is_named_the_ideal_encoder():
    exp3 = load(spec_path("exp3"))
    dz = Vary.parse("rig.dead_zone=0.022:0.028:3")
    counts = Vary.parse("rig.encoder_counts=0,2000")
    summary = _summary((dz, counts), ("nl_t162",), 1, lambda d, n, r, s: d)
    fig = plot_sweep(summary, dz.path, "m", "t", exp3, (dz, counts))
    titles = [ax.get_title() for ax in fig.axes if ax.get_visible()]
    assert titles == [
        "rig.encoder_counts = 0: ideal encoder (the true angle)",
        "rig.encoder_counts = 2000 counts/rev",
    ]
    plt.close(fig)


def test_a_spread_over_seeds_is_a_named_band():
    # 5 seeds per point: the 5-95 % quantiles are the band's edges, named in the legend
    vary = Vary.parse("a=1:3:3")
    summary = _summary((vary,), ("r",), 5, lambda v, r, s: v + 0.1 * s)
    fig = plot_sweep(summary, "a", "m", "t", varies=(vary,))
    (band,) = [c for c in fig.axes[0].collections if isinstance(c, PolyCollection)]
    assert band.get_label() == "r: 5-95 % of 5 seeds" and band.get_label() in _legend(fig)
    edges = band.get_paths()[0].vertices[:, 1]
    assert edges.min() == pytest.approx(1.02) and edges.max() == pytest.approx(3.38)  # q05, q95
    plt.close(fig)


def test_a_two_field_sweep_is_drawn_as_small_multiples():
    # one panel per value of the second field, sharing the y-axis; 12 lines in one axes before
    from servo_cli.record.sweep_plots import plot_sweep

    rows = pd.DataFrame(
        [
            {"a": a, "b": b, "run": "r", "seed": s, "point": 0, "m": a * b + 0.01 * s}
            for a in (1.0, 2.0, 3.0)
            for b in (10, 20, 30, 40, 50)
            for s in range(2)
        ]
    )
    fig = plot_sweep(
        summarise(rows, (Vary("a", (1.0, 2.0, 3.0)), Vary("b", (10, 20)))), "a", "m", "t"
    )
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
    rows = pd.DataFrame(
        [
            {
                "runs.suboptimal.controller.M": M,
                "run": "suboptimal",
                "seed": 0,
                "point": 0,
                "steady_err": M,
            }
            for M in (0.05, 0.1, 0.2)
        ]
    )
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
    rows = pd.DataFrame(
        [
            {x: t1, "run": run, "seed": 0, "point": 0, "rel_err_T": t1}
            for t1 in (1.6, 1.62)
            for run in ("nl_t162", "sim_nl_t162")
        ]
    )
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
        [
            {
                "a": a,
                "b": b,
                "run": r,
                "seed": 0,
                "point": 0,
                "m": np.nan if (a, b, r) == (2.0, 20, "p") else a * b,
            }
            for a in (1.0, 2.0, 3.0)
            for b in (10, 20, 30, 40)
            for r in ("p", "q")
        ]
    )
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
