"""The tool as users get it: a wheel with the specs inside, run from a folder that is not the
source tree."""

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    # from a copy of the sources: setuptools reuses a build/ folder, which could hold files that
    # the configuration no longer ships
    src = tmp_path_factory.mktemp("src") / "servo"
    skip = shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "results", "*.egg-info", "__pycache__", ".*_cache"
    )
    shutil.copytree(ROOT, src, ignore=skip)
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(out), str(src)],
        check=True,
        capture_output=True,
    )
    (path,) = out.glob("servo_cli-*.whl")
    return path


def test_the_wheel_holds_the_specs_and_the_papers(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    shipped = {p.name for p in (ROOT / "experiments").glob("*.toml")}
    assert {f"servo_cli/experiments/{n}" for n in shipped} <= names
    assert {
        f"servo_cli/experiments/sweeps/{p.name}"
        for p in (ROOT / "experiments" / "sweeps").glob("*.toml")
    } <= names
    entry_points = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry_points).decode()
    assert "[servo.papers]" in text and "servo_cli.papers.gorczyca:PAPER" in text


def test_the_installed_tool_runs_in_an_empty_folder(wheel, tmp_path):
    # the wheel unpacked onto sys.path ahead of the source tree's editable install: what an
    # installed servo does, with the specs from the package and the results in the working folder
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    work = tmp_path / "work"
    work.mkdir()
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    code = "import sys, servo_cli.cli.main as c; print(c.__file__, file=sys.stderr); c.main()"
    run = subprocess.run(
        [sys.executable, "-c", code, "run", "exp1", "--out", "x"],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert run.stderr.splitlines()[0].startswith(str(site))  # the wheel's code, not the tree's
    assert {"comparison.csv", "manifest.json", "phase_plane.png"} <= {
        p.name for p in (work / "x").iterdir()
    }
    listed = subprocess.run(
        [sys.executable, "-c", code, "list"], cwd=work, env=env, capture_output=True, text=True
    )
    assert listed.returncode == 0 and "exp9" in listed.stdout
    assert sorted(p.name for p in work.iterdir()) == ["x"]  # nothing else written
