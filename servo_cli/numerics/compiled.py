"""numba, as servo uses it: compiled code cached per version of the package's sources.

numba caches a compiled function beside its source and recompiles it when that file changes,
but not when a function it calls, in another file, changes (numba's documentation says so):
editing ``servo_cli/numerics/portable.py`` would leave the plants' cached kernels with the old
``exp``. So the cache lives in a folder named by the hash of every source file of the package
(``source_hash``), under the user's cache folder: any edit means a fresh cache, and nothing is
written into the source tree. Every module that compiles imports ``njit`` and ``vectorize`` from
here, so the folder is set before the first function is decorated.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from functools import cache
from pathlib import Path

import numba
from numba import njit, types, vectorize

__all__ = ["njit", "source_hash", "types", "vectorize"]

PACKAGE = Path(__file__).resolve().parents[1]


@cache
def source_hash() -> str:
    """Return the SHA-256 over the package's Python sources (names and bytes, in order)."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(PACKAGE).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _cache_dir() -> Path:
    """The folder of this version's compiled code (``NUMBA_CACHE_DIR`` if set, else the user's
    cache folder; the temporary folder if neither can be written)."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.environ.get("XDG_CACHE_HOME")
    root = Path(base) if base else Path.home() / ".cache"
    for candidate in (root / "servo" / "numba", Path(tempfile.gettempdir()) / "servo-numba"):
        folder = candidate / source_hash()[:16]
        try:
            folder.mkdir(parents=True, exist_ok=True)
            return folder
        except OSError:
            continue
    raise OSError(f"no writable folder for numba's cache under {root}")


setattr(numba.config, "CACHE_DIR", str(_cache_dir()))  # noqa: B010  (not in numba.config.__all__)
