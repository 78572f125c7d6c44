"""How a results folder is replaced (``servo_cli.record.files.publish``): an atomic exchange where
the kernel has one (Linux ``renameat2``), a rename through a hidden folder where it has not,
and nothing at all when the new files are the old ones."""

import ctypes
import errno
import json
import os
from pathlib import Path

import pytest

from servo_cli.record import files
from servo_cli.record.files import is_complete, publish


def _writer(contents):
    """Write ``contents`` and a servo manifest that lists them (what publish may replace)."""

    def write_into(folder):
        for name, text in contents.items():
            (folder / name).write_text(text)
        listed = {name: files.sha256(folder / name) for name in contents}
        (folder / "manifest.json").write_text(json.dumps({"spec_hash": "x", "files": listed}))
        return [folder / name for name in [*contents, "manifest.json"]]

    return write_into


def _tree(folder):
    return {p.name: p.read_text() for p in folder.iterdir() if p.name != "manifest.json"}


def test_exchange_swaps_two_folders_atomically_and_names_a_missing_one(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("from a")
    (b / "y").write_text("from b")
    assert files._exchange(a, b) is True  # glibc >= 2.28 on Linux >= 3.15: this machine
    assert _tree(a) == {"y": "from b"} and _tree(b) == {"x": "from a"}
    with pytest.raises(OSError) as raised:
        files._exchange(a, tmp_path / "missing")
    assert raised.value.errno == errno.ENOENT
    assert raised.value.filename == str(tmp_path / "missing")
    assert raised.value.strerror == "No such file or directory"


class _NoExchange:
    """A C library whose renameat2 fails with ``err`` (a kernel or file system without it)."""

    def __init__(self, err):
        self.err = err

    def renameat2(self, *args):
        ctypes.set_errno(self.err)
        return -1


@pytest.mark.parametrize("err", [errno.ENOSYS, errno.EINVAL, errno.ENOTSUP])
def test_without_an_exchange_a_folder_is_still_replaced_whole(tmp_path, monkeypatch, err):
    out = tmp_path / "exp"
    publish(out, _writer({"a.csv": "old", "b.csv": "old"}))
    monkeypatch.setattr(ctypes, "CDLL", lambda *a, **k: _NoExchange(err))
    assert files._exchange(out, out) is False
    publish(out, _writer({"a.csv": "new"}))
    assert _tree(out) == {"a.csv": "new"}
    assert [p.name for p in tmp_path.iterdir()] == ["exp"]  # no hidden folder left


def test_a_c_library_without_renameat2_falls_back_too(tmp_path, monkeypatch):
    def no_library(*args, **kwargs):
        raise OSError("no libc")

    monkeypatch.setattr(ctypes, "CDLL", no_library)
    out = tmp_path / "exp"
    publish(out, _writer({"a.csv": "old"}))
    publish(out, _writer({"a.csv": "new"}))
    assert _tree(out) == {"a.csv": "new"}


def test_a_new_file_beside_the_same_old_ones_is_a_new_result(tmp_path):
    out = tmp_path / "exp"
    publish(out, _writer({"a.csv": "same"}))
    publish(out, _writer({"a.csv": "same", "b.csv": "added"}))
    assert _tree(out) == {"a.csv": "same", "b.csv": "added"}
    publish(out, _writer({"a.csv": "same"}))  # and a file fewer too
    assert _tree(out) == {"a.csv": "same"}


def test_a_folder_whose_listed_file_is_gone_is_not_complete(tmp_path):
    out = tmp_path / "exp"
    out.mkdir()
    (out / "a.csv").write_text("1")
    digest = files.sha256(out / "a.csv")
    manifest = {"spec_hash": "x", "files": {"a.csv": digest}}
    (out / "manifest.json").write_text(json.dumps(manifest))
    assert is_complete(out)
    (out / "a.csv").unlink()
    assert not is_complete(out)


def test_exchange_takes_paths_relative_to_the_working_folder(tmp_path, monkeypatch):
    # servo run --out r passes a relative path: AT_FDCWD (-100 in <fcntl.h>) on both sides
    monkeypatch.chdir(tmp_path)
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        (tmp_path / name / name).write_text(name)
    assert files._exchange(Path("a"), Path("b")) is True
    assert _tree(tmp_path / "a") == {"b": "b"} and _tree(tmp_path / "b") == {"a": "a"}


def test_write_text_if_changed_writes_only_new_text_and_says_so(tmp_path):
    path = tmp_path / "REPORT.md"
    assert files.write_text_if_changed(path, "one") is True and path.read_text() == "one"
    os.utime(path, ns=(0, 0))
    assert files.write_text_if_changed(path, "one") is False
    assert path.stat().st_mtime_ns == 0  # an unchanged file keeps its time stamp
    assert files.write_text_if_changed(path, "two") is True and path.read_text() == "two"


def test_a_killed_runs_leftovers_beside_the_folder_are_removed_and_links_not_followed(tmp_path):
    # a killed run leaves .r.staging-* and .r.old-* folders (and, from an older servo, a file);
    # the next run removes them, a link itself and not what it points at
    out, keep = tmp_path / "r", tmp_path / "user"
    keep.mkdir()
    (keep / "thesis.tex").write_text("mine")
    for name in (".r.staging-a1", ".r.old-b2"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "x.csv").write_text("half")
    (tmp_path / ".r.staging-f").write_text("a file")
    (tmp_path / ".r.staging-l").symlink_to(keep, target_is_directory=True)
    publish(out, _writer({"a.csv": "1"}))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r", "user"]
    assert (keep / "thesis.tex").read_text() == "mine"


def test_a_leftover_that_cannot_be_removed_does_not_stop_the_run(tmp_path, monkeypatch):
    out = tmp_path / "r"
    (tmp_path / ".r.staging-a1").mkdir()
    rmdir = os.rmdir

    def refuse(path, *args, **kwargs):
        if ".r.staging-a1" in str(path):
            raise PermissionError(errno.EACCES, "refused", str(path))
        rmdir(path, *args, **kwargs)

    monkeypatch.setattr(os, "rmdir", refuse)
    publish(out, _writer({"a.csv": "1"}))
    assert _tree(out) == {"a.csv": "1"}


def test_a_failed_write_raises_its_own_error_though_its_staging_cannot_be_removed(
    tmp_path, monkeypatch
):
    out = tmp_path / "r"
    rmdir = os.rmdir

    def refuse(path, *args, **kwargs):
        if ".r.staging-" in str(path):
            raise PermissionError(errno.EACCES, "refused", str(path))
        rmdir(path, *args, **kwargs)

    def fail(folder):
        monkeypatch.setattr(os, "rmdir", refuse)
        raise ValueError("the writer failed")

    with pytest.raises(ValueError, match="the writer failed"):
        publish(out, fail)


def test_staging_and_the_old_result_live_beside_the_folder_under_names_a_later_run_cleans(
    tmp_path, monkeypatch
):
    # same folder, so the renames are atomic on one file system; .NAME.staging-* and
    # .NAME.old-*, so that a killed run's leftovers match the next run's patterns
    out = tmp_path / "r"
    publish(out, _writer({"a.csv": "1"}))
    seen = []

    def write_into(folder):
        seen.append(folder)
        return _writer({"a.csv": "2"})(folder)

    renames = []
    rename = os.rename

    def record(src, dst, *args, **kwargs):
        renames.append((Path(src), Path(dst)))
        rename(src, dst, *args, **kwargs)

    monkeypatch.setattr(files, "_exchange", lambda a, b: False)
    monkeypatch.setattr(os, "rename", record)
    publish(out, write_into)
    (staging,) = seen
    assert staging.parent == tmp_path and staging.name.startswith(".r.staging-")
    old = renames[0][1].parent
    assert renames[0][0] == out and old.parent == tmp_path and old.name.startswith(".r.old-")
    assert _tree(out) == {"a.csv": "2"} and sorted(p.name for p in tmp_path.iterdir()) == ["r"]


def test_a_listed_file_replaced_by_a_link_a_folder_or_unreadable_is_the_users(
    tmp_path, monkeypatch
):
    out = tmp_path / "r"
    publish(out, _writer({"a.csv": "1", "b.csv": "2", "c.csv": "3"}))
    (tmp_path / "copy.csv").write_text("1")
    (out / "a.csv").unlink()
    (out / "a.csv").symlink_to(tmp_path / "copy.csv")  # the same bytes, through a link
    (out / "b.csv").unlink()
    (out / "b.csv").mkdir()
    sha256 = files.sha256

    def unreadable(path):
        if path.name == "c.csv":
            raise PermissionError(errno.EACCES, "refused", str(path))
        return sha256(path)

    monkeypatch.setattr(files, "sha256", unreadable)
    assert files.foreign_entries(out) == [
        "a.csv (changed since servo wrote it)",
        "b.csv (changed since servo wrote it)",
        "c.csv (unreadable)",
    ]


def test_atomic_write_writes_beside_the_file_and_says_which_file_a_failure_was_about(tmp_path):
    target = tmp_path / "sub" / "a.csv"
    seen = []

    def write(tmp):
        seen.append(tmp)
        tmp.write_text("1")

    files.atomic_write(target, write)
    (tmp,) = seen
    assert tmp.parent == target.parent and tmp.name.startswith(".a.csv.")
    assert tmp.name.endswith(".tmp") and target.read_text() == "1"
    for raised, strerror in (
        (OSError(errno.ENOSPC, "No space left on device"), "No space left on device"),
        (OSError("the disk is full"), "the disk is full"),
    ):

        def full(tmp, raised=raised):
            tmp.unlink()  # a writer that removed its file before it failed
            raise raised

        with pytest.raises(OSError) as exc:
            files.atomic_write(target, full)
        assert (exc.value.errno, exc.value.strerror, exc.value.filename) == (
            raised.errno,
            strerror,
            str(target),
        )

    def interrupted(tmp):
        tmp.unlink()
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        files.atomic_write(target, interrupted)
    assert target.read_text() == "1" and sorted(p.name for p in target.parent.iterdir()) == [
        "a.csv"
    ]
