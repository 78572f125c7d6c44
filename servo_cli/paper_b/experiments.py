"""Paper B's experiments exp6-exp9 as analysis plugins (``servo_cli.plugins.ANALYSES``).

Each analysis is a pydantic options model and a function ``f(spec, options, result)`` that adds
metrics (``"name.metric" -> float``), tables (written as ``name.csv``) and trajectories to the
``servo_cli.runner.Result``. Paper B has no ``[[runs]]``: the closed loops are simulated here with
the spec's ``[params]`` (``servo_cli.paper_b.params.PAPER_B`` with overrides), its ``[rig]``
(supply saturation ``u_bound`` [V], encoder, ``angle_noise`` [rad]) and its seed.

* ``discrete_models`` (exp6, Sec. 3): Eqs. (18), (22), (23), (24) against the exact ZOH model at
  several sampling periods, and the printed Eq. (26) against Eq. (24) with Eq. (13).
* ``time_scales`` (exp6, Sec. 2): third- against second-order model, smooth against switching
  input, and the parasitic voltage V_ud of Eqs. (7)-(8).
* ``rls_convergence`` (exp7, Sec. 4, Fig. 4): the estimates of Eq. (29) in the self-tuning loop
  with ideal and with the rig's sensors; samples to the 1 % band; identifiability.
* ``self_tuning`` (exp8, Secs. 5-6, Fig. 2): the minimum-variance self-tuner with feedback
  linearisation tracking the +-90 degree pulse.
* ``self_tuner_comparison`` (exp9, Sec. 7, Fig. 3): minimum variance against pole placement
  under sensor noise and load-torque disturbances over several seeds, per claim of Sec. 7.

Every random draw comes from ``numpy.random.SeedSequence(spec.seed)`` spawns, so the same spec
and seed give the same numbers.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Annotated, Literal

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from servo_cli.errors import SpecError
from servo_cli.paper_b.discrete import MODELS, eq24, exactness, one_step_errors, zoh_difference
from servo_cli.paper_b.metrics import pulse_metrics
from servo_cli.paper_b.params import datasheet_consistency, design_coefficients, inconsistent
from servo_cli.paper_b.plants import LoadTorque, MotorArm2, MotorArm3, random_load_torque
from servo_cli.paper_b.rls import (
    COMBINATIONS,
    NAMES,
    identifiability,
    parameters_of,
    prior_without_arm,
    regression_parameters,
    regressor,
    samples_to_within,
)
from servo_cli.paper_b.selftuning import (
    MinimumVarianceSelfTuner,
    PolePlacementSelfTuner,
    PulseReference,
    SelfTuner,
    double_pole,
)
from servo_cli.paper_b.timescales import compare_time_scales, sine_input, square_input
from servo_cli.runner import Result, build_rig
from servo_cli.simulate import Trajectory, simulate
from servo_cli.spec import ExperimentSpec

Array = NDArray[np.float64]

PositiveFloat = Annotated[float, Field(gt=0)]
Fraction = Annotated[float, Field(gt=0, lt=1)]

EQUATIONS = {"eq18": "Eq. (18)", "eq22": "Eq. (22)", "eq23": "Eq. (23)", "eq24": "Eq. (24)"}
"""The four discrete models of Sec. 3 and their equation numbers."""

UNITS = {
    "a1": "-", "a2": "-", "b1": "rad/V", "b2": "rad/V", "c1": "rad s^2/m", "c2": "rad s^2/m",
    "a1+a2": "-", "a1+2a2": "-", "b1+b2": "rad/V", "c1+c2": "rad s^2/m",
    "kappa": "V s^2/m", "alpha": "1/s", "beta": "rad/(V s^2)", "gamma_ml": "1/m",
}  # fmt: skip
"""Units of the regression parameters (Eq. 28b), their sums and what they hold."""


class _Options(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def metric_name(quantity: str) -> str:
    """Return a quantity name usable in a metric key and a ``{metric}`` template (no ``+``)."""
    return quantity.replace("+", "_plus_")


# --- shared pieces -------------------------------------------------------------------------------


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


def motor_plant(spec: ExperimentSpec, p: Mapping[str, float], kind: str) -> MotorArm3 | MotorArm2:
    """Return the plant of a closed-loop run: Eq. (3) (``third_order``) or Eq. (12) (``design``).

    The third-order model's electrical pole -1 / mu needs RK4 steps of at most 2 mu
    (``MotorArm3``); a spec with too few ``substeps`` is rejected.
    """
    if kind == "design":
        return MotorArm2.from_params(p)
    plant = MotorArm3.from_params(p)
    need = math.ceil(p["Delta"] / (2.0 * plant.mu) * (1.0 - 1e-12))
    if spec.substeps < need:
        raise SpecError(
            f"{spec.id}: substeps = {spec.substeps} gives RK4 steps of "
            f"{1e3 * p['Delta'] / spec.substeps:.3g} ms, above 2 mu = {2e3 * plant.mu:.3g} ms; "
            f"the third-order model needs substeps >= {need}"
        )
    return plant


def self_tuner(
    kind: str, p: Mapping[str, float], reference: PulseReference, q0: Array, V_max: float
) -> SelfTuner:
    """Return the minimum-variance (``mv``, Eqs. 38-40) or pole-placement (``pp``) self-tuner.

    Both use feedback linearisation (Eq. 33) and RLS (Eq. 29) with the table's P0 and lam; C and
    A_m are double poles at omega_c and omega_m, A_o = q - p_o (``servo_cli.paper_b.params``).
    """
    common = {
        "reference": reference,
        "q0": q0,
        "P0": p["P0"],
        "V_max": V_max,
        "g": p["g"],
        "lam": p["lam"],
    }
    if kind == "mv":
        return MinimumVarianceSelfTuner(**common, C=double_pole(p["omega_c"], p["Delta"]))
    return PolePlacementSelfTuner(**common, Am=double_pole(p["omega_m"], p["Delta"]), p_o=p["p_o"])


@dataclass
class Stacked:
    """Several controllers side by side in one simulated batch.

    The first ``sizes[0]`` runs go to the first controller, the next ``sizes[1]`` to the second,
    and so on, so that one simulation (one pass of the integrator) serves all of them.
    """

    controllers: list[SelfTuner]
    sizes: list[int]

    def reset(self, n_runs: int) -> None:
        """Reset every controller for its share of the ``n_runs`` runs."""
        if n_runs != sum(self.sizes):
            raise ValueError(f"Stacked controller of {sum(self.sizes)} runs given {n_runs}")
        for controller, n in zip(self.controllers, self.sizes, strict=True):
            controller.reset(n)

    def __call__(self, t: float, y: Array) -> Array:
        """Return every controller's voltages for its runs, in order."""
        edges = np.cumsum([0, *self.sizes])
        return np.concatenate(
            [c(t, y[a:b]) for c, a, b in zip(self.controllers, edges[:-1], edges[1:], strict=True)]
        )


def generators(seeds: list[np.random.SeedSequence]) -> list[np.random.Generator]:
    """Return one generator per seed sequence (a fresh one each call: the same draws again)."""
    return [np.random.default_rng(s) for s in seeds]


def single_run(tr: Trajectory, i: int) -> Trajectory:
    """Return run ``i`` of a batch as a one-run trajectory (for ``trajectories.csv``)."""
    return Trajectory(
        t=tr.t, x=tr.x[i : i + 1], y=tr.y[i : i + 1], u_cmd=tr.u_cmd[i : i + 1], u=tr.u[i : i + 1]
    )


def commands(reference: PulseReference, t: Array, n_runs: int) -> Array:
    """Return u_c at the samples ``t`` for every run, shape (n_runs, K)."""
    return np.broadcast_to(np.stack([reference(tk) for tk in t], axis=-1), (n_runs, len(t)))


def kappa_of(q: Array) -> Array:
    """Return the gravity coefficient of Eq. (33), kappa = (c1 + c2) / (b1 + b2), of estimates q.

    By Eq. (26) it estimates gamma m l / beta: Va = Var - kappa g sin(theta).
    """
    return (q[..., 4] + q[..., 5]) / (q[..., 2] + q[..., 3])


# --- exp6: discrete models (Sec. 3) --------------------------------------------------------------


class DatasheetOptions(_Options):
    """Options of ``datasheet`` (exp6): the relative deviation the printed digits allow."""

    rel_tol: Annotated[float, Field(gt=0, lt=1)] = 0.02


def datasheet(spec: ExperimentSpec, options: DatasheetOptions, result: Result) -> None:
    """The Appendix of paper B checked against itself (``params.datasheet_consistency``).

    Adds the table ``datasheet`` (each entry recomputed from the others) and the metrics
    ``datasheet.n_inconsistent``, ``datasheet.consistent`` (1 if every check is within
    ``rel_tol``) and ``datasheet.<quantity>.rel_dev``.
    """
    checks = datasheet_consistency(parameters(spec))
    bad = inconsistent(checks, options.rel_tol)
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
    result.metrics |= {
        "datasheet.n_inconsistent": float(len(bad)),
        "datasheet.consistent": float(not bad),
    } | {f"datasheet.{_slug(c.quantity)}.rel_dev": c.rel_dev for c in checks}


def _slug(quantity: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", quantity).strip("_")


class DiscreteModelsOptions(_Options):
    """Options of ``discrete_models``.

    Attributes
    ----------
    Deltas : list of float
        Sampling periods to check [s], increasing.
    input_voltage : float
        Amplitude of the sinusoidal armature voltage of the one-step check [V].
    input_frequency : float
        Its frequency [Hz].
    duration : float
        Length of the one-step check [s].
    exact_tol : float
        Largest relative coefficient error that counts as exact (round-off; below Delta = 5 ms
        ``cont2discrete`` itself carries more than 1e-12 in the O(Delta^2) input coefficients).
    """

    Deltas: Annotated[list[PositiveFloat], Field(min_length=2)] = [
        0.005, 0.01, 0.02, 0.05, 0.1, 0.2,
    ]  # fmt: skip
    input_voltage: PositiveFloat = 3.0
    input_frequency: PositiveFloat = 1.0
    duration: PositiveFloat = 10.0
    exact_tol: PositiveFloat = 1e-12

    @model_validator(mode="after")
    def _increasing(self) -> DiscreteModelsOptions:
        if any(b <= a for a, b in zip(self.Deltas, self.Deltas[1:], strict=False)):
            raise ValueError("Deltas must increase")
        return self


def discrete_models(spec: ExperimentSpec, options: DiscreteModelsOptions, result: Result) -> None:
    """Check the four discrete models of Sec. 3 (paper B) against the exact ZOH discretisation.

    For each sampling period: the largest relative coefficient error of each model against
    ``scipy.signal.cont2discrete`` (``servo_cli.paper_b.discrete.exactness``; for Eq. 23 the
    larger of its state-space and its input-output form) and its one-step prediction error on the
    exact samples of Eq. (12) under a held sinusoidal voltage, u = beta Va (Eq. 15). Then the
    regression coefficients of Eq. (26) as printed and corrected against the ZOH model of
    Eq. (12) with u = beta Va + gamma m l g sin(theta) held (Eqs. 13, 15, 24).

    Adds table ``discrete_models`` and metrics ``discrete.MODEL.coef_err`` (largest over the
    periods), ``.exact`` (0/1), ``.rel_err`` / ``.rms_err`` (one-step error at the spec's Delta),
    ``.slope`` (approximate models: log-log slope of the relative one-step error against Delta),
    ``discrete.eq22_over_eq18`` (ratio of the one-step errors at the spec's Delta; ``_min``,
    ``_max`` over the periods), the claim metrics ``discrete.two_exact_two_approximate``,
    ``discrete.eq22_more_accurate`` (smaller one-step error at every period),
    ``discrete.eq22_coef_better``, ``discrete.eq18_depends_on_Delta`` (error growing with
    Delta), and ``eq26.*`` (``eq26_check``).
    """
    p = parameters(spec)
    d = design_coefficients(p)
    rows = []
    for Delta in [*options.Deltas, p["Delta"]]:
        coef = exactness(d.alpha, Delta)
        coef["eq23"] = max(coef["eq23"], coef.pop("eq23_state_space"))
        t = np.arange(round(options.duration / Delta)) * Delta
        u = d.beta * options.input_voltage * np.sin(2.0 * np.pi * options.input_frequency * t)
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
            slope = np.polyfit(np.log(options.Deltas), np.log(rel[name]), 1)[0]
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
    m["discrete.eq18_depends_on_Delta"] = float(np.all(np.diff(rel["eq18"]) > 0.0))
    m |= eq26_check(p)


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


class TimeScalesOptions(_Options):
    """Options of ``time_scales``.

    Attributes
    ----------
    amplitude : float
        Amplitude of both inputs [V].
    smooth_frequency : float
        Frequency of the sinusoidal input [Hz].
    switching_frequency : float
        Frequency of the square wave (sign of a sine) [Hz].
    duration : float
        Length of each response [s].
    steps_per_mu : int
        Integration steps per mu = La / Ra.
    excitation_ratio : float
        How many times larger the relative parasitic voltage must be under the switching input
        than under the smooth one for the claim "excites the unmodeled dynamics" (10: an order of
        magnitude).
    agreement : float
        Largest model difference in velocity, relative to the largest velocity, up to which the
        design model counts as agreeing with the third-order one (1 %).
    """

    amplitude: PositiveFloat = 3.0
    smooth_frequency: PositiveFloat = 2.0
    switching_frequency: PositiveFloat = 50.0
    duration: PositiveFloat = 0.04
    steps_per_mu: Annotated[int, Field(ge=2, le=1000)] = 10
    excitation_ratio: Annotated[float, Field(gt=1)] = 10.0
    agreement: Fraction = 0.01


def time_scales(spec: ExperimentSpec, options: TimeScalesOptions, result: Result) -> None:
    """Compare the third-order model (Eq. 3) with the design model (Eq. 12), Sec. 2 of paper B.

    Both are driven from rest at theta = 0 (gravity included) by a smooth sine and by a square
    wave of the same amplitude (``servo_cli.paper_b.timescales``); the parasitic voltage
    V_ud = Ra I - (Va - Kb omega) (Eqs. 6-8) is recorded. Adds table ``time_scales`` and metrics
    ``timescales.INPUT.{dtheta_max, domega_max, domega_rel, V_ud_max, V_ud_rms, V_ud_rel}``,
    ``timescales.V_ud_ratio``, ``timescales.domega_ratio`` (switching over smooth) and the claim
    metrics ``timescales.switching_excites`` (V_ud_ratio >= ``excitation_ratio``),
    ``timescales.smooth_agrees`` and ``timescales.switching_degrades`` (the velocity difference
    under the smooth / switching input within / beyond ``agreement``).
    """
    p = parameters(spec)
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
    m["timescales.V_ud_ratio"] = w["V_ud_rel"] / s["V_ud_rel"]
    m["timescales.domega_ratio"] = w["domega_rel"] / s["domega_rel"]
    m["timescales.switching_excites"] = float(
        m["timescales.V_ud_ratio"] >= options.excitation_ratio
    )
    m["timescales.smooth_agrees"] = float(s["domega_rel"] <= options.agreement)
    m["timescales.switching_degrades"] = float(w["domega_rel"] > options.agreement)


# --- exp7: RLS (Sec. 4, Fig. 4) ------------------------------------------------------------------


class RLSOptions(_Options):
    """Options of ``rls_convergence``.

    Attributes
    ----------
    controller : {"mv", "pp"}
        The self-tuner whose loop provides the data (the paper's Fig. 4: minimum variance).
    plant : {"third_order", "design"}
        Eq. (3) or Eq. (12) as the simulated motor.
    tol : float
        Relative band of "converged" (1 %).
    """

    controller: Literal["mv", "pp"] = "mv"
    plant: Literal["third_order", "design"] = "third_order"
    tol: Fraction = 0.01


def combination_history(q: Array, Delta: float) -> dict[str, Array]:
    """Return every quantity of the identifiability table along an estimate history (..., 6).

    The six parameters, the sums of ``COMBINATIONS``, kappa (Eq. 33) and the physics they hold:
    alpha = ln(-a2) / Delta, beta = (b1 + b2) / (n1 + n0), gamma m l = (c1 + c2) / (n1 + n0)
    with n1, n0 of Eq. (24) (``servo_cli.paper_b.rls.physical_from_regression``); NaN where
    -a2 <= 0.
    """
    out = {name: q @ np.asarray(w) for name, w in COMBINATIONS.items()}
    out["kappa"] = kappa_of(q)
    with np.errstate(invalid="ignore", divide="ignore"):
        alpha = np.log(-q[..., 1]) / Delta
        d = eq24(alpha, Delta)
        n = d.n1 + d.n0
    out["alpha"] = alpha
    out["beta"] = out["b1+b2"] / n
    out["gamma_ml"] = out["c1+c2"] / n
    return out


def rls_convergence(spec: ExperimentSpec, options: RLSOptions, result: Result) -> None:
    """Run the self-tuning loop with ideal and with the rig's sensors and study its RLS estimates.

    Two runs in one batch: ``ideal`` (true angle) and ``rig`` (the spec's encoder and angle
    noise), both tracking the pulse of Sec. 6 from the motor-only prior
    (``prior_without_arm``). The true parameters are Eq. (26) corrected (``parameters_of``).
    Per quantity of ``combination_history`` and run: the final relative error, the samples from
    which it stays within ``tol`` (``samples_to_within``; NaN: not at the end) and the relative
    standard error of least squares on the run's regressors with the equation-error spread of the
    true parameters (``identifiability``, for the six and their sums).

    Identifiable: "separately" if RLS brings the parameter itself within ``tol`` and keeps it
    there; "only as SUM" if not but its pair sum is; the six enter only through alpha, beta and
    gamma m l, so Ra, Ka, Kb, J, B, m and l are not identifiable from angle and voltage at all.

    Adds tables ``rls_estimates`` (history) and ``identifiability``, metrics
    ``rls.RUN.QUANTITY.{final_err, samples, rel_se}``, ``rls.RUN.separately`` (how many of the
    six), ``rls.RUN.all_six``, ``rls.RUN.kappa_within`` (0/1), ``rls.RUN.sigma``, ``rls.RUN.cond``,
    ``rls.true.QUANTITY`` and the trajectories ``ideal`` and ``rig``.
    """
    p = parameters(spec)
    plant = motor_plant(spec, p, options.plant)
    rig = build_rig(spec)
    rig = dataclasses.replace(
        rig,
        encoder_step=np.array([0.0, rig.encoder_step]),
        angle_noise_std=np.array([0.0, rig.angle_noise_std]),
        tach_noise_std=0.0,
    )
    reference = PulseReference(p["pulse_amplitude"], p["pulse_period"])
    ctrl = self_tuner(options.controller, p, reference, prior_without_arm(p), spec.rig.u_bound)
    rngs = generators(np.random.SeedSequence(spec.seed).spawn(2))
    tr = simulate(
        plant, ctrl, rig, np.zeros(plant.nx), p["Delta"], spec.t_final, rngs, spec.substeps
    )
    q_true = parameters_of(p)
    truth = combination_history(q_true, p["Delta"])
    hist = ctrl.estimates
    runs = ("ideal", "rig")
    m = result.metrics
    for name, value in truth.items():
        m[f"rls.true.{metric_name(name)}"] = float(value)
    rows = {name: {"quantity": name, "unit": UNITS[name], "true": float(v)}
            for name, v in truth.items()}  # fmt: skip
    frames = []
    for i, run in enumerate(runs):
        result.trajectories[run] = single_run(tr, i)
        est = combination_history(hist[i], p["Delta"])
        y, V = tr.y[i, :, 0], tr.u[i]
        phi = regressor(y[1:-1], y[:-2], V[1:-1], V[:-2], p["g"])
        sigma = float(np.std(y[2:] - phi @ q_true))
        se = identifiability(phi, q_true, sigma)
        m[f"rls.{run}.sigma"] = sigma
        m[f"rls.{run}.cond"] = se["cond"]
        for name, series in est.items():
            final_err = float(series[-1] / truth[name] - 1.0)
            n = float(samples_to_within(series[:, None], np.array([truth[name]]), options.tol)[0])
            key = f"rls.{run}.{metric_name(name)}"
            m[f"{key}.final_err"] = final_err
            m[f"{key}.samples"] = n
            m[f"{key}.rel_se"] = se.get(name, math.nan)
            rows[name] |= {
                f"estimate, {run}": float(series[-1]),
                f"rel. error, {run} [-]": final_err,
                f"samples to {100 * options.tol:g} %, {run}": n,
                f"rel. std. error, {run} [-]": se.get(name, math.nan),
            }
        for name in rows:
            rows[name][f"identified, {run}"] = _verdict(name, m, run)
        separately = [rows[name][f"identified, {run}"] == "separately" for name in NAMES]
        m[f"rls.{run}.separately"] = float(sum(separately))
        m[f"rls.{run}.all_six"] = float(all(separately))
        m[f"rls.{run}.kappa_within"] = float(math.isfinite(m[f"rls.{run}.kappa.samples"]))
        frames.append(
            pd.DataFrame(
                {"run": run, "t [s]": tr.t}
                | {f"{q} [{UNITS[q]}]": hist[i, :, j] for j, q in enumerate(NAMES)}
                | {f"kappa [{UNITS['kappa']}]": est["kappa"]}
            )
        )
    result.tables["rls_estimates"] = pd.concat(frames, ignore_index=True)
    result.tables["identifiability"] = pd.DataFrame(list(rows.values()))


_PAIR = {"a1": "a1+a2", "a2": "a1+a2", "b1": "b1+b2", "b2": "b1+b2", "c1": "c1+c2", "c2": "c1+c2"}


def _verdict(name: str, m: Mapping[str, float], run: str) -> str:
    """Return whether RLS identified a quantity in one run (``rls_convergence``).

    For the six parameters "separately", "only as SUM" (its pair sum is identified) or "no";
    for the other quantities "yes" or "no".
    """
    if math.isfinite(m[f"rls.{run}.{metric_name(name)}.samples"]):
        return "separately" if name in _PAIR else "yes"
    if name not in _PAIR:
        return "no"
    pair = _PAIR[name]
    return f"only as {pair}" if math.isfinite(m[f"rls.{run}.{metric_name(pair)}.samples"]) else "no"


# --- exp8: the minimum-variance self-tuner (Secs. 5-6, Fig. 2) -----------------------------------


class SelfTuningOptions(_Options):
    """Options of ``self_tuning``.

    Attributes
    ----------
    controller : {"mv", "pp"}
        Minimum variance (the paper's, Fig. 2) or pole placement (Fig. 3).
    plant : {"third_order", "design"}
        Eq. (3) or Eq. (12) as the simulated motor.
    t_from : float, optional
        End of the first transient [s]; one pulse period by default.
    band : float
        Settling band, a fraction of the step.
    transient_overshoot : float
        Overshoot of the first step above which it counts as a transient [%].
    variants : bool
        Also run from two priors that each know one part of the plant (``variant_priors``), to
        find what causes the initial transient (Sec. 6).
    """

    controller: Literal["mv", "pp"] = "mv"
    plant: Literal["third_order", "design"] = "third_order"
    t_from: Annotated[float, Field(ge=0)] | None = None
    band: Fraction = 0.02
    transient_overshoot: PositiveFloat = 1.0
    variants: bool = True


def variant_priors(p: Mapping[str, float]) -> dict[str, Array]:
    """Return the two diagnostic initial estimates of ``self_tuning``.

    ``gravity_known``: the motor-only prior (``prior_without_arm``) with c_i = (gamma m l / beta)
    b_i (Eq. 26 gives c_i / b_i = gamma m l / beta), so that the feedback linearisation of
    Eq. (33) starts exact and only the linear part (J without the arm) has to be learnt.
    ``linear_known``: the true a's and b's of Eq. (26) with c1 = c2 = 0, so that only the
    nonlinear part has to be learnt.
    """
    d = design_coefficients(p)
    gravity = prior_without_arm(p)
    gravity[4:6] = d.gamma * p["m"] * p["l"] / d.beta * gravity[2:4]
    linear = parameters_of(p)
    linear[4:6] = 0.0
    return {"gravity_known": gravity, "linear_known": linear}


def tracking_metrics(
    t: Array,
    theta: Array,
    u_c: Array,
    Va: Array,
    V_max: float,
    t_from: float,
    band: float,
    theta0: float,
) -> dict[str, float]:
    """Return ``pulse_metrics`` after ``t_from`` and ``first.*`` of the first step from theta0."""
    out = pulse_metrics(t, theta, u_c, Va, V_max, t_from, band)
    first = np.flatnonzero(np.diff(u_c) != 0.0)
    end = first[0] + 1 if first.size else len(t)
    head = pulse_metrics(t[:end], theta[:end], u_c[:end], Va[:end], V_max, 0.0, band, theta0)
    for key in ("settling", "rise", "overshoot"):
        out[f"first.{key}"] = head[f"{key}_max"]
    return out


def self_tuning(spec: ExperimentSpec, options: SelfTuningOptions, result: Result) -> None:
    """Track the +-90 degree pulse with a self-tuner and feedback linearisation (Secs. 5-6).

    The arm starts at rest hanging down (theta = 0) in the vertical plane; the self-tuner starts
    from the motor-only prior (``prior_without_arm``); with ``variants`` two more runs start from
    ``variant_priors``. Numbers on the true angle (``tracking_metrics``): settling, rise and
    overshoot of the steps after ``t_from``, RMS error after ``t_from``, steady-state RMS error,
    share of saturated samples; settling, rise and overshoot of the first step; the error of
    kappa (Eq. 33).

    The claims of Sec. 6: "the output of the system follows the command signal after an initial
    transient process" (``claims.follows``: every step after ``t_from`` settles;
    ``claims.initial_transient``: the first step overshoots by more than
    ``transient_overshoot``, no later one does) and "this transient state occurs on the time
    that the nonlinear part of the system dynamics have not been compensated yet"
    (``claims.transient_is_gravity``: the transient is there when only the gravity coefficient is
    unknown, ``linear_known``, and gone when it is known from the start, ``gravity_known``).

    Adds metrics ``RUN.*``, ``RUN.kappa_err`` (final), ``RUN.kappa_err_first`` /
    ``RUN.kappa_err_late`` (RMS relative error over the first level / after ``t_from``), the
    claim metrics, the runs' trajectories and the table ``tracking`` (their commands and kappa).
    """
    p = parameters(spec)
    plant = motor_plant(spec, p, options.plant)
    t_from = p["pulse_period"] if options.t_from is None else options.t_from
    c = options.controller
    priors = {c: prior_without_arm(p)}
    if options.variants:
        priors |= {f"{c}_{key}": q0 for key, q0 in variant_priors(p).items()}
    names = list(priors)
    reference = PulseReference(p["pulse_amplitude"], p["pulse_period"])
    ctrl = self_tuner(c, p, reference, np.stack(list(priors.values())), spec.rig.u_bound)
    rig = dataclasses.replace(build_rig(spec), tach_noise_std=0.0)
    rngs = generators(np.random.SeedSequence(spec.seed).spawn(len(names)))
    tr = simulate(
        plant, ctrl, rig, np.zeros(plant.nx), p["Delta"], spec.t_final, rngs, spec.substeps
    )
    u_c = commands(reference, tr.t, len(names))
    d = design_coefficients(p)
    kappa_true = d.gamma * p["m"] * p["l"] / d.beta
    first_level = tr.t < p["pulse_period"] / 2.0 - 1e-9
    late = tr.t >= t_from - 1e-9
    m = result.metrics
    frames = []
    for i, name in enumerate(names):
        result.trajectories[name] = single_run(tr, i)
        numbers = tracking_metrics(
            tr.t, tr.x[i, :, 0], u_c[i], tr.u[i], spec.rig.u_bound, t_from, options.band, 0.0
        )
        kappa = kappa_of(ctrl.estimates[i])
        kappa_err = kappa / kappa_true - 1.0
        numbers |= {
            "kappa_err": float(kappa_err[-1]),
            "kappa_err_first": float(np.sqrt(np.mean(kappa_err[first_level] ** 2))),
            "kappa_err_late": float(np.sqrt(np.mean(kappa_err[late] ** 2))),
        }
        m |= {f"{name}.{key}": value for key, value in numbers.items()}
        frames.append(
            pd.DataFrame(
                {
                    "run": name,
                    "t [s]": tr.t,
                    "u_c [rad]": u_c[i],
                    f"kappa [{UNITS['kappa']}]": kappa,
                }
            )
        )
    result.tables["tracking"] = pd.concat(frames, ignore_index=True)
    limit = options.transient_overshoot
    m["claims.follows"] = float(m[f"{c}.unsettled"] == 0.0)
    m["claims.initial_transient"] = float(
        m[f"{c}.first.overshoot"] > limit >= m[f"{c}.overshoot_max"]
    )
    if options.variants:
        m["claims.transient_is_gravity"] = float(
            m[f"{c}_linear_known.first.overshoot"]
            > limit
            >= m[f"{c}_gravity_known.first.overshoot"]
        )


# --- exp9: minimum variance against pole placement (Sec. 7, Fig. 3) ------------------------------


class ComparisonOptions(_Options):
    """Options of ``self_tuner_comparison``.

    Attributes
    ----------
    plant : {"third_order", "design"}
        Eq. (3) or Eq. (12) as the simulated motor.
    n_seeds : int
        Seeds per disturbance kind (paired: both self-tuners see the same noise and load).
    load_torque : float
        Amplitude of the load-torque disturbance [N m]: levels uniform in +-load_torque.
    load_interval : float
        Time between load changes [s]; the changes fall half a sample off the sampling grid.
    fast_period : float
        Period of the faster pulse of the high-frequency claim [s].
    t_from : float, optional
        End of the first transient [s]; one pulse period by default.
    band : float
        Settling band, a fraction of the step.
    z : float
        A claim "MV better than PP" needs the mean paired difference MV - PP of its measure to be
        negative by more than ``z`` standard errors (not chance) ...
    min_effect : float
        ... and by at least ``min_effect`` of PP's mean (an advantage worth claiming: 5 %).
    """

    plant: Literal["third_order", "design"] = "third_order"
    n_seeds: Annotated[int, Field(ge=2, le=200)] = 20
    load_torque: PositiveFloat = 3e-3
    load_interval: PositiveFloat = 0.5
    fast_period: PositiveFloat = 1.5
    t_from: Annotated[float, Field(ge=0)] | None = None
    band: Fraction = 0.02
    z: PositiveFloat = 2.0
    min_effect: Annotated[float, Field(ge=0, lt=1)] = 0.05


@dataclass(frozen=True)
class Claim:
    """One testable reading of a claim of Sec. 7, paper B: MV beats PP on ``measure``.

    Attributes
    ----------
    statement : str
        The paper's words.
    measure : str
        The per-run number deciding it (``pulse_metrics`` or ``dev_rms``); lower is better.
    unit : str
        Its unit.
    pulse : str
        ``nominal`` (the pulse of Sec. 6) or ``fast`` (``fast_period``).
    """

    statement: str
    measure: str
    unit: str
    pulse: str


CLAIMS = {
    "less_sensitive_dev": Claim("less sensitive to environmental noises", "dev_rms", "rad",
                                "nominal"),
    "less_sensitive_steady": Claim("less sensitive to environmental noises", "steady_rms", "rad",
                                   "nominal"),
    "more_rapid": Claim("its response was more rapid", "rise_mean", "s", "nominal"),
    "high_frequency": Claim("could be used in tracking problems with high frequency command "
                            "signals", "rms_error", "rad", "fast"),
}  # fmt: skip
"""The claims of Sec. 7 and how each is measured.

Sensitivity twice: ``dev_rms``, the RMS difference between the disturbed run and the same
self-tuner's undisturbed run after the first transient (how far the disturbance moves the
response), and ``steady_rms``, the RMS error over the second half of each level (what is left
at rest). Rapidity: the mean 90 % rise time. High-frequency commands: the RMS tracking error at
the faster pulse.
"""

CONDITIONS = ("noise", "load")
"""The two kinds of environmental noise: sensor noise on the angle, load-torque disturbance."""


def slots(n_seeds: int) -> list[tuple[str, str, int]]:
    """Return (condition, pulse, seed index) of each run of one self-tuner in the batch.

    Clean runs (encoder only) first, one per pulse, then ``n_seeds`` per condition and pulse.
    """
    out = [("clean", "nominal", 0), ("clean", "fast", 0)]
    for pulse in ("nominal", "fast"):
        out += [(cond, pulse, s) for cond in CONDITIONS for s in range(n_seeds)]
    return out


def self_tuner_comparison(spec: ExperimentSpec, options: ComparisonOptions, result: Result) -> None:
    """Test the claims of Sec. 7 of paper B: minimum variance (MV) against pole placement (PP).

    Both self-tuners (``self_tuner``) track the +-90 degree pulse and a faster one from the
    motor-only prior on the same plant, all in one batch (``Stacked``): a clean run (encoder
    only), ``n_seeds`` runs with angle noise of the spec's ``rig.angle_noise`` and ``n_seeds``
    runs with a piecewise-constant load torque (``random_load_torque``). MV and PP get the same
    noise and load draws (a paired comparison). Per claim (``CLAIMS``) and condition: the mean of
    its measure for MV and PP, the mean paired difference MV - PP with its standard error, the
    number of seeds in which MV is better, and whether the claim holds (MV better by more than
    ``z`` standard errors and by at least ``min_effect``). Also the claim of Sec. 6 that MV "is
    also able to maintain the system performance in more noisy environments": every step
    settles under sensor noise in every seed.

    Adds tables ``claims`` and ``per_seed``, metrics ``CLAIM.CONDITION.{mv, pp, diff, se, t,
    effect, wins, holds}``, ``maintains.noise.*``, ``clean.{mv, pp}.{nominal, fast}.*``, and the
    trajectories of the clean runs and of the first seed of each condition (``_examples``).
    """
    p = parameters(spec)
    sigma = spec.rig.angle_noise
    if sigma <= 0.0:
        raise SpecError(f"{spec.id}: rig.angle_noise must be > 0 (the sensor-noise condition)")
    plant = motor_plant(spec, p, options.plant)
    t_from = p["pulse_period"] if options.t_from is None else options.t_from
    layout = slots(options.n_seeds)
    n = len(layout)
    periods = np.array([p["pulse_period"] if pulse == "nominal" else options.fast_period
                        for _, pulse, _ in layout])  # fmt: skip
    reference = PulseReference(p["pulse_amplitude"], periods)
    noise_seq, load_seq = np.random.SeedSequence(spec.seed).spawn(2)
    noise_seeds = noise_seq.spawn(options.n_seeds)
    t_switch = np.arange(options.load_interval, spec.t_final, options.load_interval)
    t_switch += 0.5 * p["Delta"]
    load = random_load_torque(
        generators(load_seq.spawn(options.n_seeds)), t_switch, options.load_torque
    )
    levels = np.stack([load[s] * (cond == "load") for cond, _, s in layout])
    noise = np.array([sigma * (cond == "noise") for cond, _, _ in layout])
    # seed s draws the same normals in every condition; only the noise runs scale them by sigma
    rngs = generators([noise_seeds[s] for _, _, s in layout] * 2)
    rig = dataclasses.replace(
        build_rig(spec), tach_noise_std=0.0, angle_noise_std=np.tile(noise, 2)
    )
    q0 = prior_without_arm(p)
    ctrls = [self_tuner(kind, p, reference, q0, spec.rig.u_bound) for kind in ("mv", "pp")]
    loaded = LoadTorque(plant, t_switch, np.vstack((levels, levels)))
    tr = simulate(
        loaded, Stacked(ctrls, [n, n]), rig, np.zeros(loaded.nx), p["Delta"], spec.t_final,
        rngs, spec.substeps,
    )  # fmt: skip
    u_c = commands(reference, tr.t, n)
    late = tr.t >= t_from - 1e-9
    rows = []
    for j, kind in enumerate(("mv", "pp")):
        clean = {pulse: j * n + i for i, (cond, pulse, _) in enumerate(layout) if cond == "clean"}
        for i, (cond, pulse, s) in enumerate(layout):
            k = j * n + i
            numbers = pulse_metrics(
                tr.t, tr.x[k, :, 0], u_c[i], tr.u[k], spec.rig.u_bound, t_from, options.band
            )
            dev = tr.x[k, late, 0] - tr.x[clean[pulse], late, 0]
            numbers["dev_rms"] = float(np.sqrt(np.mean(dev**2)))
            rows.append({"controller": kind, "condition": cond, "pulse": pulse, "seed": s})
            rows[-1] |= numbers
    per_seed = pd.DataFrame(rows)
    result.tables["per_seed"] = per_seed
    result.tables["claims"] = paired_claims(per_seed, options, result.metrics)
    _examples(tr, layout, u_c, result)


def paired_claims(
    per_seed: pd.DataFrame, options: ComparisonOptions, m: dict[str, float]
) -> pd.DataFrame:
    """Return the table of ``CLAIMS`` per condition and add their metrics to ``m``.

    For each claim and condition the paired differences d_s = MV_s - PP_s over the seeds give
    the mean, the standard error std(d) / sqrt(n), t = mean / SE and the effect -mean / mean(PP)
    (how much better MV is); the claim holds if t <= -z and effect >= min_effect. Also adds
    ``maintains.noise.*`` (Sec. 6) and ``clean.{mv, pp}.{nominal, fast}.*``.
    """
    rows = []
    for name, claim in CLAIMS.items():
        for cond in CONDITIONS:
            sel = per_seed[(per_seed["condition"] == cond) & (per_seed["pulse"] == claim.pulse)]
            mv, pp = (
                sel[sel["controller"] == kind].sort_values("seed")[claim.measure].to_numpy()
                for kind in ("mv", "pp")
            )
            diff = mv - pp
            mean = float(np.mean(diff))
            se = float(np.std(diff, ddof=1) / math.sqrt(len(diff)))
            t = mean / se if se > 0.0 else math.nan
            stats = {
                "mv": float(np.mean(mv)),
                "pp": float(np.mean(pp)),
                "diff": mean,
                "se": se,
                "t": t,
                "effect": -mean / float(np.mean(pp)),
                "wins": float(np.sum(diff < 0.0)),
            }
            stats["holds"] = float(t <= -options.z and stats["effect"] >= options.min_effect)
            m |= {f"{name}.{cond}.{key}": value for key, value in stats.items()}
            rows.append(
                {
                    "claim": name,
                    "statement": claim.statement,
                    "condition": cond,
                    "pulse": claim.pulse,
                    "measure": f"{claim.measure} [{claim.unit}]",
                    "MV mean": stats["mv"],
                    "PP mean": stats["pp"],
                    "MV - PP": mean,
                    "SE": se,
                    "t": t,
                    "MV better by": stats["effect"],
                    "MV better in": f"{int(stats['wins'])}/{len(diff)}",
                    "verdict": "holds" if stats["holds"] else "does not hold",
                }
            )
    noisy = per_seed[(per_seed["condition"] == "noise") & (per_seed["pulse"] == "nominal")]
    for kind in ("mv", "pp"):
        sel = noisy[noisy["controller"] == kind]
        m[f"maintains.noise.{kind}_unsettled"] = float(sel["unsettled"].sum())
        m[f"maintains.noise.{kind}_settling"] = float(sel["settling_mean"].mean())
        m[f"maintains.noise.{kind}_steady_rms"] = float(sel["steady_rms"].mean())
    m["maintains.noise.holds"] = float(m["maintains.noise.mv_unsettled"] == 0.0)
    clean = per_seed[per_seed["condition"] == "clean"]
    for row in clean.to_dict("records"):
        for key in ("settling_mean", "rise_mean", "overshoot_max", "rms_error", "steady_rms",
                    "saturated"):  # fmt: skip
            m[f"clean.{row['controller']}.{row['pulse']}.{key}"] = float(row[key])
    return pd.DataFrame(rows)


def _examples(
    tr: Trajectory, layout: list[tuple[str, str, int]], u_c: Array, result: Result
) -> None:
    """Add the clean runs and the first seed of each condition as trajectories.

    The tables ``tracking`` (clean runs) and ``disturbed`` name them and hold their commands.
    """
    n = len(layout)
    frames: dict[str, list[pd.DataFrame]] = {"tracking": [], "disturbed": []}
    for j, kind in enumerate(("mv", "pp")):
        for i, (cond, pulse, s) in enumerate(layout):
            if pulse != "nominal" or s != 0:
                continue
            name = f"{kind}_{cond}"
            k = j * n + i
            result.trajectories[name] = single_run(tr, k)
            frame = pd.DataFrame({"run": name, "t [s]": tr.t, "u_c [rad]": u_c[i]})
            frames["tracking" if cond == "clean" else "disturbed"].append(frame)
    for key, value in frames.items():
        result.tables[key] = pd.concat(value, ignore_index=True)
