"""A fuzzed spec suite: any mutation of a shipped spec loads, or fails with one line.

Hypothesis mutates every shipped spec (values of other types at any depth, deleted and added
keys, flipped, inserted and truncated bytes; deleted lines and whole sections of the file;
extreme integers and floats in any numeric field) and ``spec.load`` must either return a valid
spec or raise the project's ``SpecError`` with a one-line message, never another exception; a
spec with an extreme number must also pass, or be refused in one line by, what runs before any
simulation (the sample limit, the time estimate, building every run's plant and controller).
The examples are derandomised, so CI runs the same cases every time: 10 specs x 60 = 600
examples of the first kind and 10 x 20 of each other by default, ``SERVO_FUZZ_EXAMPLES=N`` per
spec and kind in the marked tier (``pytest -m fuzz``, ``make test-slow``).
"""

import math
import os
import re
import tomllib
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from servo_cli.defaults import shipped_experiments
from servo_cli.errors import ServoError, SpecError
from servo_cli.record import budget
from servo_cli.sim.resolve import build_controller, build_plant
from servo_cli.spec.loading import load
from servo_cli.spec.schema import ExperimentSpec

EXPERIMENTS_DIR = shipped_experiments()

SPECS = sorted(EXPERIMENTS_DIR.glob("*.toml"))
EXAMPLES = 60

EXTREMES = st.one_of(
    st.sampled_from([1e308, -1e308, -1, 0, 2**63, 2**63 - 1, -(2**63), 1e-308, 5e-324]),
    st.sampled_from([math.nan, math.inf, -math.inf, 10**30, 0.5, 1e9]),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
)
"""Absurd numbers for a numeric field (TOML's integers are 64-bit: 2**63 is refused as TOML)."""

SCALARS = st.one_of(
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-300, 1e308, 0.5, 2.27, 1e9]),
    st.text(max_size=20),
    st.sampled_from(["[/x]", "{nosuch}", "{x:99999999}", "rig", "bang_bang", "switching_curve"]),
    st.booleans(),
)
VALUES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=6,
)


def _paths(node, prefix=()):
    """Every path to a value in nested dicts and lists."""
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, (*prefix, i))


def _parent(data, path):
    node = data
    for part in path[:-1]:
        node = node[part]
    return node


def _toml(value) -> str:
    """Serialise a value as a TOML inline value (enough for the mutations drawn here)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return '"' + value.encode("unicode_escape").decode().replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{_toml(str(k))} = {_toml(v)}" for k, v in value.items()) + "}"


def _dump(data: dict) -> str:
    """Write a spec back as TOML: every top-level key inline."""
    return "\n".join(f"{_toml(str(k))} = {_toml(v)}" for k, v in data.items()) + "\n"


def _check(path: Path) -> ExperimentSpec | None:
    try:
        spec = load(path)
    except SpecError as exc:
        message = str(exc)
        assert message and "\n" not in message, f"not one line: {message!r}"
        return None
    assert isinstance(spec, ExperimentSpec)
    return spec


def _check_prepared(path: Path) -> None:
    """``_check``, then what runs before the first simulation: a one-line error or nothing."""
    spec = _check(path)
    if spec is None:
        return
    try:
        budget.check_size(spec)
        assert budget.estimate_seconds(spec) >= 0.0
        for run in spec.runs:
            build_plant(spec, run)
            build_controller(spec, run)
    except ServoError as exc:
        assert str(exc) and "\n" not in str(exc), f"not one line: {exc}"


@st.composite
def mutated_data(draw, path: Path):
    """A shipped spec with one to three structural mutations."""
    data = tomllib.loads(path.read_text())
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(data) if p]
        where = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["replace", "delete", "add"]))
        parent = _parent(data, where)
        if kind == "replace":
            parent[where[-1]] = draw(VALUES)
        elif kind == "delete":
            del parent[where[-1]]
        elif isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=10))] = draw(VALUES)
        else:
            parent.append(draw(VALUES))
    return data


def _numbers(node, prefix=()):
    """Every path to a number (not a boolean) in nested dicts and lists."""
    return [p for p in _paths(node, prefix) if _is_number(_at(node, p))]


def _at(data, path):
    return _parent(data, path)[path[-1]] if path else data


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


@st.composite
def extreme_numbers(draw, path: Path):
    """A shipped spec with one to three numeric fields set to extreme values."""
    data = tomllib.loads(path.read_text())
    fields = _numbers(data)
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(fields))
        _parent(data, where)[where[-1]] = draw(EXTREMES)
    return data


def _sections(lines: list[str]) -> list[tuple[int, int]]:
    """The line spans of the file's tables (``[x]``, ``[[x]]``): header to the next header."""
    starts = [
        i
        for i, line in enumerate(lines)
        if line.lstrip().startswith("[")
        and not line.lstrip().startswith("[ ")
        and "=" not in line.split("]")[0]
    ]
    return list(zip(starts, [*starts[1:], len(lines)], strict=True))


@st.composite
def deleted_lines(draw, path: Path):
    """The text of a shipped spec with lines or whole sections deleted."""
    lines = path.read_text().splitlines(keepends=True)
    for _ in range(draw(st.integers(1, 3))):
        sections = _sections(lines)
        if sections and draw(st.booleans()):
            start, end = draw(st.sampled_from(sections))
        else:
            start = draw(st.integers(0, len(lines) - 1))
            end = start + draw(st.integers(1, 3))
        del lines[start:end]
        if not lines:
            break
    return "".join(lines)


@st.composite
def mutated_bytes(draw, path: Path):
    """The bytes of a shipped spec, flipped, cut or with foreign bytes inserted."""
    raw = bytearray(path.read_bytes())
    for _ in range(draw(st.integers(1, 4))):
        at = draw(st.integers(0, len(raw) - 1))
        kind = draw(st.sampled_from(["flip", "insert", "truncate"]))
        if kind == "flip":
            raw[at] ^= 1 << draw(st.integers(0, 7))
        elif kind == "insert":
            raw[at:at] = draw(st.binary(min_size=1, max_size=4))
        else:
            raw = raw[: max(at, 1)]
    return bytes(raw)


FUZZ = settings(
    max_examples=int(os.environ.get("SERVO_FUZZ_EXAMPLES", EXAMPLES)),
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@pytest.mark.parametrize("spec_file", SPECS, ids=[p.stem for p in SPECS])
@FUZZ
@given(st.data())
def test_a_mutated_spec_loads_or_fails_with_one_line(tmp_path, spec_file, data):
    target = tmp_path / "mutated.toml"
    if data.draw(st.booleans()):
        target.write_text(_dump(data.draw(mutated_data(spec_file))))
    else:
        target.write_bytes(data.draw(mutated_bytes(spec_file)))
    _check(target)


@pytest.mark.parametrize("spec_file", SPECS, ids=[p.stem for p in SPECS])
@settings(FUZZ, max_examples=int(os.environ.get("SERVO_FUZZ_EXAMPLES", 20)))
@given(st.data())
def test_a_spec_without_some_lines_or_sections_loads_or_fails_with_one_line(
    tmp_path, spec_file, data
):
    target = tmp_path / "cut.toml"
    target.write_text(data.draw(deleted_lines(spec_file)))
    _check_prepared(target)


@pytest.mark.parametrize("spec_file", SPECS, ids=[p.stem for p in SPECS])
@settings(FUZZ, max_examples=int(os.environ.get("SERVO_FUZZ_EXAMPLES", 20)))
@given(st.data())
def test_extreme_numbers_load_or_fail_with_one_line(tmp_path, spec_file, data):
    target = tmp_path / "extreme.toml"
    target.write_text(_dump(data.draw(extreme_numbers(spec_file))))
    _check_prepared(target)


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("runs.0.replicates=10000", "10,004 trajectories"),  # 10,004 x 601 > 5e6 samples
        ("ts=1e-308", "--max-samples"),
        ("t_final=1e308", "--max-samples"),
        ("seed=-1", "=-1: Input should be greater than or equal to 0"),
        ("rig.encoder_counts=9223372036854775807", None),
        (
            "substeps=9223372036854775807",
            "=9223372036854775807: Input should be less than or equal to 1000",
        ),
        ("params.c=1e308", None),
    ],
)
def test_absurd_numbers_are_refused_before_anything_runs_or_built(override, expected):
    # each found by putting 1e308, -1, 2**63 - 1, nan and inf into every numeric field
    try:
        _check_prepared_spec(load(EXPERIMENTS_DIR / "exp4.toml", [override]))
    except SpecError as exc:
        assert expected is not None and expected in str(exc), str(exc)
        assert "\n" not in str(exc)
        return
    assert expected is None


def _check_prepared_spec(spec: ExperimentSpec) -> None:
    budget.check_size(spec)
    for run in spec.runs:
        build_plant(spec, run)
        build_controller(spec, run)


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("binary", b"\x00\x01\x02\xff"),
        ("utf16", "id = 'x'\n".encode("utf-16")),
        ("latin1_comment", b"id = 'x'\n# caf\xe9\n"),
        ("deep_arrays", b"x = " + b"[" * 1000 + b"]" * 1000),
        ("deep_tables", b"[" + b".".join([b"a"] * 3000) + b"]"),
        ("list_for_scalar", (EXPERIMENTS_DIR / "exp1.toml").read_bytes() + b"\nrig = [1]\n"),
        ("empty", b""),
    ],
)
def test_hand_made_files_are_one_line_errors(tmp_path, name, content):
    # the regression cases of the probe that fed the CLI 650 bad inputs (issue 12)
    target = tmp_path / f"{name}.toml"
    target.write_bytes(content)
    with pytest.raises(SpecError) as info:
        load(target)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(
    ("override", "expected"),
    [
        ("ts=inf", "--set ts=inf: Input should be a finite number"),
        ("ts=10", "exceeds t_final"),
        ("t_final=inf", "--set t_final=inf: Input should be a finite number"),
        ("params.c=nan", "--set params.c=nan: Input should be a finite number"),
        ("params.c=-1", "params.c = -1.0: must be > 0"),
        ("rig.u_bound=inf", "--set rig.u_bound=inf: Input should be a finite number"),
        ("runs.optimal.controller.T=9", "horizon T = 9.0 s exceeds its t_final"),
        ("runs.x=1", "runs is a list"),
        ("params.a7p=-0.2", None),  # a signed parameter may take any finite value
    ],
)
def test_numbers_outside_their_domain_are_refused(override, expected):
    if expected is None:
        load(EXPERIMENTS_DIR / "exp4.toml", [override])
        return
    with pytest.raises(SpecError, match=re.escape(expected)):
        load(EXPERIMENTS_DIR / "exp4.toml", [override])


def test_a_paper_b_spec_refuses_paper_a_parameters():
    with pytest.raises(SpecError, match="unknown parameter 'a7p'"):
        load(EXPERIMENTS_DIR / "exp8.toml", ["params.a7p=1"])


@pytest.mark.fuzz
@pytest.mark.parametrize("spec_file", SPECS, ids=[p.stem for p in SPECS])
@settings(FUZZ, max_examples=int(os.environ.get("SERVO_FUZZ_EXAMPLES", 1000)))
@given(st.data())
def test_many_mutations_load_or_fail_with_one_line(tmp_path, spec_file, data):
    target = tmp_path / "mutated.toml"
    target.write_text(_dump(data.draw(mutated_data(spec_file))))
    _check(target)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--vary", "t_final=3:6:2", "--vary", "t_final=4:5:2"], "--vary t_final: given twice"),
        (["--vary", "t_final=3:6:100000000"], "over the 100,000 a sweep may have"),
        (["--vary", "rig.dead_zone=0:0.01:1000", "--seeds", "1000"], "points (grid x seeds)"),
    ],
)
def test_sweeps_that_cannot_run_are_refused_before_anything_runs(tmp_path, args, expected):
    # found by a fresh-clone probe: a duplicate field crashed after the sweep, a huge count hung
    from typer.testing import CliRunner

    from servo_cli.cli.main import app

    result = CliRunner().invoke(app, ["sweep", "exp4", *args, "--out", str(tmp_path / "s")])
    assert result.exit_code == 2 and expected in result.output, result.output
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    ("override", "expected"),
    [("ts=0.01\nseed=5", "no line breaks"), ("id=exp2", "keeps its experiment's id")],
)
def test_overrides_that_would_be_silently_odd_are_refused(override, expected):
    with pytest.raises(SpecError, match=expected):
        load(EXPERIMENTS_DIR / "exp1.toml", [override])


@pytest.mark.fuzz
@pytest.mark.parametrize("spec_file", SPECS, ids=[p.stem for p in SPECS])
@settings(FUZZ, max_examples=int(os.environ.get("SERVO_FUZZ_EXAMPLES", 1000)))
@given(st.data())
def test_many_cuts_and_extreme_numbers_fail_with_one_line(tmp_path, spec_file, data):
    target = tmp_path / "mutated.toml"
    if data.draw(st.booleans()):
        target.write_text(data.draw(deleted_lines(spec_file)))
    else:
        target.write_text(_dump(data.draw(extreme_numbers(spec_file))))
    _check_prepared(target)
