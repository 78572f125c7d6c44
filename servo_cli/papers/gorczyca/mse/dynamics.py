"""Control-affine form of paper A's servo models and the derivatives the optimal solvers use.

Both models of paper A are ``dx1/dt = x2``, ``dx2/dt = gain u - drag(x2)``:

* linear model, Eqs. (2)-(3): ``gain = b``, ``drag(x2) = -a x2``;
* nonlinear model, Eqs. (15)-(16): ``gain = c``, ``drag(x2) = c (2/pi) g(x2) |arctan(alpha x2)|``.

(Named ``gain`` and ``drag``, not beta and phi: paper A's phi is the switching curve of Sec. 3.1,
``servo_cli.papers.gorczyca.phase_plane.switching_curve``.)

The smoothed characteristic is continuous at x2 = 0 but only piecewise smooth: Eq. (6) holds for
x2 < 0 and Eq. (8) for x2 > 0, and the one-sided slopes at 0 differ ((2/pi) alpha g(0+) = 65.2 and
(2/pi) alpha |g(0-)| = 43.4 with Table 1). The solvers therefore work branch by branch: ``branch =
+1`` evaluates Eq. (8) and ``branch = -1`` Eq. (6), each continued analytically across zero, so that
every arc of a solution has a smooth right-hand side and a crossing of x2 = 0 is a junction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from servo_cli.papers.gorczyca.mse.drag_kernel import drag_array
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo

Array = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def layout(coef: tuple[Any, ...], branch: int) -> tuple[tuple[Any, ...], Any, tuple[Any, ...], Any]:
    """Return (P, k1, Q, k2) of one branch of g: the one place that reads Table 1's layout.

    Eq. (8) (branch +1): P = a2..a5 (cubic), k1 = a6; Q = a7..a10 (cubic), k2 = a11. Eq. (6)
    (branch -1): P = a2..a6 (quartic), k1 = a7; Q = a8..a11 (cubic), k2 = a12. a1 is ``coef[0]``.
    """
    if branch > 0:
        return coef[1:5], coef[5], coef[6:10], coef[10]
    return coef[1:6], coef[6], coef[7:11], coef[11]


@overload
def _branch_terms(
    x2: float, coef: tuple[float, ...], branch: int
) -> tuple[float, float, float]: ...
@overload
def _branch_terms(
    x2: Array, coef: tuple[float, ...], branch: int
) -> tuple[Array, Array, Array]: ...
@overload
def _branch_terms(
    x2: Array, coef: tuple[complex, ...], branch: int
) -> tuple[ComplexArray, ComplexArray, ComplexArray]: ...
def _branch_terms(
    x2: float | Array, coef: tuple[complex, ...], branch: int
) -> tuple[Any, Any, Any]:
    """Return g, dg/dx2 and d2g/dx2^2 of one branch of g, Eq. (8) (branch +1) or Eq. (6) (-1).

    Both branches read g = a1 x + P(x) exp(k1 x) + Q(x) exp(k2 x) with polynomials P, Q; with
    E = exp(k x), (P E)' = (P' + k P) E and (P E)'' = (P'' + 2 k P' + k^2 P) E. ``x2`` is a float
    or an array, and the results are of its kind; ``coef`` may be complex (complex-step
    derivatives with respect to a coefficient, ``AffineModel.ddrag_dparam``), and the results
    are then complex. The model's own drag is ``drag_kernel``'s compiled form of these sums.
    """
    p, k1, q, k2 = layout(coef, branch)
    # floats, real or complex arrays, as x2 and coef are
    g: Any
    dg: Any
    d2g: Any
    c0: Any
    c1: Any
    c2: Any
    g, dg, d2g = coef[0] * x2, coef[0] + 0.0 * x2, 0.0 * x2
    for poly, k in ((p, k1), (q, k2)):
        c0, c1, c2 = 0.0 * x2, 0.0 * x2, 0.0 * x2  # Horner for the polynomial and 2 derivatives
        for ai in reversed(poly):
            c2 = c2 * x2 + 2.0 * c1
            c1 = c1 * x2 + c0
            c0 = c0 * x2 + ai
        e = np.exp(k * x2)
        g = g + c0 * e
        dg = dg + (c1 + k * c0) * e
        d2g = d2g + (c2 + 2.0 * k * c1 + k * k * c0) * e
    return g, dg, d2g


def dg_static(x2: ArrayLike, a_minus: tuple[float, ...], a_plus: tuple[float, ...]) -> Array:
    """Derivative dg/dx2 of the characteristic of Eqs. (6)-(8), paper A, branch by branch.

    Eq. (8) is differentiated for x2 > 0 and Eq. (6) for x2 < 0. At x2 = 0, where g jumps (dry
    friction, Eq. 7), 0 is returned: the derivative enters the model only multiplied by
    arctan(alpha x2), which vanishes there.
    """
    x = np.asarray(x2, dtype=float)
    dpos = _branch_terms(np.maximum(x, 0.0), a_plus, +1)[1]
    dneg = _branch_terms(np.minimum(x, 0.0), a_minus, -1)[1]
    return np.where(x > 0.0, dpos, np.where(x < 0.0, dneg, 0.0))


def dg_smoothed(model: NonlinearServo, x2: ArrayLike) -> Array:
    """Derivative of the smoothed characteristic (2/pi) g(x2) |arctan(alpha x2)| of Eq. (16).

    d/dx2 [(2/pi) g |arctan(alpha x2)|] = (2/pi) sgn(x2) [alpha g / (1 + alpha^2 x2^2)
    + arctan(alpha x2) g'(x2)], the bracket of the adjoint equation printed in Sec. 3.2 (which
    agrees with this derivation). It is discontinuous at x2 = 0; 0 is returned there.
    """
    x = np.asarray(x2, dtype=float)
    branch = np.where(x < 0.0, -1, 1)
    _, d, _ = AffineModel.of(model).drag(x, branch)
    return np.where(x == 0.0, 0.0, d / model.c)


@dataclass(frozen=True)
class AffineModel:
    """A servo model in the form dx1 = x2, dx2 = gain u - drag(x2) (Eqs. 2-3 or 15-16, paper A).

    Attributes
    ----------
    model : LinearServo or NonlinearServo
        The plant the form is taken from.
    gain : float
        Control gain: b (Eq. 3) or c (Eq. 16).
    p : numpy.ndarray
        The constants of the plant's compiled kernel, which ``drag`` reads.
    """

    model: LinearServo | NonlinearServo
    gain: float
    p: Array = field(compare=False, repr=False)

    @classmethod
    def of(cls, model: LinearServo | NonlinearServo) -> AffineModel:
        """Return the control-affine form of a plant of ``servo_cli.papers.gorczyca.plants``."""
        p = np.ascontiguousarray(model.kernel()[1][0])
        return cls(model=model, gain=model.b if isinstance(model, LinearServo) else model.c, p=p)

    @property
    def has_branches(self) -> bool:
        """True for the nonlinear model, whose drag changes formula at x2 = 0."""
        return isinstance(self.model, NonlinearServo)

    @overload
    def drag(self, x2: float, branch: int = 1) -> tuple[float, float, float]: ...
    @overload
    def drag(self, x2: Array, branch: ArrayLike = 1) -> tuple[Array, Array, Array]: ...
    def drag(self, x2: float | Array, branch: ArrayLike = 1) -> tuple[Any, Any, Any]:
        """Return drag, ddrag/dx2 and d2drag/dx2^2 on the given branch (+1: Eq. 8, -1: Eq. 6).

        For the nonlinear model drag = c s (2/pi) g_s(x2) arctan(alpha x2) with s the branch:
        equal to c (2/pi) g(x2) |arctan(alpha x2)| of Eq. (16) wherever s = sgn(x2); computed by
        ``drag_kernel.drag_array`` (portable exp and arctan). A float ``x2`` and ``branch`` give
        floats (the ODE right-hand sides), arrays give arrays of their broadcast shape.
        """
        m = self.model
        scalar = np.ndim(x2) == 0 and np.ndim(branch) == 0
        x, s = np.broadcast_arrays(np.asarray(x2, dtype=float), np.asarray(branch, dtype=float))
        if isinstance(m, LinearServo):
            terms = np.stack((-m.a * x, np.full_like(x, -m.a), np.zeros_like(x)))
        else:
            flat = drag_array(
                np.ascontiguousarray(x.ravel()), np.ascontiguousarray(s.ravel()), self.p
            )
            terms = flat.reshape(3, *x.shape)
        if scalar:
            return float(terms[0]), float(terms[1]), float(terms[2])
        return terms[0], terms[1], terms[2]

    def ddrag_dparam(self, x2: ArrayLike, branch: ArrayLike, name: str) -> Array:
        """Return d drag / d p for a model parameter ``name`` at fixed x2 (for sensitivities).

        ``name`` is ``"c"`` or a Table 1 coefficient ``"a7+"``, ``"a3-"`` (1-based as in the
        paper; the ``+`` column is Eq. 8, the ``-`` column Eq. 6). Coefficient derivatives use a
        complex step, exact to rounding. The control gain's own dependence on c (gain = c) is
        handled by the caller.
        """
        x = np.asarray(x2, dtype=float)
        m = self.model
        if not isinstance(m, NonlinearServo):
            raise ValueError(
                f"parameter {name!r}: sensitivities are defined for the nonlinear model"
            )
        s = np.broadcast_to(np.asarray(branch), x.shape)
        if name == "c":
            return self.drag(x, s)[0] / m.c
        i, side = int(name[1:-1]) - 1, name[-1]
        coef = np.array(m.a_plus if side == "+" else m.a_minus, dtype=complex)
        coef[i] += 1e-30j
        dg = _branch_terms(x, tuple(coef), +1 if side == "+" else -1)[0].imag / 1e-30
        on_branch = (s > 0) if side == "+" else (s < 0)
        k = m.c * m.friction_scale * (2.0 / np.pi) * s
        return np.where(on_branch, k * dg * np.arctan(m.alpha * x), 0.0)
