"""Spec validation: every bad input is rejected with the file, the key and what was expected."""

from pathlib import Path

import pytest

from servo_cli.defaults import shipped_experiments, spec_files
from servo_cli.errors import SpecError
from servo_cli.spec.forms import spec_hash
from servo_cli.spec.loading import load, spec_path
from servo_cli.spec.schema import spec_values

EXPERIMENTS_DIR = shipped_experiments()

EXP3 = EXPERIMENTS_DIR / "exp3.toml"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    return path


def _exp3_with(tmp_path: Path, old: str, new: str) -> Path:
    text = EXP3.read_text()
    assert old in text
    return _write(tmp_path, text.replace(old, new, 1))


@pytest.mark.parametrize("exp_id", sorted(p.stem for p in EXPERIMENTS_DIR.glob("*.toml")))
def test_every_shipped_spec_is_valid(exp_id):
    spec = load(spec_path(exp_id))
    assert spec.id == exp_id


def test_misspelled_key_names_file_and_key(tmp_path):
    path = _exp3_with(tmp_path, "dead_zone = 0.0229", "dead_zome = 0.0229")
    with pytest.raises(SpecError, match=r"bad\.toml: rig\.dead_zome: unknown key"):
        load(path)


@pytest.mark.parametrize(
    ("old", "new", "match"),
    [
        ("ts = 0.01", "ts = -0.01", r"ts: Input should be greater than 0"),
        ("u_bound = 1.0", "u_bound = 0.0", r"rig\.u_bound: Input should be greater than 0"),
        ("seed = 3", 'seed = "three"', r"seed: Input should be a valid integer"),
        ("dead_zone = 0.0229", "dead_zone = 1.5", r"rig\.dead_zone: Input should be less than 1"),
        ("t1 = 1.62, T = 2.27", "t1 = 2.5, T = 2.27", r"T must exceed t1"),
        (
            'kind = "bang_bang", t1 = 1.60, T = 2.34',
            'kind = "bang", t1 = 1.6, T = 2.34',
            r"runs\.lin_t160\.controller\.kind: unknown controller kind 'bang' "
            r"\(nearest: bang_bang\)",
        ),
        ('calibrate = "nl_t162"\ntarget', 'calibrate = "nosuch"\ntarget', r"unknown run 'nosuch'"),
    ],
)
def test_impossible_values_are_rejected(tmp_path, old, new, match):
    with pytest.raises(SpecError, match=match):
        load(_exp3_with(tmp_path, old, new))


def test_suboptimal_bound_must_be_positive(tmp_path):
    path = EXPERIMENTS_DIR / "exp4.toml"
    with pytest.raises(
        SpecError,
        match=r"--set runs\.suboptimal\.controller\.M=0: .*than 0 \(kind 'switching_curve'\)",
    ):
        load(path, ["runs.suboptimal.controller.M=0"])


@pytest.mark.parametrize(
    ("item", "match"),
    [
        ("analyses.printed_ab.b=-1", r"greater than 0"),
        ("analyses.printed_ab.model='nonlinear'", r"a and b are the linear model's"),
        ("analyses.time_optimal_inverse.T=1.5", r"need t1 < T < 2 t1"),  # T below t1
        ("analyses.time_optimal_inverse.T=3.3", r"need t1 < T < 2 t1"),  # T beyond 2 t1
    ],
)
def test_exp1s_closed_form_variants_are_checked_when_the_spec_loads(item, match):
    with pytest.raises(SpecError, match=match):
        load(EXPERIMENTS_DIR / "exp1.toml", [item])


def test_unknown_model_parameter_is_rejected():
    with pytest.raises(SpecError, match=r"unknown parameter 'cc'"):
        load(EXP3, ["params.cc=3.0"])


def test_overrides_go_through_validation_and_change_the_hash():
    base = load(EXP3)
    changed = load(EXP3, ["params.c=3.05", "runs.nl_t162.controller.t1=1.63"], seed=11)
    assert changed.param("c") == 3.05 and base.param("c") == 2.99
    assert next(r for r in changed.runs if r.name == "nl_t162").controller.t1 == 1.63
    assert changed.seed == 11
    assert spec_hash(changed) != spec_hash(base)
    assert spec_hash(load(EXP3)) == spec_hash(base)
    with pytest.raises(SpecError, match=r"no entry named 'nosuch'"):
        load(EXP3, ["runs.nosuch.controller.t1=1.6"])
    with pytest.raises(SpecError, match=r"--set rig\.tach_noise=loud: Input should be a valid"):
        load(EXP3, ["rig.tach_noise=loud"])
    with pytest.raises(SpecError, match=r"expected key\.path=value"):
        load(EXP3, ["rig.tach_noise"])


def test_unknown_experiment_lists_the_known_ones():
    with pytest.raises(SpecError, match=r"unknown experiment 'nosuch' \(known: .*exp1"):
        spec_path("nosuch")


def test_invalid_toml_is_one_error(tmp_path):
    with pytest.raises(SpecError, match=r"not valid TOML"):
        load(_write(tmp_path, "id = \n"))


def test_unknown_analysis_and_plot_kinds_are_rejected(tmp_path):
    path = _exp3_with(tmp_path, 'kind = "model_error"', 'kind = "model_eror"')
    with pytest.raises(
        SpecError,
        match=r"analyses\.\d\.kind: unknown analysis kind 'model_eror' \(nearest: model_error\)",
    ):
        load(path)
    path = _exp3_with(tmp_path, 'kind = "errors"', 'kind = "erors"')
    with pytest.raises(SpecError, match=r"unknown plot kind 'erors'"):
        load(path)


def test_paper_b_parameters_are_checked_against_paper_bs_table():
    from servo_cli.papers.mirsalim.params import PAPER_B

    name = next(iter(PAPER_B))
    with pytest.raises(SpecError, match=r"unknown parameter 'c'"):
        load(EXP3, ['paper="B"', "params.c=3.0"])
    spec = load(EXP3, ['paper="B"', f"params.{name}=1.0"])
    assert spec.param(name) == 1.0


def test_overrides_reach_analyses_by_kind_or_index():
    exp6 = EXPERIMENTS_DIR / "exp6.toml"
    by_kind = load(exp6, ["analyses.datasheet.rel_tol=0.05"])
    by_index = load(exp6, ["analyses.0.rel_tol=0.05"])
    assert by_kind.analyses[0].rel_tol == 0.05
    assert spec_hash(by_kind) == spec_hash(by_index)
    with pytest.raises(
        SpecError, match=r"analyses\.0\.rel_tol: .*less than 1 \(kind 'datasheet'\)"
    ):
        load(exp6, ["analyses.datasheet.rel_tol=2"])


def test_a_misspelled_analysis_metric_is_refused_when_the_spec_loads(tmp_path):
    text = (EXPERIMENTS_DIR / "exp3.toml").read_text()
    assert 'metric = "readings.at_rest.nl_t162"' in text
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace('metric = "readings.at_rest.nl_t162"', 'metric = "readngs.at_rest.nl_t162"')
    )
    expected = (
        r"no run, analysis or parameter gives metric 'readngs\.at_rest\.nl_t162' "
        r"\(nearest: readings\.at_rest\.nl_t162"
    )
    with pytest.raises(SpecError, match=expected):
        load(bad)
    with pytest.raises(SpecError, match=r"paper A's table has no parameter 'cc'"):
        load(EXPERIMENTS_DIR / "exp1.toml", ['reported.t1.metric="params.cc"'])


@pytest.mark.reproduction
@pytest.mark.parametrize("exp_id", [p.stem for p in spec_files(EXPERIMENTS_DIR)])
def test_every_metric_an_analysis_returns_is_one_it_declares(exp_id):
    # the declared names are what lets a spec be checked before it runs: none may be missing
    import fnmatch

    from conftest import experiment

    from servo_cli.kinds import registry

    result = experiment(exp_id)
    spec = result.spec
    declared = [registry.analysis_kind(a.kind)[1].metric_names(a) for a in spec.analyses]
    patterns = [p for names in declared for p in names]
    runs = {r.name for r in spec.runs}
    undeclared = [
        m
        for m in result.metrics
        if m.split(".")[0] not in runs and not any(fnmatch.fnmatchcase(m, p) for p in patterns)
    ]
    assert not undeclared, undeclared


@pytest.mark.parametrize(
    ("reading_of", "match"),
    [
        ("nosuch", "reading_of names no other row 'nosuch'"),
        ("T_regulator", "names no other row 'T_regulator'"),  # itself
        ("t1", r"a reading of 't1' has its paper value \(1.6 s, not 2.34 s\)"),
    ],
)
def test_a_reading_names_another_row_of_the_same_paper_value(reading_of, match):
    with pytest.raises(SpecError, match=match):
        load(spec_path("exp1"), [f"reported.T_regulator.reading_of={reading_of}"])
    assert (
        load(spec_path("exp1"), ["reported.T_regulator.reading_of=T"])
        .reported["T_regulator"]
        .reading_of
        == "T"
    )


def test_spec_values_name_every_metric_setting_defaults_included(tmp_path):
    # exp8 without its [metrics] table: the settings its self-tuners read still have numbers a
    # note can cite ({spec.metrics.band:.0%}), the defaults; set, they follow the spec
    text = (EXPERIMENTS_DIR / "exp8.toml").read_text()
    head, _, tail = text.partition("[metrics]")
    bare = tmp_path / "exp8.toml"
    bare.write_text(head + tail[tail.index("\n[[runs]]") :])
    values = spec_values(load(bare))
    assert values["spec.metrics.band"] == 0.02 and values["spec.metrics.rise_fraction"] == 0.9
    assert "spec.metrics.t_from" not in values  # None: one pulse period, computed per run
    assert (
        spec_values(load(bare, ["metrics.rise_fraction=0.5"]))["spec.metrics.rise_fraction"] == 0.5
    )


def test_a_spec_crosses_to_a_worker_process_and_keeps_its_tables():
    # servo run --workers and the sweeps' Dask workers pickle specs: the tables a spec keeps
    # from its validation (its paper's parameters, its controllers' [metrics] defaults) must
    # pickle too (a mappingproxy did not: --workers 2 ended in a TypeError)
    import pickle

    from servo_cli.spec.loading import load, spec_path

    spec = load(spec_path("exp8"))
    back = pickle.loads(pickle.dumps(spec))
    assert back == spec
    assert back.param_values() == spec.param_values()
    assert back.metric_settings("self_tuner") == spec.metric_settings("self_tuner")
