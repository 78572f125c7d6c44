"""The words and the layout of REPORT.html as an article: every verdict read from its row, the
figures under the rows they support, the last check's commit and machine.

The expected values are those of the committed ``results/EXP/comparison.csv`` (read here, not
typed in twice) and the figures the shipped specs mark and cite.
"""

import json
import shutil

from typer.testing import CliRunner

from servo_cli.cli.main import app
from servo_cli.defaults import shipped_experiments, spec_files
from servo_cli.report.article import references, sections
from servo_cli.report.html import identifiers, report_html
from servo_cli.report.tally import groups, read_comparison, rows_of
from servo_cli.report.verdicts import conclusion, first_sentence, verdict_line
from servo_cli.spec.loading import load, spec_path

ROOT = shipped_experiments().parent
RESULTS = ROOT / "results"


def _rows(exp_id):
    spec = load(spec_path(exp_id))
    return spec, rows_of(spec, read_comparison(RESULTS / exp_id / "comparison.csv"))


def test_a_claims_band_is_in_words_never_a_band_of_zeros():
    _, rows = _rows("exp6")
    claims = [r for r in rows if r.unit == "claim"]
    frame = read_comparison(RESULTS / "exp6" / "comparison.csv").set_index("quantity")
    assert claims and all("[" not in r.band for r in claims)
    for r in claims:
        lo = frame.loc[r.quantity, "expected_lo"]
        assert r.band == ("" if lo != lo else {0.0: "does not hold", 1.0: "holds"}[lo])
    assert any(r.band == "does not hold" for r in claims)


def test_each_verdict_says_the_rows_own_numbers():
    _, rows = _rows("exp1")
    t1, horizon = (next(r for r in rows if r.quantity == q) for q in ("t1", "T"))
    frame = read_comparison(RESULTS / "exp1" / "comparison.csv").set_index("quantity")
    assert verdict_line(t1) == (
        f"Reproduced: {frame.loc['t1', 'reproduced']:.5g} s against the paper's "
        f"{frame.loc['t1', 'paper']:.5g} s, within {frame.loc['t1', 'tolerance']:g} s."
    )
    lo, hi = frame.loc["T", "expected_lo"], frame.loc["T", "expected_hi"]
    rel = 100 * frame.loc["T", "rel_dev"]
    assert verdict_line(horizon) == (
        f"Deviates by {frame.loc['T', 'abs_dev']:+.3g} ({rel:+.1f} %): "
        f"{frame.loc['T', 'reproduced']:.5g} s against the paper's 2.34 s, outside 0.01 s; "
        f"the measured reason explains [{lo:g}, {hi:g}] s."
    )
    _, checks = _rows("exp6")  # a check of the printed datasheet is no claim of the rig
    datasheet = next(r for r in checks if r.quantity == "datasheet_consistent")
    assert datasheet.origin == "check" and datasheet.status == "deviation"
    assert verdict_line(datasheet) == (
        "Deviates: the check of the paper's printed data: it does not hold; the measured reason "
        "expects that it does not hold."
    )
    _, claims = _rows("exp10")
    rig = next(r for r in claims if r.quantity == "follows_rig")
    assert rig.status == "deviation" and verdict_line(rig) == (
        "Deviates: the claim does not hold on the simulated rig (the paper: it holds); the "
        "measured reason expects that it does not hold."
    )


def test_a_papers_conclusion_names_every_value_once_under_its_status():
    specs = [load(p) for p in spec_files(ROOT / "experiments")]
    for group in groups(RESULTS, specs):
        parts, why = conclusion(group)
        named = [(words, r) for words, rows in parts for r in rows]
        everything = group.values + group.derived + group.checks
        assert sorted(id(r) for _, r in named) == sorted(id(r) for r in everything)
        words = {"reproduced": "Reproduced", "deviation": "Deviating", "fail": "Failing"}
        assert all(w == words.get(r.status, w) for w, r in named)
        assert [r for r, _ in why] == [r for r in everything if r.status in ("deviation", "fail")]


def test_a_reasons_first_sentence_does_not_end_at_an_abbreviation():
    note = "Eq. (10) as printed gives 435.67, Sec. 3.5. The rest (Fig. 4). More."
    assert first_sentence(note) == "Eq. (10) as printed gives 435.67, Sec. 3.5."
    assert first_sentence("One: Two") == "One."


def test_identifiers_in_a_note_are_code_and_the_rest_is_escaped():
    html = str(identifiers("fit rig.dead_zone, e.g. in readings.csv: `u := 1` <b> S_lq"))
    assert html == (
        'fit <code class="id">rig.dead_zone</code>, e.g. in <code class="id">readings.csv</code>: '
        '<code>u := 1</code> &lt;b&gt; <code class="id">S_lq</code>'
    )


def test_each_figure_is_under_the_rows_it_supports_and_appears_once():
    assert references("Sec. 3.2, Eqs. (25)-(26), Fig. 4") == {
        ("Sec", "3.2"),
        ("Eq", "25"),
        ("Fig", "4"),
    }
    for exp_id, expected in {
        # the regulator figure marks t1 and T_regulator; T cites its Eq. (14)
        "exp1": [
            (["t1", "T", "T_regulator"], ["regulator"]),
            ([], ["phase_plane", "g_characteristic"]),
        ],
        # one figure, cited by one row: the rows it does not support go with it too
        "exp8": [
            (
                [
                    "initial_transient",
                    "follows_after_transient",
                    "transient_is_uncompensated_gravity",
                ],
                ["tracking"],
            ),
        ],
        # Sec. 7's claims are drawn in the figure of that name; Sec. 6's claim in neither
        "exp9": [
            (
                [q for q in load(spec_path("exp9")).reported if q != "maintains_in_noise"],
                ["claims"],
            ),
            (["maintains_in_noise"], ["tracking", "disturbed"]),
        ],
    }.items():
        spec, rows = _rows(exp_id)
        got = [
            ([r.quantity for r in s.rows], [p.name for p in s.plots])
            for s in sections(spec, rows, spec.plots)
        ]
        assert got == expected, exp_id
    for path in spec_files(ROOT / "experiments"):
        spec = load(path)
        _, rows = _rows(spec.id)
        placed = [p.name for s in sections(spec, rows, spec.plots) for p in s.plots]
        assert sorted(placed) == sorted(p.name for p in spec.plots), spec.id


def test_the_page_says_the_commit_and_machine_of_the_last_check(tmp_path, monkeypatch):
    from servo_cli.record.machine import fingerprint

    res = tmp_path / "results"
    shutil.copytree(RESULTS / "exp1", res / "exp1")
    monkeypatch.setenv("SERVO_RESULTS", str(res))
    assert CliRunner().invoke(app, ["check", "exp1"]).exit_code == 0
    record = json.loads((res / "check.json").read_text())
    assert record["machine"] == fingerprint()["id"] and len(record["commit"].split()[0]) == 40
    page = report_html(res, [load(spec_path("exp1"))])
    assert (
        f"at commit <code>{record['commit']}</code> on machine <code>{record['machine']}</code>"
        in page
    )


def test_deviations_print_as_decimals():
    """exp5's S_lq is 12905.5 below the paper's 13341 (its comparison.csv): a decimal, not
    -1.29e+04; and the papers' other deviations likewise."""
    specs = [load(p) for p in spec_files(ROOT / "experiments")]
    rows = [r for g in groups(RESULTS, specs) for r in g.rows]
    assert rows and not [r.deviation for r in rows if "e+" in r.deviation or "e-" in r.deviation]
    frame = read_comparison(RESULTS / "exp5" / "comparison.csv").set_index("quantity")
    s_lq = next(r for r in rows if (r.experiment, r.quantity) == ("exp5", "S_lq"))
    assert s_lq.deviation.split()[0] == f"{frame.loc['S_lq', 'abs_dev']:+.0f}"


def test_the_page_names_each_experiments_machine_and_packages():
    from servo_cli.record.machine import describe
    from servo_cli.record.outputs import read_manifest

    specs = [load(p) for p in spec_files(ROOT / "experiments")]
    page = report_html(RESULTS, specs)
    environment = page.split('<h2 id="environment">', 1)[1]
    for spec in specs:
        m = read_manifest(RESULTS / spec.id)
        assert m is not None
        line = f"Written on machine {describe(m['machine'])}; Python {m['python']}; "
        line += ", ".join(f"{k} {v}" for k, v in m["packages"].items())
        assert line in page, spec.id
        assert f"{describe(m['machine'])}: " in environment  # each machine listed once at the end
        if "numba" not in m["packages"]:
            assert line + "; numba (its version not recorded in this manifest)" in page
