"""Files that are never half-written: atomic files, whole result folders swapped in at once.

* ``atomic_write``: one file, written to a temporary file beside it and renamed over it.
* ``publish``: a whole results folder, written into a staging folder beside it and swapped
  with the old one in one ``renameat2(RENAME_EXCHANGE)`` (Linux): at every instant the folder
  is either the complete old result or the complete new one. Where the exchange is not
  available the old folder is renamed aside first (a window of two renames, no mix of files).
  A killed writer leaves only a hidden ``.NAME.staging-*`` or ``.NAME.old-*`` sibling, which the
  next ``publish`` of the same folder removes.
  A folder whose new files equal its old ones byte for byte is left as it is.
* ``check_replaceable``: a folder is replaced only if it is a servo result, exactly the files
  its manifest lists and unchanged; anything of the user's in it stops the write in one line.
* ``folder_lock``: one writer per folder (a lock file beside it); a second is refused.
* ``check_ours``: a single file (a report, a verdict, a tolerance table) is written only where
  there is none or where servo wrote the one there (its marker line, or its exact form).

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
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        if exc.filename is None:  # a full disk inside a library's writer: say which file
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_if_changed(path: Path, text: str) -> bool:
    """Write ``text`` to ``path`` atomically unless the file already holds it; return whether
    it changed (an unchanged file keeps its time stamp)."""
    try:
        if path.read_text() == text:
            return False
    except OSError:
        pass
    atomic_write(path, lambda p: p.write_text(text))
    return True


def sha256(path: Path) -> str:
    """Return the SHA-256 of a file's bytes."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold the lock of results folder ``out``: the hidden file ``.NAME.lock`` beside it.

    Beside the folder, not in the temporary directory, so every process that writes ``out``
    meets the same lock whatever its ``TMPDIR``. The lock file is removed on release, while
    still locked; a process that opened it before the removal finds, once it holds the lock,
    that the path names another file (or none) and gives up as if the lock were taken, so two
    processes never hold one folder.

    Raises
    ------
    ServoError
        Another process holds it.
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    path = out.parent / f".{out.name}.lock"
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


MANIFEST = "manifest.json"
RUN_LOG = "run.json"
"""The files of a results folder that its manifest does not list: itself, and the log of the
last run (when, from which commit; not committed to git)."""


def _listed(out: Path) -> dict[str, str] | None:
    """The files and SHA-256 a servo manifest in ``out`` lists, or None if it has none."""
    try:
        record = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        return None
    files = record.get("files") if isinstance(record, dict) else None
    if not (isinstance(files, dict) and isinstance(record.get("spec_hash"), str)):
        return None
    if not all(isinstance(k, str) and isinstance(v, str) for k, v in files.items()):
        return None
    return files


def is_complete(out: Path) -> bool:
    """Whether ``out`` holds a finished run: a manifest whose listed files are all unchanged."""
    files = _listed(out)
    try:
        return files is not None and all(
            sha256(out / name) == digest for name, digest in files.items()
        )
    except OSError:
        return False


def foreign_entries(out: Path) -> list[str]:
    """Name what in ``out`` servo did not write; empty when ``out`` is missing or is a result.

    A folder is a servo result when its manifest is one (``spec_hash`` and ``files``) and it
    holds exactly the files the manifest lists, each with the SHA-256 recorded, besides the
    manifest and the run log. Anything else (a file it does not list, a listed file that was
    edited, a folder) is the user's.
    """
    if not out.is_dir() or not any(out.iterdir()):
        return []
    files = _listed(out)
    entries = sorted(p.name for p in out.iterdir())
    if files is None:
        return entries
    foreign = [n for n in entries if n not in files and n not in (MANIFEST, RUN_LOG)]
    for name, digest in files.items():
        path = out / name
        try:
            if path.is_symlink() or not path.is_file() or sha256(path) != digest:
                foreign.append(f"{name} (changed since servo wrote it)")
        except OSError:
            foreign.append(f"{name} (unreadable)")
    return foreign


def check_replaceable(out: Path) -> None:
    """Refuse, in one line, to replace ``out`` unless it is absent, empty or a servo result.

    Raises
    ------
    ServoError
        ``out`` is a symbolic link, a file, or a folder holding anything servo did not write.
    """
    if out.is_symlink():
        raise ServoError(f"{out}: is a symbolic link; name the folder it points to, or another")
    if out.exists() and not out.is_dir():
        raise ServoError(f"{out}: exists and is not a folder")
    foreign = foreign_entries(out)
    if foreign:
        shown = ", ".join(foreign)
        raise ServoError(
            f"{out}: holds files that are not a servo result ({shown}); name a new or empty "
            "folder, or move them away"
        )


GENERATED = "<!-- written by servo: servo rewrites this file; rename it to keep it as it is -->"
"""The first line of every text file servo writes outside a results folder (REPORT.md,
REPORT.html): what tells a file servo may rewrite from one of the user's."""


def has_marker(path: Path) -> bool:
    """Whether the first line of ``path`` is servo's marker ``GENERATED``."""
    try:
        with path.open(encoding="utf-8", errors="replace") as handle:
            return handle.readline().rstrip("\r\n") == GENERATED
    except OSError:
        return False


def check_ours(path: Path, ours: Callable[[Path], bool] = has_marker) -> None:
    """Refuse, in one line, to write ``path`` unless it is absent or servo wrote it.

    Parameters
    ----------
    path : pathlib.Path
        The file about to be written.
    ours : callable
        Whether an existing file is one servo wrote (default: its first line is ``GENERATED``).

    Raises
    ------
    ServoError
        ``path`` is a symbolic link, not a file, or a file ``ours`` does not recognise.
    """
    if path.is_symlink():
        raise ServoError(f"{path}: is a symbolic link; servo writes only files of its own")
    if not path.exists():
        return
    if not path.is_file() or not ours(path):
        raise ServoError(
            f"{path}: exists and servo did not write it; nothing was written (move it away, "
            "or name another results folder)"
        )


def _same_files(a: Path, b: Path) -> bool:
    """Whether folders ``a`` and ``b`` hold the same files, byte for byte (the run logs aside)."""
    names = sorted(p.name for p in a.iterdir() if p.name != RUN_LOG)
    if names != sorted(p.name for p in b.iterdir() if p.name != RUN_LOG):
        return False
    return all(sha256(a / n) == sha256(b / n) for n in names)


def publish(
    out: Path, write_into: Callable[[Path], list[Path]], run_log: str | None = None
) -> list[Path]:
    """Write a whole results folder: ``write_into(staging)`` then swap ``staging`` for ``out``.

    Parameters
    ----------
    out : pathlib.Path
        The results folder; it is replaced as a whole, or left as it is when the new files
        are the old ones byte for byte (then its modification times stay too).
    write_into : callable
        Writes every file into the folder it is given and returns their paths.
    run_log : str, optional
        Text of ``out/run.json`` (the log of this run), written once ``out`` holds the result.

    Returns
    -------
    list of pathlib.Path
        The paths of the files, in ``out``.

    Raises
    ------
    ServoError
        ``out`` is a symbolic link or a file, holds files that are not a servo result (it
        would be replaced), or another process is writing it.
    """
    check_replaceable(out)
    with folder_lock(out):
        check_replaceable(out)  # again, now that no other servo process can write it
        for pattern in (f".{out.name}.staging-*", f".{out.name}.old-*"):
            for stale in out.parent.glob(pattern):  # left by a killed run of this folder
                if stale.is_symlink() or not stale.is_dir():
                    stale.unlink(missing_ok=True)
                else:
                    shutil.rmtree(stale, ignore_errors=True)
        staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-"))
        try:
            paths = write_into(staging)
            os.chmod(staging, 0o777 & ~_umask())
            if out.is_dir() and _same_files(staging, out):
                shutil.rmtree(staging)
            elif not out.exists():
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
        if run_log is not None:
            atomic_write(out / RUN_LOG, lambda p: p.write_text(run_log))
    return [out / p.relative_to(staging) for p in paths]
