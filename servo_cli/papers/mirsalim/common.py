"""Pieces every paper B analysis and kind shares: the sampling check, the self-tuners, units.

Every random draw of paper B's runs comes from the spec's seed (``servo_cli.sim.resolve``), so the
same spec and seed give the same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from servo_cli.errors import SpecError
from servo_cli.papers.mirsalim.controllers.selftuning import (
    MinimumVarianceSelfTuner,
    PolePlacementSelfTuner,
    PulseReference,
    SelfTuner,
    double_pole,
)
from servo_cli.spec.schema import ExperimentSpec

Array = NDArray[np.float64]

EQUATIONS = {"eq18": "Eq. (18)", "eq22": "Eq. (22)", "eq23": "Eq. (23)", "eq24": "Eq. (24)"}
"""The four discrete models of Sec. 3 and their equation numbers."""

UNITS = {
    "a1": "-",
    "a2": "-",
    "b1": "rad/V",
    "b2": "rad/V",
    "c1": "rad s^2/m",
    "c2": "rad s^2/m",
    "a1+a2": "-",
    "a1+2a2": "-",
    "b1+b2": "rad/V",
    "c1+c2": "rad s^2/m",
    "kappa": "V s^2/m",
    "alpha": "1/s",
    "beta": "rad/(V s^2)",
    "gamma_ml": "1/m",
}
"""Units of the regression parameters (Eq. 28b), their sums and what they hold."""


def kappa_unit(u_unit: str) -> str:
    """Unit of kappa = (c1 + c2) / (b1 + b2) for a control in ``u_unit``: V s^2/m for paper B's
    voltage, s^2/m for a dimensionless control (another paper's scaled u)."""
    return "s^2/m" if u_unit == "-" else f"{u_unit} s^2/m"


def metric_name(quantity: str) -> str:
    """Return a quantity name usable in a metric key and a ``{metric}`` template (no ``+``)."""
    return quantity.replace("+", "_plus_")


def parameters(spec: ExperimentSpec) -> dict[str, float]:
    """Return paper B's parameter table with the spec's overrides; check the sampling period.

    Paper B samples at ``Delta`` (``[params]``); the spec's ``ts`` must agree so that there is
    one sampling period.
    """
    p = spec.param_values()
    if not math.isclose(spec.ts, p["Delta"], rel_tol=1e-12):
        raise SpecError(
            f"{spec.id}: ts = {spec.ts} s differs from params.Delta = {p['Delta']} s; "
            "paper B samples at Delta, set both"
        )
    return p


class _TunerArgs(TypedDict):
    """The arguments both self-tuners of ``self_tuner`` take (``SelfTuner``'s attributes)."""

    reference: PulseReference
    q0: Array
    P0: float
    V_max: float
    g: float
    lam: float
    estimated: Array


def self_tuner(
    kind: str,
    p: Mapping[str, float],
    reference: PulseReference,
    q0: Array,
    V_max: float,
    estimated: Array | None = None,
) -> SelfTuner:
    """Return the minimum-variance (``mv``, Eqs. 38-40) or pole-placement (``pp``) self-tuner.

    Both use feedback linearisation (Eq. 33) and RLS (Eq. 29) with the table's P0 and lam; C and
    A_m are double poles at omega_c and omega_m, A_o = q - p_o
    (``servo_cli.papers.mirsalim.params``). ``estimated`` marks the parameters of Eq. (28b) RLS
    estimates (1) or holds at ``q0`` (0); all six by default.
    """
    common: _TunerArgs = {
        "reference": reference,
        "q0": q0,
        "P0": p["P0"],
        "V_max": V_max,
        "g": p["g"],
        "lam": p["lam"],
        "estimated": np.ones(6) if estimated is None else estimated,
    }
    if kind == "mv":
        return MinimumVarianceSelfTuner(**common, C=double_pole(p["omega_c"], p["Delta"]))
    return PolePlacementSelfTuner(**common, Am=double_pole(p["omega_m"], p["Delta"]), p_o=p["p_o"])


def kappa_of(q: Array) -> Array:
    """Return the gravity coefficient of Eq. (33), kappa = (c1 + c2) / (b1 + b2), of estimates q.

    By Eq. (26) it estimates gamma m l / beta: Va = Var - kappa g sin(theta).
    """
    return (q[..., 4] + q[..., 5]) / (q[..., 2] + q[..., 3])
