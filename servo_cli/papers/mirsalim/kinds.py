"""Paper B's kinds as a spec writes them: the option models of its controller and analyses.

Light on purpose (pydantic only): validating a spec imports this module and nothing numeric.
The registry (``servo_cli.papers.mirsalim.PAPER``) ties each kind to its functions.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, Field, model_validator

from servo_cli.kinds.options import KindOptions

PositiveFloat = Annotated[float, Field(gt=0)]
Fraction = Annotated[float, Field(gt=0, lt=1)]
Parameter = Literal["a1", "a2", "b1", "b2", "c1", "c2"]
"""A parameter of Eq. (28b), as ``rls.NAMES`` orders them."""

TRACKING_UNITS = {
    "settling_mean": "s", "settling_max": "s", "rise_mean": "s", "rise_max": "s",
    "overshoot_mean": "%", "overshoot_max": "%", "unsettled": "-", "rms_error": "rad",
    "steady_rms": "rad", "saturated": "-", "first.settling": "s", "first.rise": "s",
    "first.overshoot": "%", "gain_final": "rad per control unit", "kappa_err": "-",
    "kappa_err_first": "-", "kappa_err_late": "-", "steps": "-", "gain_ratio": "-",
    "B_at_1_final": "-", "kappa_final": "control unit s^2/m",
}  # fmt: skip
"""Units of a self-tuner run's per-run metrics (``tracking.tracking_metrics``)."""

SETTINGS: dict[str, float | None] = {"t_from": None, "band": 0.02, "rise_fraction": 0.9}
"""``[metrics]`` of a pulse-tracking run: the end of the first transient [s] (one pulse period
by default), the settling band and the share of the step that ends the rise time (fractions of
the step; ``metrics.pulse_metrics``)."""


class _Model(KindOptions):
    """Every options model of this paper (frozen, no unknown keys, no NaN: ``KindOptions``)."""


class SelfTunerSpec(_Model):
    """The self-tuners of Secs. 5-7 with feedback linearisation (Eq. 33) and RLS (Eq. 29).

    Attributes
    ----------
    law : {"mv", "pp"}
        Minimum variance (Eqs. 38-40, the paper's) or pole placement (the comparison of Sec. 6).
    prior : {"motor_only", "gravity_known", "linear_known"} or list of 6 floats
        The initial estimate q0 of Eq. (25): the motor without the arm (chosen, the paper gives
        none), the two diagnostic priors of exp8 (``tracking.variant_priors``), or explicit
        [a1, a2, b1, b2, c1, c2].
    period, amplitude : float, optional
        The pulse reference of Sec. 6 [s, rad]; the parameter table's by default.
    omega_c, omega_m : float, optional
        The design poles [rad/s]: C(q) of Eq. (34) (MV) and A_m(q) (PP) as double poles at
        exp(-omega Delta); the parameter table's by default (a design choice of the run, so a
        spec of another paper can set it).
    estimate : list of {"a1", "a2", "b1", "b2", "c1", "c2"}
        The parameters of Eq. (28b) RLS estimates; the others stay at the prior (all six by
        default, the paper's; none: a fixed design from the prior).
    """

    kind: Literal["self_tuner"]
    law: Literal["mv", "pp"] = "mv"
    prior: (
        Literal["motor_only", "gravity_known", "linear_known"]
        | tuple[float, float, float, float, float, float]
    ) = "motor_only"
    period: PositiveFloat | None = None
    amplitude: PositiveFloat | None = None
    omega_c: PositiveFloat | None = None
    omega_m: PositiveFloat | None = None
    estimate: tuple[Parameter, ...] = ("a1", "a2", "b1", "b2", "c1", "c2")

    @model_validator(mode="after")
    def _once_each(self) -> SelfTunerSpec:
        if len(set(self.estimate)) != len(self.estimate):
            raise ValueError(f"estimate names a parameter twice: {list(self.estimate)}")
        return self


def tracking_metric_names(controller: BaseModel) -> tuple[str, ...]:
    """Return the per-run metrics of a self-tuner run (``tracking.tracking_metrics``)."""
    return tuple(TRACKING_UNITS)


class DatasheetOptions(_Model):
    """Options of ``datasheet`` (exp6): the relative deviation the printed digits allow."""

    kind: Literal["datasheet"]
    rel_tol: Annotated[float, Field(gt=0, lt=1)] = 0.02


class DiscreteModelsOptions(_Model):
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

    kind: Literal["discrete_models"]
    Deltas: Annotated[list[PositiveFloat], Field(min_length=2)] = Field(
        default_factory=lambda: [0.005, 0.01, 0.02, 0.05, 0.1, 0.2]
    )
    input_voltage: PositiveFloat = 3.0
    input_frequency: PositiveFloat = 1.0
    duration: PositiveFloat = 10.0
    exact_tol: PositiveFloat = 1e-12

    @model_validator(mode="after")
    def _increasing(self) -> DiscreteModelsOptions:
        if any(b <= a for a, b in zip(self.Deltas, self.Deltas[1:], strict=False)):
            raise ValueError("Deltas must increase")
        return self


class TimeScalesOptions(_Model):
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

    kind: Literal["time_scales"]
    amplitude: PositiveFloat = 3.0
    smooth_frequency: PositiveFloat = 2.0
    switching_frequency: PositiveFloat = 50.0
    duration: PositiveFloat = 0.04
    steps_per_mu: Annotated[int, Field(ge=2, le=1000)] = 10
    excitation_ratio: Annotated[float, Field(gt=1)] = 10.0
    agreement: Fraction = 0.01


class RLSOptions(_Model):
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

    kind: Literal["rls_convergence"]
    controller: Literal["mv", "pp"] = "mv"
    plant: Literal["third_order", "design"] = "third_order"
    tol: Fraction = 0.01


class TrackingClaimsOptions(_Model):
    """Options of ``tracking_claims`` (exp8, Sec. 6): the runs and the transient's threshold.

    Attributes
    ----------
    name : str
        Prefix of the metrics (``NAME.follows``, ...; two analyses of one spec need two names).
    run : str
        The paper's run (the motor-only prior).
    gravity_known, linear_known : str, optional
        The diagnostic runs whose priors each know one part of the plant (without them no
        ``claims.transient_is_gravity``).
    transient_overshoot : float
        Overshoot of the first step above which it counts as a transient [%].
    compare : list of str
        Further runs whose command and kappa go into the table (and its figure).
    """

    kind: Literal["tracking_claims"]
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")] = "claims"
    run: str = "mv"
    gravity_known: str | None = None
    linear_known: str | None = None
    transient_overshoot: PositiveFloat = 1.0
    compare: list[str] = Field(default_factory=list)

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        named = [r for r in (self.run, self.gravity_known, self.linear_known) if r is not None]
        return [*named, *self.compare]


class FinalDesignOptions(_Model):
    """Options of ``final_design`` (exp10): a run's final estimate at rest and frozen in the loop.

    Attributes
    ----------
    name : str
        Prefix of the metrics (``NAME.DESIGN.*``), of the table ``NAME_design`` and of the
        frozen runs' trajectories ``NAME_DESIGN``.
    run : str
        The minimum-variance self-tuner run whose final estimate is taken apart.
    substitute : dict of str to list of {"a1", "a2", "b1", "b2", "c1", "c2"}
        Further designs by name: the final estimate with these parameters of Eq. (28b) replaced
        by the run's prior (``estimated``, the final estimate itself, is always there).
    """

    kind: Literal["final_design"]
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")] = "final"
    run: str
    substitute: dict[
        Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")],
        Annotated[tuple[Parameter, ...], Field(min_length=1)],
    ] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _not_estimated(self) -> FinalDesignOptions:
        if "estimated" in self.substitute:
            raise ValueError("substitute: 'estimated' names the final estimate itself")
        return self

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [self.run]


class PairedClaimsOptions(_Model):
    """Options of ``paired_claims`` (exp9, Sec. 7): MV against PP, paired over replicates.

    The runs are named ``LAW_CONDITION`` and ``LAW_CONDITION_fast`` for LAW in (mv, pp) and
    CONDITION in (clean, noise, load); the ``_fast`` runs track the faster pulse. MV and PP runs
    of a condition share their noise and load draws (``stream``).

    Attributes
    ----------
    z : float
        Standard errors by which MV must be better for a claim to hold.
    min_effect : float
        The least relative advantage for a claim to hold.
    """

    kind: Literal["paired_claims"]
    z: PositiveFloat = 2.0
    min_effect: Annotated[float, Field(ge=0, lt=1)] = 0.05

    def runs_named(self) -> list[str]:
        """Return the runs this analysis reads."""
        return [f"{law}_{cond}{pulse}" for law in ("mv", "pp")
                for cond in ("clean", "noise", "load") for pulse in ("", "_fast")]  # fmt: skip


# --- the metric names of the analyses (light: checked when a spec loads) -------------------------


def datasheet_metrics(a: DatasheetOptions) -> tuple[str, ...]:
    """``datasheet.*``."""
    return ("datasheet.*",)


def discrete_models_metrics(a: DiscreteModelsOptions) -> tuple[str, ...]:
    """``discrete.*`` and ``eq26.*``."""
    return ("discrete.*", "eq26.*")


def time_scales_metrics(a: TimeScalesOptions) -> tuple[str, ...]:
    """``timescales.*``."""
    return ("timescales.*",)


def rls_metrics(a: RLSOptions) -> tuple[str, ...]:
    """``rls.*``."""
    return ("rls.*",)


def tracking_claims_metrics(a: TrackingClaimsOptions) -> tuple[str, ...]:
    """``NAME.follows``, ``NAME.initial_transient``, ``NAME.encoder_step`` (and
    ``NAME.transient_is_gravity``)."""
    gravity = (f"{a.name}.transient_is_gravity",) if a.gravity_known and a.linear_known else ()
    return (f"{a.name}.follows", f"{a.name}.initial_transient", f"{a.name}.encoder_step",
            *gravity)  # fmt: skip


def final_design_metrics(a: FinalDesignOptions) -> tuple[str, ...]:
    """``NAME.C_at_1`` and ``NAME.DESIGN.*`` for ``estimated`` and each substitution."""
    return (f"{a.name}.C_at_1", *(f"{a.name}.{d}.*" for d in ("estimated", *a.substitute)))


def paired_claims_metrics(a: PairedClaimsOptions) -> tuple[str, ...]:
    """``CLAIM.CONDITION.*``, ``maintains.noise.*``, ``clean.LAW.PULSE.*``."""
    claims = ("less_sensitive_dev", "less_sensitive_steady", "more_rapid", "high_frequency")
    return (*(f"{c}.{cond}.*" for c in claims for cond in ("noise", "load")),
            "maintains.noise.*", "clean.*", "claims.*")  # fmt: skip
