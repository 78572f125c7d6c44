"""Nothing of the user's is ever deleted or replaced, and what a spec may name stays harmless.

Each command a user can point at a folder of their own (``run``, ``check``, ``sweep`` with
``--out``, a spec whose id is a folder servo keeps, a symbolic link, two writers with different
temporary folders, a full disk) ends in one line and leaves the user's files as they were.
"""

import errno
import os
import tempfile

import pytest
from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.record.files import folder_lock

CLI = CliRunner()


def _bytes(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.is_file()}


def _refused(result, *words):
    assert result.exit_code == 2, result.output
    lines = [line for line in result.output.strip().splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), result.output
    for word in words:
        assert word in lines[0]


def test_a_sweep_into_a_folder_of_photos_touches_none_of_them(tmp_path):
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_bytes(os.urandom(2000))
    (photos / "runs.csv").write_text("data\n")
    before = _bytes(photos)
    _refused(
        CLI.invoke(app, ["sweep", "exp4_M", "--out", str(photos)]),
        "holiday.png",
        "not a servo sweep",
    )
    assert _bytes(photos) == before


def test_a_sweep_into_the_current_folder_keeps_its_figure(tmp_path, monkeypatch):
    (tmp_path / "figure.png").write_bytes(b"\x89PNG my figure")
    monkeypatch.chdir(tmp_path)
    _refused(CLI.invoke(app, ["sweep", "exp4_M", "--out", "."]), "figure.png")
    assert (tmp_path / "figure.png").read_bytes() == b"\x89PNG my figure"


def test_run_into_a_folder_with_a_comparison_of_its_own(tmp_path):
    m = tmp_path / "m"
    m.mkdir()
    (m / "notes.txt").write_text("x\n")
    (m / "comparison.csv").write_text("a,b\n")
    before = _bytes(m)
    _refused(CLI.invoke(app, ["run", "exp1", "--out", str(m)]), "notes.txt")
    assert _bytes(m) == before


def test_a_notebook_added_to_a_result_survives_a_forced_rerun(tmp_path):
    r = tmp_path / "r"
    assert CLI.invoke(app, ["run", "exp1", "--out", str(r)]).exit_code == 0
    (r / "my_analysis.ipynb").write_text("{}")
    before = _bytes(r)
    _refused(CLI.invoke(app, ["run", "exp1", "--out", str(r), "--force"]), "my_analysis.ipynb")
    assert _bytes(r) == before
    # an edited table is the user's too
    (r / "my_analysis.ipynb").unlink()
    (r / "metrics.csv").write_text("metric,value\nmine,1\n")
    _refused(
        CLI.invoke(app, ["run", "exp1", "--out", str(r), "--force"]),
        "metrics.csv",
        "changed since servo wrote it",
    )
    assert (r / "metrics.csv").read_text() == "metric,value\nmine,1\n"


def test_check_into_a_folder_whose_manifest_is_not_servos(tmp_path):
    m3 = tmp_path / "m3"
    m3.mkdir()
    (m3 / "manifest.json").write_text("{}")
    (m3 / "thesis_draft.tex").write_text("x\n")
    before = _bytes(m3)
    _refused(CLI.invoke(app, ["check", "exp1", "--out", str(m3)]), "thesis_draft.tex")
    assert _bytes(m3) == before


@pytest.mark.parametrize("name", ["variants", "sweeps", "tolerance"])
def test_a_spec_may_not_take_the_name_of_a_folder_servo_keeps(tmp_path, name):
    spec = tmp_path / f"{name}.toml"
    source = (CLI.invoke(app, ["show", "exp1"]).output).replace('id = "exp1"', f'id = "{name}"')
    spec.write_text(source)
    _refused(
        CLI.invoke(app, ["run", str(spec), "--results", str(tmp_path / "r")]), "choose another id"
    )
    assert not (tmp_path / "r").exists()


def test_a_results_folder_that_is_a_link_is_refused_before_anything_runs(tmp_path):
    target = tmp_path / "elsewhere"
    target.mkdir()
    (target / "keep.txt").write_text("mine\n")
    link = tmp_path / "results" / "exp1"
    link.parent.mkdir()
    link.symlink_to(target)
    _refused(
        CLI.invoke(app, ["run", "exp1", "--results", str(tmp_path / "results")]), "symbolic link"
    )
    assert _bytes(target) == {"keep.txt": b"mine\n"}
    assert sorted(p.name for p in link.parent.iterdir()) == ["exp1"]  # no staging left


def test_two_writers_with_different_temporary_folders_meet_the_same_lock(tmp_path, monkeypatch):
    out = tmp_path / "exp1"
    with folder_lock(out):
        other = tmp_path / "other_tmp"
        other.mkdir()
        monkeypatch.setenv("TMPDIR", str(other))
        monkeypatch.setattr(tempfile, "tempdir", None)  # re-read TMPDIR
        _refused(CLI.invoke(app, ["run", "exp1", "--out", str(out)]), "another servo process")
    assert not out.exists()


@pytest.mark.parametrize(
    ("code", "message"),
    [(errno.ENOSPC, "No space left on device"), (errno.EROFS, "Read-only file system")],
)
def test_a_full_or_read_only_disk_names_the_path_and_keeps_the_old_result(
    tmp_path, monkeypatch, code, message
):
    import pandas as pd

    out = tmp_path / "exp1"
    assert CLI.invoke(app, ["run", "exp1", "--out", str(out)]).exit_code == 0
    before = _bytes(out)

    def no_room(self, *args, **kwargs):
        raise OSError(code, os.strerror(code))  # as a library's writer raises it: no path

    monkeypatch.setattr(pd.DataFrame, "to_csv", no_room)
    _refused(CLI.invoke(app, ["run", "exp1", "--out", str(out), "--force"]), message, ".csv")
    assert _bytes(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["exp1"]


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("runs.linear.plant", "os:system"),
        ("runs.linear.controller.kind", "os:system"),
        ("plots.regulator.kind", "os:system"),
        ("paper", "os:system"),
    ],
)
def test_no_spec_value_can_import_a_module(key, value):
    result = CLI.invoke(app, ["show", "exp1", "--set", f"{key}={value}"])
    assert result.exit_code == 2 and "os:system" in result.output
    assert "Traceback" not in result.output


def test_an_analysis_kind_cannot_import_a_module(tmp_path):
    spec = tmp_path / "x.toml"
    source = CLI.invoke(app, ["show", "exp2"]).output
    assert '[[analyses]]\nkind = "time_optimal"\n' in source
    spec.write_text(source.replace('kind = "time_optimal"\n', 'kind = "os:system"\n', 1))
    result = CLI.invoke(app, ["show", str(spec)])
    assert result.exit_code == 2 and "os:system" in result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize("bad", ["../exp1", "a/b", "..", "exp1/.."])
def test_ids_with_a_path_in_them_fail_the_id_pattern(tmp_path, bad):
    spec = tmp_path / "x.toml"
    spec.write_text(
        CLI.invoke(app, ["show", "exp1"]).output.replace('id = "exp1"', f'id = "{bad}"')
    )
    result = CLI.invoke(app, ["run", str(spec), "--results", str(tmp_path / "r")])
    assert result.exit_code == 2 and "id" in result.output
    assert not (tmp_path / "r").exists()


def test_a_report_of_another_results_folder_leaves_the_checkouts_readme_alone(tmp_path):
    # the README's tables describe the checkout's results/; a report of a folder of one's own
    # (here: empty) used to overwrite them with "not run"
    from servo_cli.defaults import experiments_dir

    readme = experiments_dir().resolve().parent / "README.md"
    before = (readme.read_bytes(), readme.stat().st_mtime_ns)
    result = CLI.invoke(app, ["report", "--results", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "README left alone" in result.output
    assert (readme.read_bytes(), readme.stat().st_mtime_ns) == before
    assert (tmp_path / "REPORT.md").is_file()


@pytest.mark.parametrize(
    "manifest",
    [
        "[]",  # JSON, but no object
        '{"files": {"a.csv": "0" }}',  # no spec hash: not servo's
        '{"spec_hash": "x", "files": ["a.csv"]}',  # files not a mapping
        '{"spec_hash": "x", "files": {"a.csv": 5}}',  # a digest that is no text
        '{"spec_hash": 5, "files": {"a.csv": "0"}}',
    ],
)
def test_a_manifest_is_servos_only_with_a_spec_hash_and_files_named_by_digest(tmp_path, manifest):
    # files._listed: what lets servo replace a folder is a manifest object with a text
    # spec_hash and a mapping of file names to text digests; anything else lists nothing
    from servo_cli.record.files import _listed

    (tmp_path / "manifest.json").write_text(manifest)
    assert _listed(tmp_path) is None
    (tmp_path / "manifest.json").write_text('{"spec_hash": "x", "files": {"a.csv": "0"}}')
    assert _listed(tmp_path) == {"a.csv": "0"}


# Every command that writes refuses before writing anything when one file or folder it would
# write is the user's (issue 31): servo report, report --html, run --all --workers, check,
# tolerance. (sweep: the tests at the top.)


def _tree(root):
    files = (p for p in sorted(root.rglob("*")) if p.is_file())
    return {str(p.relative_to(root)): p.read_bytes() for p in files}


def test_report_in_a_folder_of_the_users_own_refuses_naming_their_report(tmp_path, monkeypatch):
    (tmp_path / "results").mkdir()
    (tmp_path / "REPORT.md").write_text("# my report\n")
    (tmp_path / "results" / "REPORT.md").write_text("# my results, by hand\n")
    monkeypatch.chdir(tmp_path)
    before = _tree(tmp_path)
    _refused(CLI.invoke(app, ["report"]), "results/REPORT.md", "servo did not write it")
    assert _tree(tmp_path) == before


def test_report_html_over_the_users_page_refuses_before_writing_the_markdown(tmp_path):
    (tmp_path / "REPORT.html").write_text("<html>my page</html>\n")
    before = _tree(tmp_path)
    result = CLI.invoke(app, ["report", "--html", "--results", str(tmp_path), "--no-readme"])
    _refused(result, "REPORT.html", "servo did not write it")
    assert _tree(tmp_path) == before  # no REPORT.md either


def test_report_rewrites_the_reports_it_wrote_and_only_those(tmp_path):
    from servo_cli.record.files import GENERATED

    args = ["report", "--html", "--results", str(tmp_path), "--no-readme"]
    assert CLI.invoke(app, args).exit_code == 0
    for name in ("REPORT.md", "REPORT.html"):
        assert (tmp_path / name).read_text().splitlines()[0] == GENERATED
    assert CLI.invoke(app, args).exit_code == 0  # its own: rewritten (here: unchanged)
    (tmp_path / "REPORT.md").write_text("mine now\n" + (tmp_path / "REPORT.md").read_text())
    _refused(CLI.invoke(app, args), "REPORT.md")


def test_report_leaves_a_readme_with_the_markers_alone_outside_a_checkout_of_servo(
    tmp_path, monkeypatch
):
    # the user's project, with specs of their own and a README that copied servo's markers
    from servo_cli.defaults import shipped_experiments
    from servo_cli.report.markdown import README_END, README_START, TALLY_END, TALLY_START

    (tmp_path / "experiments").mkdir()
    (tmp_path / "results").mkdir()
    (tmp_path / "experiments" / "exp1.toml").write_bytes(
        (shipped_experiments() / "exp1.toml").read_bytes()
    )
    readme = tmp_path / "README.md"
    markers = [README_START, "my table", README_END, TALLY_START, "my tally", TALLY_END]
    readme.write_text("# mine\n" + "\n".join(markers) + "\n")
    before = readme.read_bytes()
    monkeypatch.chdir(tmp_path)
    result = CLI.invoke(app, ["report"])
    assert result.exit_code == 0, result.output
    assert "README left alone: not in a checkout of servo" in result.output
    assert readme.read_bytes() == before


def test_run_all_with_workers_and_a_notebook_in_one_folder_writes_nothing_anywhere(tmp_path):
    r = tmp_path / "r"
    (r / "exp1").mkdir(parents=True)
    (r / "exp1" / "notes.ipynb").write_text("{}")
    result = CLI.invoke(app, ["run", "--all", "--force", "--workers", "2", "--results", str(r)])
    _refused(result, "exp1", "notes.ipynb")
    assert _tree(tmp_path) == {"r/exp1/notes.ipynb": b"{}"}  # no other folder, no staging


def test_check_keeping_results_refuses_before_it_runs_if_one_folder_is_the_users(tmp_path):
    r = tmp_path / "r"
    (r / "exp2").mkdir(parents=True)
    (r / "exp2" / "thesis.tex").write_text("x\n")
    _refused(CLI.invoke(app, ["check", "exp1", "exp2", "--results", str(r)]), "thesis.tex")
    assert _tree(tmp_path) == {"r/exp2/thesis.tex": b"x\n"}  # exp1 was not run into r/


def test_check_refuses_before_it_runs_if_the_verdict_file_is_the_users(tmp_path, monkeypatch):
    import shutil

    from servo_cli.defaults import shipped_experiments

    res = tmp_path / "res"
    shutil.copytree(shipped_experiments().parent / "results" / "exp1", res / "exp1")
    (res / "check.json").write_text('{"my": "notes"}\n')
    monkeypatch.setenv("SERVO_RESULTS", str(res))
    before = _tree(tmp_path)
    _refused(CLI.invoke(app, ["check", "exp1"]), "check.json", "servo did not write it")
    assert _tree(tmp_path) == before


def test_tolerance_refuses_before_it_measures_if_one_table_is_the_users(tmp_path, monkeypatch):
    import shutil

    from servo_cli.defaults import shipped_experiments

    res = tmp_path / "res"
    shutil.copytree(shipped_experiments().parent / "results" / "exp1", res / "exp1")
    (res / "tolerance").mkdir()
    (res / "tolerance" / "exp2.json").write_text('{"mine": 1}\n')
    monkeypatch.setenv("SERVO_RESULTS", str(res))
    before = _tree(tmp_path)
    args = ["tolerance", "exp1", "exp2", "--trials", "1", "--no-environments"]
    _refused(CLI.invoke(app, args), "exp2.json", "servo did not write it")
    assert _tree(tmp_path) == before  # exp1's table was not measured nor written


def test_report_of_other_specs_leaves_the_checkouts_readme_alone(tmp_path, monkeypatch):
    # in a checkout of servo, specs of one's own (--experiments): the README's tables list the
    # checkout's specs, never another folder's (they were rewritten with that folder's list)
    from servo_cli.defaults import shipped_experiments
    from servo_cli.report.markdown import README_END, README_START, TALLY_END, TALLY_START

    (tmp_path / "pyproject.toml").write_text('[project]\nname = "servo-cli"\n')
    for folder in ("experiments", "specs"):
        (tmp_path / folder).mkdir()
        (tmp_path / folder / "exp1.toml").write_bytes(
            (shipped_experiments() / "exp1.toml").read_bytes()
        )
    readme = tmp_path / "README.md"
    readme.write_text("\n".join([README_START, "x", README_END, TALLY_START, "y", TALLY_END]))
    before = readme.read_bytes()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("SERVO_EXPERIMENTS", str(tmp_path / "specs"))
    result = CLI.invoke(app, ["report"])
    assert result.exit_code == 0, result.output
    assert "README left alone: the specs of" in result.output
    assert readme.read_bytes() == before
