"""servo_cli.numerics.portable against mpmath, and the same bits under every arithmetic this machine
offers.

The accuracy bound is an independent high-precision library's value (mpmath at 120 bits); the
portability is shown by running the same inputs under another numpy SIMD level, glibc without
FMA and numba's generic x86-64 target, where numpy's and the C library's own functions do
change (the control that shows the comparison can fail).
"""

import math
import os
import re
import subprocess
import sys

import mpmath
import numba
import numpy as np
import pytest

from servo_cli.numerics import portable

mpmath.mp.prec = 120
RNG = np.random.default_rng(20261217)

U = RNG.uniform
CASES = {
    "sin": (
        mpmath.sin,
        [U(-4, 4, 400), U(-1e4, 1e4, 200), np.arange(1, 60) * np.pi / 2, U(-1e-5, 1e-5, 50)],
    ),
    "exp": (mpmath.exp, [U(-5, 5, 400), U(-700, 700, 200), U(-1e-9, 1e-9, 50)]),
    "log": (mpmath.log, [U(1e-3, 5, 400), 10 ** U(-300, 300, 200), 1 + U(-1e-6, 1e-6, 50)]),
    "log1p": (mpmath.log1p, [U(-0.999, 5, 400), 10 ** U(-20, 300, 200), U(-1e-9, 1e-9, 50)]),
    "arctan": (mpmath.atan, [U(-5, 5, 400), 10 ** U(-20, 30, 100), -(10 ** U(-20, 30, 100))]),
}
CASES = {k: (f, np.concatenate(parts)) for k, (f, parts) in CASES.items()}


def ulp_errors(name):
    reference, xs = CASES[name]
    got = getattr(portable, name)(xs)
    out = []
    for x, y in zip(xs, got, strict=True):
        exact = reference(mpmath.mpf(float(x)))
        out.append(float(abs(mpmath.mpf(float(y)) - exact) / math.ulp(float(exact))))
    return np.array(out)


@pytest.mark.parametrize("name", sorted(CASES))
def test_within_one_ulp_of_the_exact_value(name):
    errors = ulp_errors(name)
    assert errors.max() < 1.0, f"{name}: {errors.max():.3f} ulp"


@pytest.mark.parametrize(
    ("name", "x", "expected"),
    [
        ("exp", 0.0, 1.0),
        ("exp", -math.inf, 0.0),
        ("exp", math.inf, math.inf),
        ("exp", 710.0, math.inf),
        ("exp", -746.0, 0.0),
        ("log", 1.0, 0.0),
        ("log", 0.0, -math.inf),
        ("log", -1.0, math.nan),
        ("log", math.inf, math.inf),
        ("log1p", 0.0, 0.0),
        ("log1p", -1.0, -math.inf),
        ("log1p", -2.0, math.nan),
        ("sin", 0.0, 0.0),
        ("sin", math.inf, math.nan),
        ("sin", 2e6, math.nan),
        ("arctan", math.inf, math.pi / 2),
        ("arctan", -math.inf, -math.pi / 2),
        ("arctan", 0.0, 0.0),
    ],
)
def test_special_values(name, x, expected):
    value = float(getattr(portable, name)(x))
    assert value == expected or (math.isnan(value) and math.isnan(expected))
    assert math.isnan(float(getattr(portable, name)(math.nan)))


def test_the_ufunc_is_the_scalar_function_bit_for_bit():
    for name, (_, xs) in CASES.items():
        scalar = getattr(portable, f"{name}_scalar")
        assert np.array_equal(getattr(portable, name)(xs), [scalar(float(x)) for x in xs]), name


def _fresh_asm(function, **options):
    """The machine code of a portable function compiled now (cached code shows none)."""
    fresh = numba.njit(**options)(function.py_func)
    fresh.compile(function.signatures[0])
    return fresh.inspect_asm(function.signatures[0])


FMA = re.compile(r"\bv?f(?:n)?m(?:add|sub)\w*")


@pytest.mark.parametrize("name", ["sin", "exp", "log", "log1p", "arctan"])
def test_no_fused_multiply_add_in_the_machine_code(name):
    asm = _fresh_asm(getattr(portable, f"{name}_scalar"))
    assert "mulsd" in asm or "vmulsd" in asm  # the code is there, and it multiplies
    assert not FMA.findall(asm)


def test_the_fma_check_sees_a_contraction_when_there_is_one():
    if "fma" not in open("/proc/cpuinfo").read():
        pytest.skip("this CPU has no FMA: numba cannot emit one")
    assert FMA.findall(_fresh_asm(portable.exp_scalar, fastmath=True))


_HASHES = """
import hashlib, sys
import numpy as np
from servo_cli.numerics import portable
x = np.random.default_rng(5).uniform(-20.0, 20.0, 200_000)
for name in ("sin", "exp", "log1p", "arctan"):
    f = getattr(np, name) if sys.argv[1] == "numpy" else getattr(portable, name)
    arg = np.abs(x) if name == "log1p" else x
    print(name, hashlib.sha256(np.ascontiguousarray(f(arg)).tobytes()).hexdigest()[:16])
geomspace = np.geomspace if sys.argv[1] == "numpy" else portable.geomspace
print("geomspace", hashlib.sha256(geomspace(10.0, 1500.0, 200).tobytes()).hexdigest()[:16])
"""


def _hashes(which, env):
    proc = subprocess.run(
        [sys.executable, "-c", _HASHES, which],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
    )
    return proc.stdout


@pytest.mark.skipif(sys.platform != "linux", reason="glibc's tunables")
def test_the_same_bits_under_other_arithmetic_where_numpy_and_libm_change():
    other = {
        "NPY_DISABLE_CPU_FEATURES": "X86_V3",
        "NUMBA_CPU_NAME": "generic",
        "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX",
    }
    assert _hashes("portable", other) == _hashes("portable", {})
    # the control: numpy's own functions (here: glibc's, without its FMA variants) do change
    assert _hashes("numpy", other) != _hashes("numpy", {})


def _msun_sin(x):
    """msun's sin with its branches, in Python floats (IEEE doubles, no fused multiply-add)."""
    p = portable

    def ksin(x, y, tail):
        z = x * x
        r = p._S2 + z * (p._S3 + z * p._S4) + z * (z * z) * (p._S5 + z * p._S6)
        v = z * x
        return x - ((z * (0.5 * y - v * r) - y) - v * p._S1) if tail else x + v * (p._S1 + z * r)

    def kcos(x, y):
        z = x * x
        r = z * (p._C1 + z * (p._C2 + z * p._C3)) + (z * z) ** 2 * (p._C4 + z * (p._C5 + z * p._C6))
        w = 1.0 - 0.5 * z
        return w + (((1.0 - w) - 0.5 * z) + (z * r - x * y))

    ax = abs(x)
    if ax <= p._PIO4:
        return x if ax < 2.0**-26 else ksin(x, 0.0, False)
    if not ax < p._SIN_MAX:
        return math.nan
    fn = (x * p._INVPIO2 + p._TOINT) - p._TOINT
    r, w = x - fn * p._PIO2_1, fn * p._PIO2_1T
    y0 = r - w
    rounds = ((p._PIO2_2, p._PIO2_2T, 2.0**-16), (p._PIO2_3, p._PIO2_3T, 2.0**-49))
    for part, tail, cancelled in rounds:
        if not abs(y0) < ax * cancelled:
            break
        t, w = r, fn * part
        r = t - w
        w = fn * tail - ((t - r) - w)
        y0 = r - w
    y1 = (r - y0) - w
    return [ksin(y0, y1, True), kcos(y0, y1), -ksin(y0, y1, True), -kcos(y0, y1)][int(fn) & 3]


def test_the_branch_free_sin_has_the_bits_of_msuns_branches():
    # sin_lane (behind sin_scalar and the ufunc) selects where msun branches, so that a loop
    # over runs compiles to SIMD code; every branch is taken here: both sides of pi/4 and of
    # 2^-26, all four quadrants, the second and third reduction rounds near multiples of pi/2
    near = np.arange(-400, 401) * (np.pi / 2)
    xs = np.concatenate(
        [
            RNG.uniform(-4, 4, 4000),
            RNG.uniform(-1e5, 1e5, 2000),
            U(-1e-7, 1e-7, 200),
            near,
            np.nextafter(near, np.inf),
            np.nextafter(near, -np.inf),
            [
                -0.0,
                0.0,
                math.pi / 4,
                -math.pi / 4,
                2.0**-26,
                1647099.0,
                1647100.0,
                math.inf,
                -math.inf,
            ],
        ]
    )
    got = portable.sin(xs)
    expected = np.array([_msun_sin(float(x)) for x in xs])
    assert np.array_equal(got.view(np.int64), expected.view(np.int64))


@pytest.mark.parametrize(
    ("start", "stop", "num", "bound"),
    [(10.0, 1500.0, 200, 8.0), (10.0, 30.0, 200, 4.0), (1e-3, 1e3, 57, 16.0), (2.0, 1.5, 11, 1.0)],
)
def test_geomspace_against_the_exact_powers(start, stop, num, bound):
    # start (stop / start)^(k / (num - 1)) at 120 bits; the ends exact, as numpy's; the error
    # grows with |log| of the values as numpy's own does (10 ulp on the first case)
    got = portable.geomspace(start, stop, num)
    assert got[0] == start and got[-1] == stop and got.size == num
    ratio = mpmath.mpf(stop) / mpmath.mpf(start)
    for k, v in enumerate(got):
        exact = mpmath.mpf(start) * ratio ** (mpmath.mpf(k) / (num - 1))
        assert float(abs(mpmath.mpf(float(v)) - exact)) <= bound * math.ulp(float(exact))
