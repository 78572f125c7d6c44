"""The machine a result was computed on, as one fingerprint.

What can move a floating-point result between machines that run the same code and packages:
numpy's SIMD dispatch (it picks loops per CPU; ``NPY_DISABLE_CPU_FEATURES`` lowers it), the
BLAS kernels OpenBLAS picks per CPU (``OPENBLAS_CORETYPE`` forces one), the C library's math
functions (glibc has FMA and non-FMA variants; ``GLIBC_TUNABLES`` hides CPU features from it),
and the CPU that numba's compiler targets (``NUMBA_CPU_NAME``). ``fingerprint`` records each,
with the CPU model, the architecture and the operating system, and hashes the ones that can
change a number into one ``id``: two runs with the same id computed with the same arithmetic.

(The simulations themselves avoid all four: ``servo_cli.numerics.portable`` and
``servo_cli.numerics.rk4``. The optimal-control solvers and some analyses go through scipy and
LAPACK, whose last bits may differ between ids; ``servo_cli.verify.drift`` holds them to measured
tolerances there.)
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import platform
import re
from functools import cache
from pathlib import Path

NUMERIC_ENV = (
    "NPY_DISABLE_CPU_FEATURES",
    "NPY_ENABLE_CPU_FEATURES",
    "OPENBLAS_CORETYPE",
    "GLIBC_TUNABLES",
    "NUMBA_CPU_NAME",
    "NUMBA_CPU_FEATURES",
)
"""Environment variables that change which arithmetic code runs."""

_IDENTIFYING = ("arch", "cpu", "numpy_simd", "blas", "libc", "numba_cpu", "env")
"""The fields of the fingerprint that its ``id`` hashes (``os`` and ``python`` are recorded only:
a kernel update changes no arithmetic, and the Python version is in the package versions)."""


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _numpy_simd() -> dict[str, list[str]]:
    import importlib

    umath = importlib.import_module("numpy._core._multiarray_umath")
    features = umath.__cpu_features__
    return {
        "baseline": list(umath.__cpu_baseline__),
        "dispatched": [f for f in umath.__cpu_dispatch__ if features.get(f)],
    }


def _openblas_cores() -> dict[str, str]:
    """The kernel set each loaded OpenBLAS chose (numpy's and scipy's bundle one each)."""
    import numpy  # noqa: F401  (loads numpy's OpenBLAS)
    import scipy.linalg  # noqa: F401  (loads scipy's)

    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return {}
    cores = {}
    for path in sorted(set(re.findall(r"(/\S*openblas\S*\.so\S*)", maps))):
        lib = ctypes.CDLL(path)
        for symbol in (
            "scipy_openblas_get_corename64_",
            "scipy_openblas_get_corename",
            "openblas_get_corename64_",
            "openblas_get_corename",
        ):
            getter = getattr(lib, symbol, None)
            if getter is not None:
                getter.restype = ctypes.c_char_p
                cores[Path(path).name.split("-")[0]] = getter().decode()
                break
    return cores


def _numba_cpu() -> str:
    import llvmlite.binding as llvm

    return os.environ.get("NUMBA_CPU_NAME") or llvm.get_host_cpu_name()


@cache
def fingerprint() -> dict[str, object]:
    """Return this machine's fingerprint: what it is, and an ``id`` of what moves arithmetic.

    Returns
    -------
    dict
        ``arch``, ``cpu`` (model name), ``numpy_simd`` (baseline and dispatched features),
        ``blas`` (each OpenBLAS's kernel set), ``libc``, ``numba_cpu`` (numba's target),
        ``env`` (the ``NUMERIC_ENV`` variables that are set), ``os``, ``python``, and ``id``:
        the first 16 hex digits of the SHA-256 of the identifying fields as sorted JSON.
    """
    libc = " ".join(platform.libc_ver()).strip() or "unknown"
    record: dict[str, object] = {
        "arch": platform.machine(),
        "cpu": _cpu_model(),
        "numpy_simd": _numpy_simd(),
        "blas": _openblas_cores(),
        "libc": libc,
        "numba_cpu": _numba_cpu(),
        "env": {k: os.environ[k] for k in NUMERIC_ENV if k in os.environ},
        "os": platform.platform(terse=True),
        "python": platform.python_version(),
    }
    key = json.dumps({k: record[k] for k in _IDENTIFYING}, sort_keys=True)
    record["id"] = hashlib.sha256(key.encode()).hexdigest()[:16]
    return record


def describe(record: dict[str, object]) -> str:
    """Return a fingerprint in one line: CPU, SIMD, BLAS, libc, numba target (and env)."""
    simd = record.get("numpy_simd") or {}
    assert isinstance(simd, dict)
    dispatched = "+".join(simd.get("dispatched", [])) or "baseline only"
    blas = record.get("blas") or {}
    assert isinstance(blas, dict)
    env = record.get("env") or {}
    assert isinstance(env, dict)
    parts = [
        str(record.get("cpu", "?")),
        f"numpy {'+'.join(simd.get('baseline', []))} with {dispatched}",
        "OpenBLAS " + ("/".join(sorted(set(blas.values()))) or "?"),
        str(record.get("libc", "?")),
        f"numba {record.get('numba_cpu', '?')}",
    ]
    parts += [f"{k}={v}" for k, v in sorted(env.items())]
    return f"{record.get('id', '?')} ({', '.join(parts)})"
