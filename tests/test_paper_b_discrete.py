"""The four discrete models of Sec. 3, paper B, against the exact ZOH discretisation."""

import numpy as np
import pytest

from servo_cli.papers.mirsalim.analyses.discrete import (
    eq18,
    eq22,
    eq23,
    eq23_difference,
    eq24,
    exactness,
    missing_input_error,
    one_step_errors,
    zoh_difference,
    zoh_state_space,
)
from servo_cli.papers.mirsalim.params import design_coefficients, nominal

ALPHA = design_coefficients(nominal()).alpha  # -1.815 1/s
DELTAS = [0.005, 0.01, 0.02, 0.05, 0.1]


@pytest.mark.parametrize("Delta", DELTAS)
def test_exact_models_equal_the_zoh_discretisation(Delta):
    # Eq. (23) is cont2discrete's (Phi, Gamma) entry by entry; Eq. (24) its input-output form
    Phi, Gamma = eq23(ALPHA, Delta)
    Phi_z, Gamma_z = zoh_state_space(ALPHA, Delta)
    assert np.allclose(Phi, Phi_z, rtol=1e-12, atol=0.0)
    assert np.allclose(Gamma, Gamma_z, rtol=1e-12, atol=0.0)
    exact = zoh_difference(ALPHA, Delta).coefficients()
    assert np.allclose(eq24(ALPHA, Delta).coefficients(), exact, rtol=1e-12, atol=0.0)
    assert np.allclose(eq23_difference(ALPHA, Delta).coefficients(), exact, rtol=1e-12, atol=0.0)
    e = exactness(ALPHA, Delta)
    assert max(e["eq23"], e["eq24"], e["eq23_state_space"]) < 1e-12


def test_zoh_coefficients_in_closed_form():
    # partial fractions of 1 / (s^2 (s - alpha)): a1 = 1 + E, a2 = -E, n1, n0 = Delta^2 / 2 + ...
    Delta = 0.01
    E = np.exp(ALPHA * Delta)
    z = zoh_difference(ALPHA, Delta)
    assert (z.a1, z.a2) == pytest.approx((1 + E, -E), rel=1e-14)
    assert z.n1 == pytest.approx(Delta**2 / 2 + ALPHA * Delta**3 / 6, rel=1e-4)
    assert z.n0 == pytest.approx(Delta**2 / 2 + ALPHA * Delta**3 / 3, rel=1e-4)


@pytest.mark.parametrize("Delta", DELTAS)
def test_approximate_models_are_not_exact(Delta):
    e = exactness(ALPHA, Delta)
    # both lack the u_{k+1} term (n1 = Delta^2 / 2 + ...): 100 % of the input coefficient scale;
    # Eq. (18) also has a wrong static gain Delta^2 against (E - 1) Delta / alpha
    assert e["eq22"] == pytest.approx(1.0, abs=1e-9)
    assert e["eq18"] == pytest.approx(1.0 + abs(ALPHA) * Delta, rel=0.05)
    # Eq. (22) has the exact a's; Eq. (18) their first-order Taylor form (Sec. 3.2)
    z, m22, m18 = zoh_difference(ALPHA, Delta), eq22(ALPHA, Delta), eq18(ALPHA, Delta)
    assert (m22.a1, m22.a2) == pytest.approx((z.a1, z.a2), rel=1e-14)
    assert m18.a1 - z.a1 == pytest.approx(-((ALPHA * Delta) ** 2) / 2, rel=0.1)


def test_eq22_reduces_to_eq18_with_two_taylor_terms():
    # Sec. 3.2: replacing exp(alpha Delta) by 1 + alpha Delta in Eq. (22) gives Eq. (18)
    Delta = 0.01
    E = 1 + ALPHA * Delta
    m18 = eq18(ALPHA, Delta)
    assert (m18.a1, m18.a2, m18.n0) == pytest.approx((E + 1, -E, Delta / ALPHA * (E - 1)))


@pytest.mark.parametrize("Delta", [0.002, 0.005, 0.01])
def test_one_step_error_of_the_approximate_models_on_a_sine(Delta):
    # for u = sin(w t) the exact model weights u_{k+1} and u_k by Delta^2 / 2 each; Eqs. (18) and
    # (22) put Delta^2 on u_k: an error of Delta^2 (u_{k+1/2} - u_k) ~ Delta^3 w / 2 cos(w t)
    # against a second difference of Delta^2 sin(w t), so a relative RMS error of w Delta / 2
    f = 1.0
    t = np.arange(round(10 / Delta)) * Delta
    u = 500.0 * np.sin(2 * np.pi * f * t)
    err = one_step_errors(ALPHA, Delta, u)
    for name in ("eq18", "eq22"):
        assert err[name]["rel"] == pytest.approx(np.pi * f * Delta, rel=0.06), name
    for name in ("eq23", "eq24"):
        assert err[name]["rel"] < 1e-10, name


@pytest.mark.parametrize("Delta", [0.002, 0.01])
@pytest.mark.parametrize("f", [0.2, 1.0])
def test_the_missing_input_term_is_eq22s_one_step_error(f, Delta):
    # Eq. (22) has the exact a1, a2 and lacks only the u_k+1 term: its relative one-step error
    # is missing_input_error, pi f Delta sqrt(1 + (alpha / (2 pi f))^2), because the second
    # difference follows theta'' = s / (s - alpha) u (Eq. 12), not u; pi f Delta alone is 4 % low
    # at 1 Hz and 44 % low at 0.2 Hz (the 3 % left: the transient from rest within 20 s)
    t = np.arange(round(20 / Delta)) * Delta
    err = one_step_errors(ALPHA, Delta, 500.0 * np.sin(2 * np.pi * f * t))
    assert err["eq22"]["rel"] == pytest.approx(missing_input_error(ALPHA, f, Delta), rel=0.03)
