"""Paper A's parameter table, in SI units, each value with its source.

This module is the one place where paper A's numbers enter the code. Experiments change them
through the ``[params]`` section of their spec (``servo run exp3 --set params.c=3.05``); nothing
else in the package holds a model constant.

Paper A: Gorczyca, Hajduk, Kolek, "Optimal Control of a Laboratory DC Servo Motor".
"""

from __future__ import annotations

from types import MappingProxyType

from servo_cli.kinds.registry import Param

# Table 1 of paper A, column a_i^- (x2 < 0, Eq. 6), as printed.
A_MINUS: tuple[float, ...] = (
    2.5484639892834e-1,
    -7.5967949432579e-2,
    1.290788993123314e-1,
    1.271609252756195,
    25.08717694766549,
    -6.2813551689544e-2,
    9.18,
    7.829080981244007e-3,
    7.100659281016790e-3,
    2.141349009154247e-3,
    2.153682576940481e-4,
    -1.52,
)

# Table 1 of paper A, column a_i^+ (x2 > 0, Eq. 8), with ONE CORRECTION: a_7^+ is printed as
# +1.454448710668103e-1; it is used here as -1.454448710668103e-1 (a lost minus sign).
#
# Evidence (reproduced by tests/test_params.py and tests/test_timeoptimal.py):
# * As printed, g(1) = 1.508 > 1: with |u| <= 1 the model's top speed (g(x2) = 1) would be
#   0.687 rad/s, so reaching x1f = 10 pi / 9 rad takes at least 5.08 s (the time-optimal horizon
#   is 5.49 s), against the paper's T = 2.2713 s and the linear model's 2.30 s. The dry-friction
#   jump g(0+) = a2+ + a7+ would be 0.393, six times the printed g(0-) = -0.068.
# * With a_7^+ negated: g is increasing on (0, 3.8], g(0+) = 0.102 (against |g(0-)| = 0.068), the
#   top speed is 3.877 rad/s (against 3.85 rad/s for x2 < 0 and b / |a| = 3.84 rad/s in the
#   linear model), and the time-optimal solution of Section 3.2 becomes t1 = 1.607 s,
#   T = 2.2916 s with c = 2.99.
# * Of the 143 single edits of the a+ column tried (a sign flip, a power of ten from 1e-3 to
#   1e3, or both, on each coefficient), this one comes closest to the paper's
#   (t1, T) = (1.596, 2.2713) s; the next-best is 16 times further away in |dt1| + |dT|.
# * With c = 3.05 instead of the printed 2.99, this g reproduces both printed values of Sec. 3.2:
#   T = 2.2713 s to its last digit and t1 = 1.5966 s, 6e-4 s above the printed 1.596: one
#   parameter matching two numbers at once is evidence that the shape of g is the authors'.
#   (c itself is kept at 2.99; exp2 reports the difference, analysis c305.)
A_PLUS_PRINTED: tuple[float, ...] = (
    5.354005768873343e-1,
    2.478875435258108e-1,
    2.016835713871144,
    4.469844387253860e-1,
    20.59405537372022,
    -6.62,
    1.454448710668103e-1,
    9.198608118171837e-2,
    -2.04249100965408e-2,
    1.580083444571437e-3,
    1.46,
)
A_PLUS: tuple[float, ...] = (*A_PLUS_PRINTED[:6], -A_PLUS_PRINTED[6], *A_PLUS_PRINTED[7:])

_SEC2 = "paper A, Sec. 2.1"

PAPER_A: MappingProxyType[str, Param] = MappingProxyType(
    {
        "Ts": Param(1.3, "s", f"{_SEC2}: motor time constant T_s"),
        "n": Param(30.0, "-", f"{_SEC2}: gear ratio"),
        "Ks": Param(0.016, "rad/(V s)", f"{_SEC2}: motor gain K_s"),
        "vmax": Param(8.0, "V", f"{_SEC2}: amplifier saturation, u = v / vmax"),
        "c": Param(2.99, "rad/s^2", "paper A, Sec. 2.2, Eq. (5): identified from step responses"),
        "alpha": Param(1000.0, "s/rad", "paper A, Sec. 3.2, Eq. (16): arctan smoothing of g"),
        "a7p": Param(
            A_PLUS[6],
            "-",
            "paper A, Table 1, a7+ with its sign corrected (see A_PLUS); a spec "
            "may vary it alone, the other coefficients stay those of Table 1",
        ),
        "q1": Param(50.0, "1/rad^2", "paper A, Eq. (10): weight of (x1 - x1f)^2"),
        "q2": Param(1.0, "s^2/rad^2", "paper A, Eq. (10): weight of x2^2"),
        "R": Param(
            240.0, "-", "paper A, Sec. 3.5: weight of u^2 in Eq. (10) (printed 'rad^2/s^2')"
        ),
        "x1f": Param(10.0 * 3.141592653589793 / 9.0, "rad", "paper A, Eq. (9): target angle"),
        "x2f": Param(0.0, "rad/s", "paper A, Eq. (9): target velocity"),
    }
)
"""Paper A's scalar parameters. Table 1 is held in ``A_MINUS`` and ``A_PLUS``."""


def linear_coefficients(Ts: float, n: float, Ks: float, vmax: float) -> tuple[float, float]:
    """Return ``(a, b)`` of the linear model, Eq. (3), paper A.

    ``a = -1 / Ts`` and ``b = vmax n Ks / Ts``; with the printed values a = -0.7692 1/s and
    b = 2.954 rad/s^2, as the paper states.
    """
    return -1.0 / Ts, vmax * n * Ks / Ts
