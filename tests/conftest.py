"""Shared fixtures: the paper A models, and one run per experiment spec per test session.

``runner.run`` is wrapped for the whole session by a cache keyed on the spec hash, so the CLI
tests (``servo check``, ``servo run``), the drift test and the reproduction tests share one run
of each spec: no experiment is computed twice in one ``make test``. A test that must see two
independent runs (determinism) calls ``fresh_run``, on a short variant.
"""

import os

# One OpenBLAS thread, set before numpy loads it (a value of the user's own is kept): the tests'
# matrices are small (the largest, SLSQP's in the direct method, some 360 x 360), and OpenBLAS's
# threads on them only contend for the 2 cores. Measured on a busy 2-core machine: the 60-interval
# direct method took 28.7 s with the default threads and 1.8 s with one; the 120-interval test
# 413 s of a fresh make test's 706. exp5's files are byte for byte the same either way.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from servo_cli.kinds.context import Result
from servo_cli.papers.gorczyca.params import A_MINUS, A_PLUS, PAPER_A, linear_coefficients
from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo
from servo_cli.record import outputs, runner
from servo_cli.spec.forms import spec_hash
from servo_cli.spec.loading import load, spec_path
from servo_cli.spec.schema import ExperimentSpec

P = {k: v.value for k, v in PAPER_A.items()}

fresh_run = runner.run
"""The runner itself, uncached: for tests that compare two independent runs."""

_RESULTS: dict[str, Result] = {}
_FOLDERS: dict[str, Path] = {}


def cached_run(
    spec: ExperimentSpec, max_samples: int = runner.MAX_SAMPLES, on_step=runner._quiet
) -> Result:
    """Return the result of ``spec``, computed once per test session (keyed by its hash); the
    steps are told only when it is computed."""
    runner.check_size(spec, max_samples)
    # mutmut (make test-mutation) forks one process per mutant after a first pass over the
    # tests: a result cached before the fork belongs to the unmutated code
    key = f"{spec_hash(spec)}:{os.environ.get('MUTANT_UNDER_TEST', '')}"
    if key not in _RESULTS:
        _RESULTS[key] = fresh_run(spec, max_samples, on_step)
    return _RESULTS[key]


@pytest.fixture(autouse=True, scope="session")
def _one_run_per_spec():
    runner.run = cached_run
    yield
    runner.run = fresh_run


def experiment(exp_id: str) -> Result:
    """Return the result of a shipped experiment (the session's one run of it)."""
    return cached_run(load(spec_path(exp_id)))


@pytest.fixture(scope="session")
def written(tmp_path_factory):
    """Return a function ``exp_id -> folder`` holding the session's run written as files."""

    def write(exp_id: str) -> Path:
        key = f"{exp_id}:{os.environ.get('MUTANT_UNDER_TEST', '')}"  # as cached_run's key
        if key not in _FOLDERS:
            folder = tmp_path_factory.mktemp("results") / exp_id
            outputs.write(experiment(exp_id), folder, datetime.now(UTC), figures=False)
            _FOLDERS[key] = folder
        return _FOLDERS[key]

    return write


@pytest.fixture
def linear() -> LinearServo:
    a, b = linear_coefficients(P["Ts"], P["n"], P["Ks"], P["vmax"])
    return LinearServo(a=a, b=b)


@pytest.fixture
def nonlinear() -> NonlinearServo:
    return NonlinearServo(c=P["c"], alpha=P["alpha"], a_minus=A_MINUS, a_plus=A_PLUS)


@pytest.fixture
def x1f() -> float:
    return 10 * np.pi / 9


@pytest.fixture(autouse=True)
def _results_root_restored() -> Iterator[None]:
    """``servo --results DIR`` sets SERVO_RESULTS for the rest of its process (cli.main); under
    CliRunner that process is the test session, so each test leaves it as it found it."""
    before = os.environ.get("SERVO_RESULTS")
    yield
    if before is None:
        os.environ.pop("SERVO_RESULTS", None)
    else:
        os.environ["SERVO_RESULTS"] = before


@pytest.fixture(autouse=True)
def _figures_closed() -> Iterator[None]:
    """Close the figures a test opened (figure functions return theirs open, for the caller to
    save): matplotlib warns from the 21st open figure, and the warning is an error here, so a
    test's outcome would depend on how many figures the tests before it left open."""
    yield
    plt.close("all")
