"""Shared fixtures: the paper A models with the parameter table's values."""

from functools import cache

import numpy as np
import pytest

from servo_cli import runner
from servo_cli.params import A_MINUS, A_PLUS, PAPER_A, linear_coefficients
from servo_cli.plants import LinearServo, NonlinearServo
from servo_cli.spec import load, spec_path

P = {k: v.value for k, v in PAPER_A.items()}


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


@cache
def experiment(exp_id: str) -> runner.Result:
    """Run a shipped experiment once per test session (results are never written here)."""
    return runner.run(load(spec_path(exp_id)))
