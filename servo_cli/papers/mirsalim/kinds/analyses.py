"""Paper B's analysis kinds, by section: the datasheet and the models (Secs. 2-3, exp6), RLS
(Sec. 4, exp7), the claims of Sec. 6 (exp8), the final design (exp10), MV against PP (Sec. 7,
exp9)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, model_validator

from servo_cli.kinds.kind import AnalysisKind
from servo_cli.kinds.options import KindOptions, PositiveFloat
from servo_cli.papers.mirsalim.kinds.fields import Fraction, Parameter

if TYPE_CHECKING:
    from servo_cli.kinds.context import AnalysisContext, Output


class DatasheetOptions(KindOptions):
    """Options of ``datasheet`` (exp6): the relative deviation the printed digits allow."""

    kind: Literal["datasheet"]
    rel_tol: Annotated[float, Field(gt=0, lt=1)] = 0.02


class DiscreteModelsOptions(KindOptions):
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


class TimeScalesOptions(KindOptions):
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


class RLSOptions(KindOptions):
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


class TrackingClaimsOptions(KindOptions):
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


class FinalDesignOptions(KindOptions):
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


class PairedClaimsOptions(KindOptions):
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
        return [
            f"{law}_{cond}{pulse}"
            for law in ("mv", "pp")
            for cond in ("clean", "noise", "load")
            for pulse in ("", "_fast")
        ]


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
    return (f"{a.name}.follows", f"{a.name}.initial_transient", f"{a.name}.encoder_step", *gravity)


def final_design_metrics(a: FinalDesignOptions) -> tuple[str, ...]:
    """``NAME.C_at_1`` and ``NAME.DESIGN.*`` for ``estimated`` and each substitution."""
    return (f"{a.name}.C_at_1", *(f"{a.name}.{d}.*" for d in ("estimated", *a.substitute)))


def paired_claims_metrics(a: PairedClaimsOptions) -> tuple[str, ...]:
    """``CLAIM.CONDITION.*``, ``maintains.noise.*``, ``clean.LAW.PULSE.*``."""
    claims = ("less_sensitive_dev", "less_sensitive_steady", "more_rapid", "high_frequency")
    return (
        *(f"{c}.{cond}.*" for c in claims for cond in ("noise", "load")),
        "maintains.noise.*",
        "clean.*",
        "claims.*",
    )


def _datasheet(options: DatasheetOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.mirsalim.analyses.model_checks import datasheet

    return datasheet(options, ctx)


def _discrete_models(options: DiscreteModelsOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.mirsalim.analyses.model_checks import discrete_models

    return discrete_models(options, ctx)


def _time_scales(options: TimeScalesOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.mirsalim.analyses.model_checks import time_scales

    return time_scales(options, ctx)


def _rls_convergence(options: RLSOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.mirsalim.analyses.rls_estimates import rls_convergence

    return rls_convergence(options, ctx)


def _tracking_claims(options: TrackingClaimsOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.mirsalim.analyses.tracking import tracking_claims

    return tracking_claims(options, ctx)


def _final_design(options: FinalDesignOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.mirsalim.analyses.final_design import final_design

    return final_design(options, ctx)


def _paired_claims(options: PairedClaimsOptions, ctx: AnalysisContext) -> Output:
    from servo_cli.papers.mirsalim.analyses.claims import paired_claims

    return paired_claims(options, ctx)


DATASHEET = AnalysisKind(
    options=DatasheetOptions, analyse=_datasheet, metric_names=datasheet_metrics
)
DISCRETE_MODELS = AnalysisKind(
    options=DiscreteModelsOptions, analyse=_discrete_models, metric_names=discrete_models_metrics
)
TIME_SCALES = AnalysisKind(
    options=TimeScalesOptions, analyse=_time_scales, metric_names=time_scales_metrics
)
RLS_CONVERGENCE = AnalysisKind(
    options=RLSOptions, analyse=_rls_convergence, metric_names=rls_metrics
)
TRACKING_CLAIMS = AnalysisKind(
    options=TrackingClaimsOptions, analyse=_tracking_claims, metric_names=tracking_claims_metrics
)
FINAL_DESIGN = AnalysisKind(
    options=FinalDesignOptions, analyse=_final_design, metric_names=final_design_metrics
)
PAIRED_CLAIMS = AnalysisKind(
    options=PairedClaimsOptions, analyse=_paired_claims, metric_names=paired_claims_metrics
)
