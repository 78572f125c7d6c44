"""The papers' figures as a reader sees them (issue 30): nothing covered, off the image or on
a border, and words that follow the numbers."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.text import Text
from matplotlib.transforms import Bbox

import servo_cli
from servo_cli.papers.mirsalim.figures import effect_words
from servo_cli.record.outputs import STYLE


def _figure(experiment: str, name: str, overrides: list[str] | None = None) -> Figure:
    with plt.rc_context(STYLE):
        fig = servo_cli.run(experiment, overrides=overrides).plot(name)[name]
        fig.canvas.draw()  # the layout as saved
    return fig


def _covered(ax: Axes, box: Bbox) -> int:
    """How many shown points of ``ax``'s lines (inside its frame) lie inside the display box."""
    count = 0
    for line in ax.get_lines():
        xy = np.column_stack([np.asarray(v, dtype=float) for v in line.get_data()])
        x, y = line.get_transform().transform(xy[np.all(np.isfinite(xy), axis=1)]).T
        x0, x1 = max(box.x0, ax.bbox.x0), min(box.x1, ax.bbox.x1)
        y0, y1 = max(box.y0, ax.bbox.y0), min(box.y1, ax.bbox.y1)
        count += int(np.sum((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)))
    return count


def test_g_characteristic_keeps_its_words_inside_and_off_the_curves():
    # exp1: the annotation on the printed a+ column ran past the right edge of the image, and
    # the legend covered the top of the printed curve
    fig = _figure("exp1", "g_characteristic")
    (ax,) = fig.axes
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    (note,) = ax.texts
    words = Text.get_window_extent(note, renderer)  # the text, without its arrow
    assert ax.bbox.contains(*words.p0) and ax.bbox.contains(*words.p1)
    legend = ax.get_legend()
    assert legend is not None and _covered(ax, legend.get_window_extent(renderer)) == 0
    assert _covered(ax, words) == 0
    plt.close(fig)


def test_the_papers_marks_on_fig_6_sit_inside_the_frames():
    # exp4: the steady errors are drawn at the end of the runs (6 s), the frame ended 0.24 s
    # later (3.8 % of its width: the marks touched it); at least 5 % inside, inset too
    fig = _figure("exp4", "optimal_vs_suboptimal")
    main = fig.axes[0]
    (inset,) = main.child_axes
    for ax in (main, inset):
        marks = [ln for ln in ax.get_lines() if ln.get_linestyle() == "None"]
        assert len(marks) == 2
        lo, hi = ax.get_xlim()
        assert all(float(ln.get_xdata()[0]) <= hi - 0.05 * (hi - lo) for ln in marks)
    plt.close(fig)


def test_the_kappa_panel_of_exp10_has_no_legend_over_its_curves():
    # the kappa legend (lower right) covered the rig's curve from 15 to 30 s; the true value is
    # named in the one legend above the plots
    fig = _figure("exp10", "tracking", ["t_final=10"])
    angle, _, kappa = fig.axes
    assert kappa.get_legend() is None
    legend = angle.get_legend()
    assert legend is not None and "true: 0 (no gravity)" in [t.get_text() for t in legend.texts]
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    assert all(_covered(ax, legend.get_window_extent(renderer)) == 0 for ax in fig.axes)
    plt.close(fig)


@pytest.mark.parametrize(
    ("effect", "words"),
    [
        (-0.241, "MV worse by 24.1%"),
        (0.441, "MV better by 44.1%"),
        (0.0004, "MV = PP to 0.1%"),
        (-0.0004, "MV = PP to 0.1%"),
        (0.0005, "MV better by 0.1%"),
    ],
)
def test_a_claims_effect_is_said_in_words_that_follow_its_sign(effect, words):
    # exp9's panel titles said "MV better by -24.1%": MV is worse
    assert effect_words(effect) == words
