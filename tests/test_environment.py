"""The running environment holds exactly the versions pinned in ``requirements.lock``."""

from pathlib import Path

from servo_cli.verify.environment import find_lock, installed_versions, lock_mismatches, read_lock

LOCK = Path(__file__).parents[1] / "requirements.lock"
CORE = {"numpy", "scipy", "pandas", "matplotlib", "typer", "rich", "pydantic"}


def test_installed_versions_match_the_lock():
    pins = read_lock(LOCK)
    installed = installed_versions()
    # A pinned package that is not installed (casadi without the bench extra) is skipped.
    checked = {name for name in pins if name in installed}
    assert CORE <= checked, f"not both pinned and installed: {sorted(CORE - checked)}"
    assert find_lock() in (None, LOCK.resolve())
    mismatches = lock_mismatches(LOCK)
    assert not mismatches, (
        "installed versions differ from requirements.lock (run `make install`, or `make lock` "
        "if the lock is stale):\n  " + "\n  ".join(mismatches)
    )
