"""The self-tuner's edges (paper B, Secs. 5-6): the designed polynomials in closed form, the
validity of an estimate, the first RLS update, the fall-back to the last valid design."""

import math

import numpy as np
import pytest

from servo_cli.errors import SolverError
from servo_cli.papers.mirsalim.controllers.rls import parameters_of
from servo_cli.papers.mirsalim.controllers.selftuning import (
    MinimumVarianceSelfTuner,
    PulseReference,
    SelfTuner,
    diophantine,
    double_pole,
    mv_design,
    sylvester_det,
)
from servo_cli.papers.mirsalim.params import nominal

P = nominal()
Q = parameters_of(P)  # Eq. (26) corrected: b1, b2 about 1e-3, a1, a2 near 2, -1


def test_double_pole_is_the_square_of_q_minus_exp_of_minus_omega_delta():
    z = math.exp(-10.0 * 0.01)
    assert double_pole(10.0, 0.01) == pytest.approx([1.0, -2.0 * z, z * z], rel=1e-15)
    assert np.roots(double_pole(10.0, 0.01)) == pytest.approx([z, z], rel=1e-7)


def test_a_scalar_pulse_is_a_float():
    u = PulseReference(amplitude=0.5, period=4.0)(0.0)
    assert type(u) is float and u == 0.5


def _near_common_root(eps):
    # B(q) = (q - 0.9)(q - 0.5) and the zero of A(q) = b1 q + b2 at 0.9 (1 + eps), with b1 of
    # paper B's size: the resultant relative to b1^2 + b2^2 is of the order of eps
    b1 = float(Q[2])
    B = np.array([-1.4, 0.45])
    A = np.array([b1, -0.9 * (1 + eps) * b1])
    det = float(sylvester_det(np.concatenate((A, B))[None, :])[0])
    return B, A, abs(det) / (A[0] ** 2 + A[1] ** 2)


@pytest.mark.parametrize(
    ("eps", "solvable"), [(1e-6, True), (5e-11, True), (1e-14, False), (0.0, False)]
)
def test_a_resultant_below_1e_12_of_the_zeros_size_is_a_common_root(eps, solvable):
    B, A, relative = _near_common_root(eps)
    assert bool(relative > 1e-12) is solvable  # the regime the case is meant for
    D = np.array([-1.0, 0.3, 0.0])
    if solvable and relative < 1e-9:  # ill-conditioned, yet unique: solved, not refused
        assert np.all(np.isfinite(diophantine(B, A, D)))
    elif solvable:
        r0, s1, s2 = diophantine(B, A, D)
        # B R + A S = D: q^3 + D1 q^2 + D2 q + D3 (Eq. 38)
        closed = np.polyadd(np.polymul([1, *B], [1, r0[0]]), np.polymul(A, [s1[0], s2[0]]))
        assert closed == pytest.approx([1.0, *D], abs=1e-9)
    else:
        with pytest.raises(SolverError, match=r"Eq. \(38\): A\(q\) and B\(q\) have a common"):
            diophantine(B, A, D)


def _q(a1, a2, b1, b2, c1=0.0, c2=0.0):
    return np.array([[a1, a2, b1, b2, c1, c2]])


def test_an_estimate_is_valid_with_no_common_root_and_a_positive_voltage_gain():
    b1, b2 = float(Q[2]), float(Q[3])
    valid = SelfTuner._valid
    assert valid(Q[None, :])[0]
    assert valid(_q(Q[0], Q[1], b1, b2, c1=-10.0, c2=-10.0))[0]  # gravity terms do not count
    assert not valid(_q(Q[0], Q[1], -b1, -b2))[0]  # A(1) = b1 + b2 < 0: the wrong sign
    assert not valid(_q(Q[0], Q[1], b1, -b1))[0]  # A(1) = 0
    # a zero of A at a root of B = q^2 - a1 q - a2: (q - 0.9)(q - 0.5)
    for eps, ok in ((1e-6, True), (1e-14, False)):
        assert bool(valid(_q(1.4, -0.45, b1, -0.9 * (1 + eps) * b1))[0]) is ok


def _tuner(lam=1.0, P0=1000.0):
    ref = PulseReference(amplitude=0.5, period=4.0)
    C = double_pole(P["omega_c"], P["Delta"])
    return MinimumVarianceSelfTuner(reference=ref, q0=Q, P0=P0, V_max=6.0, g=P["g"], lam=lam, C=C)


def _drive(tuner, thetas):
    tuner.reset(1)
    for k, theta in enumerate(thetas):
        tuner(k * 0.01, np.array([[theta, 0.0]]))
    return tuner.estimates[0]


THETAS = [0.0, 0.01, 0.03, 0.07, 0.12, 0.18, 0.25]


def test_rls_starts_at_the_second_sample_and_forgets_with_lambda():
    # the regressor of the first sample holds the loop's assumed past (rest), not a measured
    # one: Phi_0 -> theta_1 is not fitted; from k = 2 on every sample is
    q = _drive(_tuner(), THETAS)
    assert np.array_equal(q[0], Q) and np.array_equal(q[1], Q)
    assert not np.array_equal(q[2], Q)
    assert not np.array_equal(_drive(_tuner(lam=0.9), THETAS)[-1], q[-1])


def test_an_invalid_estimate_keeps_the_last_valid_design(monkeypatch):
    tuner = _tuner()
    tuner.reset(1)
    first = mv_design(Q, tuner.C)
    bad = _q(Q[0], Q[1], float(Q[2]), -float(Q[2]))  # A(1) = 0
    monkeypatch.setattr(tuner._rls, "update", lambda phi, y, active=None: bad)
    for k, theta in enumerate(THETAS[:4]):
        tuner(k * 0.01, np.array([[theta, 0.0]]))
    assert np.array_equal(tuner._q_used, Q[None, :])
    assert tuner._design.r0 == pytest.approx(first.r0, rel=0, abs=0)


def test_an_invalid_initial_estimate_is_one_error():
    tuner = _tuner()
    object.__setattr__(tuner, "q0", np.array([Q[0], Q[1], Q[2], -Q[2], 0.0, 0.0]))
    with pytest.raises(SolverError, match="the initial estimate q0 gives no valid design"):
        tuner.reset(1)


def test_the_recorded_command_is_the_reference_of_each_sample_and_fixed_entries_stay_fixed():
    # signals()["u_c"] holds u_c(k) of every call, here across three switches of a 0.04 s pulse
    # (u_c(k - 1) would lag one sample behind); an entry left out of ``estimated`` starts with
    # P_0 = 0 on its diagonal (rls.RLS), so RLS never moves it from q0
    ref = PulseReference(amplitude=0.5, period=0.04)
    C = double_pole(P["omega_c"], P["Delta"])
    fixed = np.array([1.0, 1.0, 0.0, 0.0, 1.0, 1.0])
    tuner = MinimumVarianceSelfTuner(
        reference=ref, q0=Q, P0=1000.0, V_max=6.0, g=P["g"], C=C, estimated=fixed
    )
    tuner.reset(1)
    times = [k * 0.01 for k in range(len(THETAS))]
    for t, theta in zip(times, THETAS, strict=True):
        tuner(t, np.array([[theta, 0.0]]))
    assert tuner.signals()["u_c"][0].tolist() == [ref(t) for t in times]
    q = tuner.estimates[0]
    assert np.all(np.isfinite(q)) and np.array_equal(q[:, 2:4], np.tile(Q[2:4], (q.shape[0], 1)))
    assert not np.array_equal(q[-1, :2], Q[:2])  # the estimated ones did move


def _with_resultant(ratio, b1=0.5, b2=-0.3, a1=1.4):
    # q whose resultant det = b2^2 + a1 b1 b2 - a2 b1^2 (sylvester_det of (b1, b2, -a1, -a2))
    # is ``ratio`` times the threshold 1e-12 (b1^2 + b2^2) of a common root
    det = ratio * 1e-12 * (b1**2 + b2**2)
    return _q(a1, (b2**2 + a1 * b1 * b2 - det) / b1**2, b1, b2)


def test_the_common_root_threshold_is_1e_12_of_b1_squared_plus_b2_squared_row_by_row():
    # a resultant twice the threshold is valid, 0.7 of it is not, in either row of one call; a
    # voltage gain b1 + b2 of exactly 0 is not valid, and each row's own gain decides (a row
    # of gain -0.1 beside one of +0.2 is not valid although their sum is positive)
    valid = SelfTuner._valid
    rows = np.vstack((_with_resultant(2.0), _with_resultant(0.7)))
    assert valid(rows).tolist() == [True, False]
    assert valid(np.vstack((_with_resultant(2.0), _with_resultant(0.7)))[::-1]).tolist() == [
        False,
        True,
    ]
    assert not valid(_with_resultant(1e6, b1=0.5, b2=-0.5))[0]
    gains = np.vstack((_with_resultant(1e6), _with_resultant(1e6, b1=0.2, b2=-0.3)))
    assert valid(gains).tolist() == [True, False]
    D = np.array([-1.0, 0.3, 0.0])
    for ratio, solvable in ((2.0, True), (0.7, False)):
        q = _with_resultant(ratio)[0]
        B, A = -q[:2], q[2:4]
        if solvable:
            assert np.all(np.isfinite(diophantine(B, A, D)))
        else:
            with pytest.raises(SolverError, match="common"):
                diophantine(B, A, D)
