"""Compare the running environment with the pinned versions of ``requirements.lock``.

``requirements.lock`` at the repository root is a pip constraints file written by
``make lock``: one ``name==version`` pin a line, ``#`` comments. ``make install`` installs
with ``pip install -c requirements.lock``, so a source tree's ``.venv`` should hold exactly
those versions; :func:`lock_mismatches` says where it does not.
"""

from __future__ import annotations

import re
from importlib import metadata
from pathlib import Path

LOCK_NAME = "requirements.lock"

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s;#]+)")


def canonical_name(name: str) -> str:
    """Normalise a distribution name the way PyPI and pip compare them (PEP 503).

    Parameters
    ----------
    name : str
        A distribution name as written anywhere (``Jinja2``, ``typing_extensions``).

    Returns
    -------
    str
        The name lowercased, with each run of ``-``, ``_`` and ``.`` replaced by one ``-``.
    """
    return re.sub(r"[-_.]+", "-", name).lower()


def read_lock(lock_path: Path) -> dict[str, tuple[str, str]]:
    """Read the ``name==version`` pins of a constraints file.

    Blank lines, ``#`` comments and option lines (``-c``, ``--index-url``, ...) are ignored,
    and so are an environment marker (``; python_version < "3.12"``) or a trailing comment
    after a pin.

    Parameters
    ----------
    lock_path : Path
        The lock file, e.g. the repository's ``requirements.lock``.

    Returns
    -------
    dict of str to (str, str)
        For each pinned package, keyed by its :func:`canonical_name`: the name as the lock
        spells it and the pinned version.

    Raises
    ------
    ValueError
        If a line is neither blank, a comment, an option nor an exact ``==`` pin.
    """
    pins: dict[str, tuple[str, str]] = {}
    for number, raw in enumerate(lock_path.read_text(encoding="utf-8").splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith(("#", "-")):
            continue
        match = _PIN.match(line)
        if match is None:
            raise ValueError(f"{lock_path}:{number}: not an exact name==version pin: {raw!r}")
        name, version = match.groups()
        pins[canonical_name(name)] = (name, version)
    return pins


def installed_versions() -> dict[str, str]:
    """List the distributions importable in the running interpreter.

    Returns
    -------
    dict of str to str
        Version of each installed distribution, keyed by its :func:`canonical_name`. Where a
        name is installed twice on ``sys.path``, the first one (the one imported) wins.
    """
    found: dict[str, str] = {}
    for dist in metadata.distributions():
        name = dist.metadata["Name"]
        if name:
            found.setdefault(canonical_name(name), dist.version)
    return found


def lock_mismatches(lock_path: Path) -> list[str]:
    """Say which installed packages differ from their pin in a lock file.

    A package that is pinned but not installed (``casadi`` without the ``bench`` extra, say)
    is not a mismatch: a constraints file pins versions, it does not ask for packages.

    Parameters
    ----------
    lock_path : Path
        The lock file, e.g. the result of :func:`find_lock`.

    Returns
    -------
    list of str
        One line per installed package whose version differs from the lock, in the lock's
        order, e.g. ``"numpy 2.4.6 installed, 2.4.5 locked"``; empty when all agree.
    """
    installed = installed_versions()
    lines = []
    for key, (name, locked) in read_lock(lock_path).items():
        have = installed.get(key)
        if have is not None and have != locked:
            lines.append(f"{name} {have} installed, {locked} locked")
    return lines


def find_lock() -> Path | None:
    """Find the repository's ``requirements.lock`` when running from a source tree.

    Returns
    -------
    Path or None
        ``requirements.lock`` beside the ``servo_cli`` package (the repository root of a
        source checkout or an editable install) if that file exists, else ``None`` (an
        ordinary install into site-packages ships no lock).
    """
    path = Path(__file__).resolve().parents[1] / LOCK_NAME
    return path if path.is_file() else None
