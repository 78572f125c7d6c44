"""exp6 (paper B, Secs. 2-3 and the Appendix): the models checked against themselves.

* ``datasheet``: the Appendix's datasheet recomputed from its own entries.
* ``discrete_models``: Eqs. (18), (22), (23), (24) against the exact ZOH model at several
  sampling periods, and the printed Eq. (26) against Eq. (24) with Eq. (13).
* ``time_scales``: third- against second-order model, smooth against switching input, and the
  parasitic voltage V_ud of Eqs. (7)-(8).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from servo_cli.kinds.context import AnalysisContext, Output
from servo_cli.numerics import portable
from servo_cli.papers.mirsalim.analyses.discrete import (
    MODELS,
    exactness,
    missing_input_error,
    one_step_errors,
    zoh_difference,
)
from servo_cli.papers.mirsalim.analyses.timescales import (
    compare_time_scales,
    sine_input,
    square_input,
)
from servo_cli.papers.mirsalim.common import EQUATIONS, parameters
from servo_cli.papers.mirsalim.controllers.rls import regression_parameters
from servo_cli.papers.mirsalim.kinds.analyses import (
    DatasheetOptions,
    DiscreteModelsOptions,
    TimeScalesOptions,
)
from servo_cli.papers.mirsalim.params import (
    datasheet_consistency,
    design_coefficients,
    inconsistent,
)
from servo_cli.papers.mirsalim.plants import MotorArm2, MotorArm3


def datasheet(options: DatasheetOptions, ctx: AnalysisContext) -> Output:
    """The Appendix of paper B checked against itself (``params.datasheet_consistency``).

    Returns the table ``datasheet`` (each entry recomputed from the others) and the metrics
    ``datasheet.n_inconsistent``, ``datasheet.consistent`` (1 if every check is within
    ``rel_tol``), ``datasheet.<quantity>.rel_dev`` and ``datasheet.consistent_max_dev`` (the
    largest |rel_dev| of the checks within ``rel_tol``; NaN if none is).
    """
    checks = datasheet_consistency(parameters(ctx.spec))
    bad = inconsistent(checks, options.rel_tol)
    result = Output()
    result.tables["datasheet"] = pd.DataFrame(
        {
            "quantity": [c.quantity for c in checks],
            "printed [SI]": [c.printed for c in checks],
            "computed [SI]": [c.computed for c in checks],
            "formula": [c.formula for c in checks],
            "rel_dev [-]": [c.rel_dev for c in checks],
            "consistent": [c not in bad for c in checks],
        }
    )
    agree = [abs(c.rel_dev) for c in checks if c not in bad]
    result.metrics |= {
        "datasheet.n_inconsistent": float(len(bad)),
        "datasheet.consistent": float(not bad),
        "datasheet.consistent_max_dev": max(agree) if agree else math.nan,
    } | {f"datasheet.{_slug(c.quantity)}.rel_dev": c.rel_dev for c in checks}
    return result


def _slug(quantity: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", quantity).strip("_")


def discrete_models(options: DiscreteModelsOptions, ctx: AnalysisContext) -> Output:
    """Check the four discrete models of Sec. 3 (paper B) against the exact ZOH discretisation.

    For each sampling period: the largest relative coefficient error of each model against
    ``scipy.signal.cont2discrete`` (``servo_cli.papers.mirsalim.analyses.discrete.exactness``; for
    Eq. 23 the larger of its state-space and its input-output form) and its one-step prediction
    error on the exact samples of Eq. (12) under a held sinusoidal voltage, u = beta Va (Eq. 15).
    Then the regression coefficients of Eq. (26) as printed and corrected against the ZOH model of
    Eq. (12) with u = beta Va + gamma m l g sin(theta) held (Eqs. 13, 15, 24).

    Returns table ``discrete_models`` and metrics ``discrete.MODEL.coef_err`` (largest over the
    periods), ``.exact`` (0/1), ``.rel_err`` / ``.rms_err`` (one-step error at the spec's Delta),
    ``.slope`` (approximate models: log-log slope of the relative one-step error against Delta),
    ``discrete.eq22_over_eq18`` (ratio of the one-step errors at the spec's Delta; ``_min``,
    ``_max`` over the periods), ``discrete.eq22_better_from`` [s] (``better_from``: the period
    from which Eq. 22 predicts better than Eq. 18), ``discrete.missing_input_err`` (the error of
    a model without the u_k+1 term at the spec's Delta, ``discrete.missing_input_error``), the
    claim metrics ``discrete.two_exact_two_approximate``,
    ``discrete.eq22_more_accurate`` (smaller one-step error at every period),
    ``discrete.eq22_coef_better``, ``discrete.eq18_depends_on_Delta`` (error growing with
    Delta), and ``eq26.*`` (``eq26_check``).
    """
    p = parameters(ctx.spec)
    d = design_coefficients(p)
    result = Output()
    rows = []
    for Delta in [*options.Deltas, p["Delta"]]:
        coef = exactness(d.alpha, Delta)
        coef["eq23"] = max(coef["eq23"], coef.pop("eq23_state_space"))
        t = np.arange(round(options.duration / Delta)) * Delta
        u = d.beta * options.input_voltage * portable.sin(2.0 * np.pi * options.input_frequency * t)
        err = one_step_errors(d.alpha, Delta, u)
        for name in MODELS:
            rows.append(
                {
                    "model": name,
                    "equation": EQUATIONS[name],
                    "Delta [s]": Delta,
                    "exact": int(coef[name] <= options.exact_tol),
                    "max coefficient error [-]": coef[name],
                    "one-step RMS error [rad]": err[name]["rms"],
                    "one-step max error [rad]": err[name]["max"],
                    "one-step relative error [-]": err[name]["rel"],
                }
            )
    frame = pd.DataFrame(rows)
    at_spec = frame.iloc[len(options.Deltas) * len(MODELS) :]
    grid = frame.iloc[: len(options.Deltas) * len(MODELS)]
    result.tables["discrete_models"] = grid.reset_index(drop=True)
    m = result.metrics
    rel = {}
    for name in MODELS:
        g = grid[grid["model"] == name]
        s = at_spec[at_spec["model"] == name].iloc[0]
        rel[name] = g["one-step relative error [-]"].to_numpy()
        m[f"discrete.{name}.coef_err"] = float(g["max coefficient error [-]"].max())
        m[f"discrete.{name}.exact"] = float(g["exact"].all())
        m[f"discrete.{name}.rel_err"] = float(s["one-step relative error [-]"])
        m[f"discrete.{name}.rms_err"] = float(s["one-step RMS error [rad]"])
        if not m[f"discrete.{name}.exact"]:
            slope = np.polyfit(portable.log(options.Deltas), portable.log(rel[name]), 1)[0]
            m[f"discrete.{name}.slope"] = float(slope)
    coef22 = grid[grid["model"] == "eq22"]["max coefficient error [-]"].to_numpy()
    coef18 = grid[grid["model"] == "eq18"]["max coefficient error [-]"].to_numpy()
    m["discrete.two_exact_two_approximate"] = float(
        m["discrete.eq23.exact"] == m["discrete.eq24.exact"] == 1.0
        and m["discrete.eq18.exact"] == m["discrete.eq22.exact"] == 0.0
    )
    m["discrete.eq22_more_accurate"] = float(np.all(rel["eq22"] < rel["eq18"]))
    m["discrete.eq22_coef_better"] = float(np.all(coef22 < coef18))
    ratio = rel["eq22"] / rel["eq18"]
    m["discrete.eq22_over_eq18"] = m["discrete.eq22.rel_err"] / m["discrete.eq18.rel_err"]
    m["discrete.eq22_over_eq18_min"] = float(np.min(ratio))
    m["discrete.eq22_over_eq18_max"] = float(np.max(ratio))
    m["discrete.eq22_better_from"] = better_from(options.Deltas, rel["eq22"], rel["eq18"])
    m["discrete.missing_input_err"] = missing_input_error(
        d.alpha, options.input_frequency, p["Delta"]
    )
    m["discrete.eq18_depends_on_Delta"] = float(np.all(np.diff(rel["eq18"]) > 0.0))
    m |= eq26_check(p)
    return result


def better_from(Deltas: list[float], err: NDArray[np.float64], other: NDArray[np.float64]) -> float:
    """Return the least of ``Deltas`` (increasing) from which ``err < other`` holds at every
    larger period too; NaN if it does not hold at the largest."""
    worse = np.flatnonzero(~(np.asarray(err) < np.asarray(other)))
    if worse.size and worse[-1] == len(Deltas) - 1:
        return math.nan
    return float(Deltas[worse[-1] + 1]) if worse.size else float(Deltas[0])


def eq26_check(p: Mapping[str, float]) -> dict[str, float]:
    """Return the check of Eq. (26), paper B, as printed and corrected, against the ZOH model.

    Eq. (25) is Eq. (24) with u = beta Va + gamma m l g sin(theta) (Eqs. 13, 15), so its exact
    coefficients are [a1, a2, beta n1, beta n0, gamma m l n1, gamma m l n0] of the ZOH model
    (``zoh_difference``). ``eq26.corrected_err`` and ``eq26.printed_err`` are the largest
    relative coefficient errors of ``regression_parameters`` and of Eq. (26b) as printed (c2 with
    the opposite sign); ``eq26.printed_exact`` is 0/1; ``eq26.printed_gain_ratio`` is the printed
    c1 + c2 over the correct one (the gravity gain the model would have at rest).
    """
    d = design_coefficients(p)
    gml = d.gamma * p["m"] * p["l"]
    z = zoh_difference(d.alpha, p["Delta"])
    q_zoh = np.array([z.a1, z.a2, d.beta * z.n1, d.beta * z.n0, gml * z.n1, gml * z.n0])
    q = regression_parameters(d.alpha, d.beta, gml, p["Delta"])
    printed = q * np.array([1, 1, 1, 1, 1, -1])
    corrected_err = float(np.max(np.abs(q - q_zoh) / np.abs(q_zoh)))
    printed_err = float(np.max(np.abs(printed - q_zoh) / np.abs(q_zoh)))
    return {
        "eq26.corrected_err": corrected_err,
        "eq26.printed_err": printed_err,
        "eq26.printed_exact": float(printed_err <= 1e-12),
        "eq26.printed_gain_ratio": float((printed[4] + printed[5]) / (q[4] + q[5])),
    }


def time_scales(options: TimeScalesOptions, ctx: AnalysisContext) -> Output:
    """Compare the third-order model (Eq. 3) with the design model (Eq. 12), Sec. 2 of paper B.

    Both are driven from rest at theta = 0 (gravity included) by a smooth sine and by a square
    wave of the same amplitude (``servo_cli.papers.mirsalim.analyses.timescales``); the parasitic
    voltage V_ud = Ra I - (Va - Kb omega) (Eqs. 6-8) is recorded. Returns table ``time_scales`` and
    metrics ``timescales.INPUT.{dtheta_max, domega_max, domega_rel, V_ud_max, V_ud_rms, V_ud_rel}``,
    ``timescales.V_ud_ratio`` (switching over smooth, of V_ud_rel), ``timescales.domega_ratio``
    (switching over smooth, of the largest velocity differences domega_max: both inputs have
    the same amplitude, and the words quote the absolute differences),
    ``timescales.mu`` [s] (La / Ra, the time constant of the parasitic pole -1 / mu of Eq. 8),
    ``timescales.mu_beta_A`` [rad/s] (the current of Eq. 4b lags a jump dV of Va as
    exp(-t / mu), which costs the velocity beta mu dV against Eq. 12b; the square wave's first
    jump, from rest to A, leaves it mu beta A behind and each later one, by 2 A, swings it as far
    ahead or behind) and the claim
    metrics ``timescales.switching_excites`` (V_ud_ratio >= ``excitation_ratio``),
    ``timescales.smooth_agrees`` and ``timescales.switching_degrades`` (the velocity difference
    under the smooth / switching input within / beyond ``agreement``).
    """
    p = parameters(ctx.spec)
    result = Output()
    m3, m2 = MotorArm3.from_params(p), MotorArm2.from_params(p)
    h = m3.mu / options.steps_per_mu
    inputs = {
        "smooth": sine_input(options.amplitude, options.smooth_frequency),
        "switching": square_input(options.amplitude, options.switching_frequency),
    }
    frames, summary = [], {}
    for name, Va in inputs.items():
        c = compare_time_scales(m3, m2, Va, options.duration, h)
        summary[name] = c.summary()
        for key, value in summary[name].items():
            result.metrics[f"timescales.{name}.{key}"] = value
        frames.append(
            pd.DataFrame(
                {
                    "input": name,
                    "t [s]": c.t,
                    "Va [V]": c.Va,
                    "theta3 [rad]": c.x3[:, 0],
                    "theta2 [rad]": c.x2[:, 0],
                    "omega3 [rad/s]": c.x3[:, 1],
                    "omega2 [rad/s]": c.x2[:, 1],
                    "I [A]": c.x3[:, 2],
                    "V_ud [V]": c.V_ud,
                }
            )
        )
    result.tables["time_scales"] = pd.concat(frames, ignore_index=True)
    s, w = summary["smooth"], summary["switching"]
    m = result.metrics
    m["timescales.mu"] = m3.mu
    m["timescales.mu_beta_A"] = m3.mu * design_coefficients(p).beta * options.amplitude
    m["timescales.V_ud_ratio"] = w["V_ud_rel"] / s["V_ud_rel"]
    m["timescales.domega_ratio"] = w["domega_max"] / s["domega_max"]
    m["timescales.switching_excites"] = float(
        m["timescales.V_ud_ratio"] >= options.excitation_ratio
    )
    m["timescales.smooth_agrees"] = float(s["domega_rel"] <= options.agreement)
    m["timescales.switching_degrades"] = float(w["domega_rel"] > options.agreement)
    return result
