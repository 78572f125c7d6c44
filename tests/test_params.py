"""Paper A's parameter table and g(x2) of Eqs. (6)-(8) against Table 1."""

import math

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid
from scipy.optimize import brentq

from servo_cli.papers.gorczyca.params import (
    A_MINUS,
    A_PLUS,
    A_PLUS_PRINTED,
    PAPER_A,
    linear_coefficients,
)
from servo_cli.papers.gorczyca.phase_plane import nonlinear_time_optimal
from servo_cli.papers.gorczyca.plants import NonlinearServo, g_static


def test_linear_coefficients_match_the_papers_rounded_values():
    # Sec. 2.1: "which gives a = -0,7692 s^-2, and b = 2,954 rad/s^2"
    a, b = linear_coefficients(1.3, 30, 0.016, 8)
    assert a == pytest.approx(-0.7692, abs=5e-5)
    assert b == pytest.approx(2.954, abs=5e-4)


def test_every_parameter_has_a_unit_and_a_source():
    for name, p in PAPER_A.items():
        assert p.unit and p.source, name


def _g_plus_by_hand(x: float, a: tuple[float, ...]) -> float:
    # Eq. (8) written out term by term, independently of the Horner form in plants.py
    return (
        a[0] * x
        + (a[1] + a[2] * x + a[3] * x**2 + a[4] * x**3) * math.exp(a[5] * x)
        + (a[6] + a[7] * x + a[8] * x**2 + a[9] * x**3) * math.exp(a[10] * x)
    )


def _g_minus_by_hand(x: float, a: tuple[float, ...]) -> float:
    # Eq. (6) written out term by term
    return (
        a[0] * x
        + (a[1] + a[2] * x + a[3] * x**2 + a[4] * x**3 + a[5] * x**4) * math.exp(a[6] * x)
        + (a[7] + a[8] * x + a[9] * x**2 + a[10] * x**3) * math.exp(a[11] * x)
    )


@pytest.mark.parametrize("x", [1e-6, 0.3, 1.0, 2.5, 3.5])
def test_g_matches_eqs_6_to_8_term_by_term(x):
    assert g_static(x, A_MINUS, A_PLUS) == pytest.approx(_g_plus_by_hand(x, A_PLUS), rel=1e-13)
    assert g_static(-x, A_MINUS, A_PLUS) == pytest.approx(_g_minus_by_hand(-x, A_MINUS), rel=1e-13)
    assert g_static(0.0, A_MINUS, A_PLUS) == 0.0  # Eq. (7)


def test_dry_friction_jump_from_table_1():
    # g(0+) = a2+ + a7+ and g(0-) = a2- + a8- (the exponentials are 1 at zero)
    assert g_static(1e-12, A_MINUS, A_PLUS) == pytest.approx(
        0.2478875435258108 - 0.1454448710668103, abs=1e-10
    )
    assert g_static(-1e-12, A_MINUS, A_PLUS) == pytest.approx(
        -7.5967949432579e-2 + 7.829080981244007e-3, abs=1e-10
    )


def test_only_a7_plus_is_corrected_and_only_its_sign():
    diff = [i for i, (p, c) in enumerate(zip(A_PLUS_PRINTED, A_PLUS, strict=True)) if p != c]
    assert diff == [6]
    assert A_PLUS[6] == -A_PLUS_PRINTED[6]


def _top_speed(a_plus: tuple[float, ...], sign: float = 1.0) -> float:
    # the velocity where u = sign can no longer accelerate the model of Eq. (16)
    model = NonlinearServo(c=2.99, alpha=1000.0, a_minus=A_MINUS, a_plus=a_plus)
    return brentq(lambda v: model.g(v) - sign, *sorted((sign * 1e-6, sign * 6.0)))


def test_printed_table_gives_an_impossibly_slow_motor():
    # As printed, g(1) > 1: u = 1 cannot hold 1 rad/s; top speed 0.687 rad/s, so the target
    # 10 pi / 9 rad needs at least 5.08 s, against the paper's T = 2.27 s.
    assert g_static(1.0, A_MINUS, A_PLUS_PRINTED) == pytest.approx(1.508, abs=1e-3)
    v_top = _top_speed(A_PLUS_PRINTED)
    assert v_top == pytest.approx(0.687, abs=1e-3)
    assert (10 * np.pi / 9) / v_top > 5.0


def test_corrected_table_gives_a_motor_like_the_linear_model():
    # top speed for x2 > 0 close to b / |a| = 3.84 rad/s of the linear model and to the
    # x2 < 0 branch's 3.85 rad/s (Table 1's a- column, not corrected); g increasing on (0, 3.8]
    assert _top_speed(A_PLUS) == pytest.approx(3.877, abs=1e-3)
    assert _top_speed(A_PLUS, sign=-1.0) == pytest.approx(-3.85, abs=0.01)
    x = np.linspace(1e-4, 3.8, 2000)
    assert np.all(np.diff(g_static(x, A_MINUS, A_PLUS)) > 0)


def _time_optimal(a_plus: tuple[float, ...], c: float = 2.99):
    model = NonlinearServo(c=c, alpha=1000.0, a_minus=A_MINUS, a_plus=a_plus)

    def accel(x2, u):
        return float(model.rhs(np.array([[0.0, x2]]), np.array([u]))[0, 1])

    return nonlinear_time_optimal(accel, 10 * np.pi / 9)


def _coarse_time_optimal(a_plus: tuple[float, ...], c: float = 2.99) -> tuple[float, float]:
    """(t1, T) of the rest-to-rest problem by trapezoidal phase-plane integrals (1e-4 s)."""
    model = NonlinearServo(c=c, alpha=1000.0, a_minus=A_MINUS, a_plus=a_plus)
    grid = np.linspace(1e-4, 8.0, 8000)
    with np.errstate(over="ignore", invalid="ignore"):
        above = np.flatnonzero(~(model.g(grid) < 1.0))
        v_top = grid[above[0]] if above.size else 8.0
        x = np.concatenate(
            ([0.0], np.geomspace(1e-7, 1e-2, 400), np.linspace(0.0101, v_top, 20000))
        )
        g = model.g(x)
    below_top = np.cumprod(g < 1.0).astype(bool)  # up to the first point where u = 1 stalls
    x, g = x[below_top], g[below_top]
    if not np.all(np.isfinite(g)) or np.any(1.0 + g <= 0.0):
        return math.nan, math.nan  # u = -1 cannot brake the model on this branch
    up, down = 1.0 / (c * (1.0 - g)), 1.0 / (c * (1.0 + g))
    angle = cumulative_trapezoid(x * (up + down), x, initial=0.0)
    if angle[-1] < 10 * np.pi / 9:
        return math.nan, math.nan
    V = np.interp(10 * np.pi / 9, angle, x)
    t_up = np.interp(V, x, cumulative_trapezoid(up, x, initial=0.0))
    t_down = np.interp(V, x, cumulative_trapezoid(down, x, initial=0.0))
    return float(t_up), float(t_up + t_down)


def test_the_sign_of_a7_plus_is_the_best_single_edit_of_table_1():
    # the evidence in params.py: every single edit (sign flip, power of ten 1e-3..1e3, or both)
    # of the a+ column, scored by |t1 - 1.596| + |T - 2.2713| against Sec. 3.2 of paper A
    scores = {}
    for i in range(len(A_PLUS_PRINTED)):
        for k in range(-3, 4):
            for s in (1.0, -1.0):
                if k == 0 and s == 1.0:
                    continue
                a = list(A_PLUS_PRINTED)
                a[i] *= s * 10.0**k
                t1, T = _coarse_time_optimal(tuple(a))
                if math.isfinite(T):
                    scores[(i + 1, k, s)] = abs(t1 - 1.596) + abs(T - 2.2713)
    ranked = sorted(scores, key=scores.get)
    assert ranked[0] == (7, 0, -1.0)
    assert scores[ranked[0]] == pytest.approx(0.0315, abs=5e-4)  # (1.6072, 2.2916) s
    assert scores[ranked[1]] > 10 * scores[ranked[0]]


def test_corrected_table_with_c_305_gives_the_papers_horizon_and_switch():
    sol = _time_optimal(A_PLUS, c=3.05)
    assert sol.T == pytest.approx(2.2713, abs=5e-5)
    assert sol.t1 == pytest.approx(1.596, abs=1e-3)
