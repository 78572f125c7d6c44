"""Elementary functions whose every bit is the same on every CPU.

numpy evaluates ``sin``, ``exp``, ``log``, ``log1p`` and ``arctan`` of float64 arrays with code it
chooses when it is imported, by the CPU's SIMD extensions: on a CPU with AVX-512 it takes Intel's
SVML loops, elsewhere the C library's (glibc's, itself chosen by whether the CPU has FMA). These
agree to a few ulp but not bit for bit (numpy issue #23523), and a rig simulation with a
quantised encoder turns one ulp into an encoder count, then into a different result.

The functions here use only IEEE-754 additions, subtractions, multiplications, divisions and
exact operations (comparisons, ``floor``, ``frexp``, ``ldexp``), each of which is correctly
rounded, hence the same on every IEEE machine. They are compiled by numba, whose code generator
does not contract a multiplication and an addition into a fused multiply-add unless asked to
(``fastmath``, never used here; ``tests/test_portable.py`` reads the machine code to make sure),
and no libm function is called. The algorithms are those of FreeBSD's msun / musl libc (Sun's
fdlibm, 1993): argument reduction, then a minimax polynomial or rational approximation; their
errors are below one ulp (measured against mpmath in ``tests/test_portable.py``).

Each function exists twice from one source: a scalar compiled function (``sin_scalar``, ...)
that other compiled code (the rig kernels) calls, and a numpy ufunc (``sin``, ...) for arrays and
floats, which loops over that same scalar code. sin's source is ``sin_lane``, msun's branches
turned into selects (the same bits), inlined into loops over runs that compile to SIMD code.
"""

from __future__ import annotations

import math

import numpy as np

from servo_cli.numerics.compiled import njit, vectorize

_SIG = "float64(float64)"

# --- exp: msun e_exp.c ----------------------------------------------------------------------------
_LN2HI = 6.93147180369123816490e-01  # 0x3fe62e42fee00000: k * _LN2HI is exact for |k| < 2^21
_LN2LO = 1.90821492927058770002e-10
_INVLN2 = 1.44269504088896338700e00
_P1 = 1.66666666666666019037e-01
_P2 = -2.77777777770155933842e-03
_P3 = 6.61375632143793436117e-05
_P4 = -1.65339022054652515390e-06
_P5 = 4.13813679705723846039e-08
_EXP_OVER = 7.09782712893383973096e02  # exp(x) overflows above
_EXP_UNDER = -7.45133219101941108420e02  # exp(x) rounds to 0 below
_POW2_MIN = -1021
_POW2 = np.ldexp(1.0, np.arange(_POW2_MIN, 1024))  # 2^k for the normal exponents, exact
_HALF_LN2 = 0.3465735912322998  # 0x3fd62e4300000000, about ln(2) / 2: reduce from here on
_THREE_HALF_LN2 = 1.0397205352783203  # 0x3ff0a2b200000000, about 1.5 ln(2): k = +-1 below


@njit(_SIG, cache=True)
def exp_scalar(x: float) -> float:
    """exp(x): x = k ln2 + r, |r| <= ln2 / 2, then a rational approximation of exp(r)."""
    if x != x:
        return x
    if x > _EXP_OVER:
        return math.inf
    if x < _EXP_UNDER:
        return 0.0
    ax = abs(x)
    if ax >= _HALF_LN2:
        if ax < _THREE_HALF_LN2:
            k = 1 if x > 0.0 else -1
        else:
            k = int(_INVLN2 * x + (0.5 if x > 0.0 else -0.5))
        hi = x - k * _LN2HI
        lo = k * _LN2LO
        r = hi - lo
    elif ax > 3.725290298461914e-09:  # 2^-28
        k = 0
        hi = x
        lo = 0.0
        r = x
    else:
        return 1.0 + x
    rr = r * r
    c = r - rr * (_P1 + rr * (_P2 + rr * (_P3 + rr * (_P4 + rr * _P5))))
    y = 1.0 + (r * c / (2.0 - c) - lo + hi)
    if k == 0:
        return y
    # y 2^k: an exact product by a power of two while the result is normal, one rounding below
    if k > 1023:
        return (y * 2.0) * _POW2[1023 - _POW2_MIN]
    if k < -1021:
        return (y * _POW2[k + 64 - _POW2_MIN]) * _POW2[-64 - _POW2_MIN]
    return y * _POW2[k - _POW2_MIN]


# --- log, log1p: msun e_log.c, s_log1p.c ----------------------------------------------------------
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01
_SQRT1_2 = 0.7071067811865476


@njit("float64(float64, int64, float64)", cache=True)
def _log_kernel(f: float, k: int, c: float) -> float:
    """log(2^k (1 + f)) + c for 1 + f in [sqrt(2)/2, sqrt(2)); c a small correction."""
    hfsq = 0.5 * f * f
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    R = t2 + t1
    dk = float(k)
    return s * (hfsq + R) + (dk * _LN2LO + c) - hfsq + f + dk * _LN2HI


@njit("UniTuple(float64, 2)(float64)", cache=True)
def _reduce(u: float) -> tuple[float, float]:
    """Return (m, e) with u = m 2^e and m in [sqrt(2)/2, sqrt(2)) (``frexp``: exact)."""
    m, e = math.frexp(u)
    if m < _SQRT1_2:
        m = m * 2.0
        e -= 1
    return m, float(e)


@njit(_SIG, cache=True)
def log_scalar(x: float) -> float:
    """log(x): x = 2^k (1 + f), then the series of log((1 + s) / (1 - s)), s = f / (2 + f)."""
    if x != x or x == math.inf:
        return x
    if x <= 0.0:
        return -math.inf if x == 0.0 else math.nan
    m, e = _reduce(x)
    return _log_kernel(m - 1.0, int(e), 0.0)


@njit(_SIG, cache=True)
def log1p_scalar(x: float) -> float:
    """log(1 + x), exact near 0: 1 + x is reduced with the rounding error of the sum kept."""
    if x != x or x == math.inf:
        return x
    if x <= -1.0:
        return -math.inf if x == -1.0 else math.nan
    if abs(x) < 1.1102230246251565e-16:  # 2^-53
        return x
    if -0.292893648147583 < x < 0.4142136573791504:  # 1 + x about in (sqrt(2)/2, sqrt(2))
        return _log_kernel(x, 0, 0.0)
    u = 1.0 + x
    m, e = _reduce(u)
    k = int(e)
    if k < 54:
        c = 1.0 - (u - x) if k >= 2 else x - (u - 1.0)
        c /= u
    else:
        c = 0.0
    return _log_kernel(m - 1.0, k, c)


# --- sin: msun s_sin.c, k_sin.c, k_cos.c, e_rem_pio2.c (medium arguments) -------------------------
_S1 = -1.66666666666666324348e-01
_S2 = 8.33333333332248946124e-03
_S3 = -1.98412698298579493134e-04
_S4 = 2.75573137070700676789e-06
_S5 = -2.50507602534068634195e-08
_S6 = 1.58969099521155010221e-10
_C1 = 4.16666666666666019037e-02
_C2 = -1.38888888888741095749e-03
_C3 = 2.48015872894767294178e-05
_C4 = -2.75573143513906633035e-07
_C5 = 2.08757232129817482790e-09
_C6 = -1.13596475577881948265e-11
_TOINT = 6755399441055744.0  # 1.5 * 2^52: (v + _TOINT) - _TOINT rounds v to an integer
_INVPIO2 = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_1T = 6.07710050650619224932e-11  # pi/2 - _PIO2_1
_PIO2_2 = 6.07710050630396597660e-11  # second 33 bits of pi/2
_PIO2_2T = 2.02226624879595063154e-21
_PIO2_3 = 2.02226624871116645580e-21  # third 33 bits of pi/2
_PIO2_3T = 8.47842766036889956997e-32
_PIO4 = 0.7853981633974483
_SIN_MAX = 1647099.3291652855  # 2^20 pi / 2: the reduction with 3 x 33 bits of pi/2 holds below


@njit(inline="always")
def _ksin(x: float, y: float, with_tail: bool) -> float:
    """sin(x + y) for |x + y| <= pi / 4, y the tail of x."""
    z = x * x
    w = z * z
    r = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
    v = z * x
    if not with_tail:
        return x + v * (_S1 + z * r)
    return x - ((z * (0.5 * y - v * r) - y) - v * _S1)


@njit(inline="always")
def _kcos(x: float, y: float) -> float:
    """cos(x + y) for |x + y| <= pi / 4, y the tail of x."""
    z = x * x
    w = z * z
    r = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
    hz = 0.5 * z
    w = 1.0 - hz
    return w + (((1.0 - w) - hz) + (z * r - x * y))


@njit(inline="always")
def _pio2_round(t: float, fn: float, part: float, tail: float) -> tuple[float, float, float]:
    """One more round of the reduction: (r, w, y0) from the remainder t and pi/2's next bits."""
    w = fn * part
    r = t - w
    w = fn * tail - ((t - r) - w)
    return r, w, r - w


@njit(inline="always")
def sin_lane(x: float) -> float:
    """sin(x) for |x| < 2^20 pi / 2 (NaN beyond: no simulated angle gets there), branch-free.

    x = n pi/2 + (y0 + y1) with pi/2 to 99 bits (three rounds where the remainder is small),
    then the sine or cosine kernel by the quadrant n mod 4. msun's branches are selects here:
    every path is computed and the one msun takes is kept, so the bits are msun's and a loop
    over runs compiles to SIMD code (its lanes are IEEE operations like the scalar ones). It is
    inlined where it is called (``sin_scalar`` is the compiled function).
    """
    ax = abs(x) if x == x else math.inf  # NaN as inf: SIMD order comparisons of NaN signal
    inside = ax < _SIN_MAX
    xr = x if inside else 0.0  # reduce 0 in place of inf or NaN: no invalid-operation flag
    fn = (xr * _INVPIO2 + _TOINT) - _TOINT
    r1 = xr - fn * _PIO2_1  # exact: fn has at most 20 bits, _PIO2_1 33
    w1 = fn * _PIO2_1T
    y01 = r1 - w1
    r2, w2, y02 = _pio2_round(r1, fn, _PIO2_2, _PIO2_2T)
    r3, w3, y03 = _pio2_round(r2, fn, _PIO2_3, _PIO2_3T)
    # msun compares the exponents of x and y0; comparing the magnitudes is the same test to
    # within a factor of two (it only decides whether more of pi/2's bits are spent)
    second = abs(y01) < ax * 1.52587890625e-05  # 16 bits or more cancelled: 118 bits
    third = second & (abs(y02) < ax * 1.7763568394002505e-15)  # 2^-49: 151 bits
    r = r3 if third else (r2 if second else r1)
    w = w3 if third else (w2 if second else w1)
    y0 = y03 if third else (y02 if second else y01)
    y1 = (r - y0) - w
    small = ax <= _PIO4  # no reduction: sin(x) = x, or the kernel on x itself
    a = x if small else y0  # one evaluation of the kernels' polynomials serves both
    plain = x if ax < 1.4901161193847656e-08 else _ksin(a, 0.0, False)  # below 2^-26: x
    s = _ksin(a, y1, True)
    c = _kcos(a, y1)
    quarter = fn * 0.25  # n mod 4 = fn - 4 floor(fn / 4), the floor by rounding (exact)
    nearest = (quarter + _TOINT) - _TOINT
    q = fn - 4.0 * (nearest - 1.0 if nearest > quarter else nearest)
    reduced = s if q == 0.0 else (c if q == 1.0 else (-s if q == 2.0 else -c))
    return plain if small else (reduced if inside else math.nan)


@njit(_SIG, cache=True)
def sin_scalar(x: float) -> float:
    """sin(x) for |x| < 2^20 pi / 2 (NaN beyond): ``sin_lane`` compiled on its own."""
    return sin_lane(x)


# --- arctan: msun s_atan.c ------------------------------------------------------------------------
_ATANHI = (
    4.63647609000806093515e-01, 7.85398163397448278999e-01,
    9.82793723247329054082e-01, 1.57079632679489655800e00,
)  # fmt: skip  # a table of numbers
_ATANLO = (
    2.26987774529616870924e-17, 3.06161699786838301793e-17,
    1.39033110312309984516e-17, 6.12323399573676603587e-17,
)  # fmt: skip  # a table of numbers
_AT0 = 3.33333333333329318027e-01
_AT1 = -1.99999999998764832476e-01
_AT2 = 1.42857142725034663711e-01
_AT3 = -1.11111104054623557880e-01
_AT4 = 9.09088713343650656196e-02
_AT5 = -7.69187620504482999495e-02
_AT6 = 6.66107313738753120669e-02
_AT7 = -5.83357013379057348645e-02
_AT8 = 4.97687799461593236017e-02
_AT9 = -3.65315727442169155270e-02
_AT10 = 1.62858201153657823623e-02


@njit(_SIG, cache=True)
def arctan_scalar(x: float) -> float:
    """arctan(x): |x| reduced to |t| <= 7/16 around atan(0), atan(1/2), atan(1), atan(3/2) or
    pi/2, then an odd polynomial of degree 23 in t."""
    if x != x:
        return x
    ax = abs(x)
    if ax >= 7.378697629483821e19:  # 2^66
        z = _ATANHI[3] + 7.52316384526264e-37  # + 2^-120
        return -z if x < 0.0 else z
    if ax < 0.4375:
        if ax < 7.450580596923828e-09:  # 2^-27
            return x
        i = -1
        t = x
    elif ax < 0.6875:
        i = 0
        t = (2.0 * ax - 1.0) / (2.0 + ax)
    elif ax < 1.1875:
        i = 1
        t = (ax - 1.0) / (ax + 1.0)
    elif ax < 2.4375:
        i = 2
        t = (ax - 1.5) / (1.0 + 1.5 * ax)
    else:
        i = 3
        t = -1.0 / ax
    z = t * t
    w = z * z
    s1 = z * (_AT0 + w * (_AT2 + w * (_AT4 + w * (_AT6 + w * (_AT8 + w * _AT10)))))
    s2 = w * (_AT1 + w * (_AT3 + w * (_AT5 + w * (_AT7 + w * _AT9))))
    if i < 0:
        return t - t * (s1 + s2)
    z = _ATANHI[i] - (t * (s1 + s2) - _ATANLO[i] - t)
    return -z if x < 0.0 else z


# --- the ufuncs -----------------------------------------------------------------------------------
@vectorize([_SIG], cache=True)
def exp(x: float) -> float:
    """exp(x), elementwise, the same bits on every CPU (``exp_scalar``)."""
    return exp_scalar(x)


@vectorize([_SIG], cache=True)
def log(x: float) -> float:
    """Natural logarithm, elementwise, the same bits on every CPU (``log_scalar``)."""
    return log_scalar(x)


@vectorize([_SIG], cache=True)
def log1p(x: float) -> float:
    """log(1 + x), elementwise, the same bits on every CPU (``log1p_scalar``)."""
    return log1p_scalar(x)


@vectorize([_SIG], cache=True)
def sin(x: float) -> float:
    """sin(x), elementwise, the same bits on every CPU (``sin_scalar``)."""
    return sin_scalar(x)


@vectorize([_SIG], cache=True)
def arctan(x: float) -> float:
    """arctan(x), elementwise, the same bits on every CPU (``arctan_scalar``)."""
    return arctan_scalar(x)


def geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``num`` numbers from ``start`` to ``stop`` (both > 0) evenly spaced on a log scale.

    The same bits on every CPU, unlike ``numpy.geomspace``, which takes 10 to the power of a
    linspace of ``log10``s, and numpy's ``power`` and ``log10`` are among the functions it
    evaluates with SVML's loops on AVX-512: 1 ulp apart from the other CPUs' values. Here
    exp(log(start) + k / (num - 1) (log(stop) - log(start))), k = 0 .. num - 1, by this module's
    ``exp`` and ``log``; the ends are ``start`` and ``stop`` exactly, as numpy makes them. As
    numpy's, the error grows with |log| of the values: under 16 ulp from 1e-3 to 1e3
    (``tests/test_portable.py``).
    """
    lo = log(start)
    out = exp(lo + np.linspace(0.0, 1.0, num) * (log(stop) - lo))
    out[0], out[-1] = start, stop
    return out
