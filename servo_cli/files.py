"""Files that are never half-written: atomic files, whole result folders swapped in at once.

* ``atomic_write``: one file, written to a temporary file beside it and renamed over it.
* ``publish``: a whole results folder, written into a staging folder beside it and swapped
  with the old one in one ``renameat2(RENAME_EXCHANGE)`` (Linux): at every instant the folder
  is either the complete old result or the complete new one. Where the exchange is not
  available the old folder is renamed aside first (a window of two renames, no mix of files).
  A killed writer leaves only a hidden ``.NAME.staging-*`` or ``.NAME.old-*`` sibling, which the
  next ``publish`` of the same folder removes.
* ``folder_lock``: one writer per folder; a second process is refused with a clear message.

Files are created with the user's umask (``tempfile`` would leave them 0600).
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from servo_cli.errors import ServoError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: Path, write: Callable[[Path], object]) -> None:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``.

    What ``write`` returns (``Path.write_text``'s character count, say) is ignored.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(Path(tmp))
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def sha256(path: Path) -> str:
    """Return the SHA-256 of a file's bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold the lock of results folder ``out`` (a file in the temporary directory).

    The lock file is removed on release, while still locked; a process that opened it before
    the removal finds, once it holds the lock, that the path names another file (or none) and
    gives up as if the lock were taken, so two processes never hold one folder.

    Raises
    ------
    ServoError
        Another process holds it.
    """
    key = hashlib.sha256(str(out.resolve()).encode()).hexdigest()[:16]
    path = Path(tempfile.gettempdir()) / f"servo-{key}.lock"
    busy = ServoError(
        f"{out}: another servo process is writing this folder; run again when it is done"
    )
    with path.open("a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise busy from None
        try:
            if not path.exists() or os.stat(path).st_ino != os.fstat(handle.fileno()).st_ino:
                raise busy  # its holder removed it between our open and our lock
            yield
        finally:
            with contextlib.suppress(FileNotFoundError):
                if os.stat(path).st_ino == os.fstat(handle.fileno()).st_ino:
                    path.unlink()
            fcntl.flock(handle, fcntl.LOCK_UN)


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths atomically (Linux ``renameat2``); False where that is not available."""
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def is_complete(out: Path) -> bool:
    """Whether ``out`` holds a finished run: a manifest whose listed files are all unchanged."""
    try:
        files = json.loads((out / "manifest.json").read_text())["files"]
        return isinstance(files, dict) and all(
            sha256(out / name) == digest for name, digest in files.items()
        )
    except (OSError, ValueError, KeyError, TypeError):
        return False


def is_result_folder(out: Path) -> bool:
    """Whether ``out`` looks like a servo results folder (or an interrupted one)."""
    return (out / "manifest.json").is_file() or (out / "comparison.csv").is_file()


def publish(out: Path, write_into: Callable[[Path], list[Path]]) -> list[Path]:
    """Write a whole results folder: ``write_into(staging)`` then swap ``staging`` for ``out``.

    Parameters
    ----------
    out : pathlib.Path
        The results folder; it is replaced as a whole.
    write_into : callable
        Writes every file into the folder it is given and returns their paths.

    Returns
    -------
    list of pathlib.Path
        The paths of the files, in ``out``.

    Raises
    ------
    ServoError
        ``out`` is a file, holds files that are not a servo result (it would be replaced), or
        another process is writing it.
    """
    if out.exists() and not out.is_dir():
        raise ServoError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not is_result_folder(out):
        raise ServoError(
            f"{out}: holds files that are not a servo result; name a new or empty folder"
        )
    out.parent.mkdir(parents=True, exist_ok=True)
    with folder_lock(out):
        for stale in out.parent.glob(f".{out.name}.staging-*"):
            shutil.rmtree(stale, ignore_errors=True)
        for stale in out.parent.glob(f".{out.name}.old-*"):
            shutil.rmtree(stale, ignore_errors=True)
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-"))
        try:
            paths = write_into(staging)
            os.chmod(staging, 0o777 & ~_umask())
            if not out.exists():
                os.rename(staging, out)
            elif _exchange(staging, out):
                shutil.rmtree(staging)  # it now holds the old result
            else:
                old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old-"))
                os.rename(out, old / "x")
                os.rename(staging, out)
                shutil.rmtree(old)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
    return [out / p.relative_to(staging) for p in paths]
