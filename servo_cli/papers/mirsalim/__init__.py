"""Paper B: Mirsalim & Mansuri, adaptive control of a PM DC motor with a gravity load.

The package registers, as ``PAPER`` (entry point ``servo.papers``, key ``B``), by the paper's
sections:

* ``params``: the MicroMo 3540 datasheet (Appendix) in SI units, chosen values, the
  coefficients of Eqs. (3) and (12), and the datasheet's self-consistency checks.
* ``plants``: the third-order model (Eq. 3) and the design model (Eqs. 12-13) as plants in
  volts (plant kinds ``third_order``, ``design``; a load torque through the rig).
* ``timescales``, ``discrete``, ``model_checks``: Secs. 2-3, time scales and the four discrete
  models against the exact ZOH (exp6).
* ``rls``, ``rls_analysis``: Sec. 4, the regression model (Eqs. 25-28), RLS (Eq. 29) (exp7).
* ``selftuning``, ``tracking``: Secs. 5-6, feedback linearisation (Eq. 33) with minimum-variance
  (Eqs. 38-40) and pole-placement self-tuners (controller kind ``self_tuner``), their per-run
  metrics (``metrics``) and the claims of Sec. 6 (exp8).
* ``final_design``: the design a self-tuner run ends with, at rest and frozen in the loop, as
  estimated and with parameters put back to the prior's (exp10).
* ``claims``: Sec. 7, MV against PP, paired over replicates (exp9).
* ``figures``: Figs. 2-4.
"""

from servo_cli.kinds.registry import AnalysisKind, ControllerKind, Paper, PlantKind
from servo_cli.papers.mirsalim.kinds import SETTINGS, TRACKING_UNITS
from servo_cli.papers.mirsalim.params import PAPER_B

_M = "servo_cli.papers.mirsalim"

PAPER = Paper(
    key="B",
    title="Mirsalim, Mansuri: Modeling and Adaptive Control of a Permanent Magnet DC Motor "
    "with Nonlinear Load Using Feedback Linearization",
    params=PAPER_B,
    u_unit="V",
    plants={
        "third_order": PlantKind(
            f"{_M}.plants:third_order_plant",
            description="motor with the arm, Eq. (3), armature current",
        ),
        "design": PlantKind(
            f"{_M}.plants:design_plant", description="reduced design model, Eqs. (12)-(13)"
        ),
    },
    controllers={
        "self_tuner": ControllerKind(
            options=f"{_M}.kinds:SelfTunerSpec",
            build=f"{_M}.analyses.tracking:self_tuner",
            metrics=f"{_M}.analyses.tracking:tracking_metrics",
            metric_names=f"{_M}.kinds:tracking_metric_names",
            settings=SETTINGS,
        )
    },
    analyses={
        kind: AnalysisKind(
            f"{_M}.kinds:{model}", f"{_M}.{module}:{function}", metric_names=f"{_M}.kinds:{names}"
        )
        for kind, model, module, function, names in (
            ("datasheet", "DatasheetOptions", "analyses.model_checks", "datasheet", "datasheet_metrics"),
            (
                "discrete_models",
                "DiscreteModelsOptions",
                "analyses.model_checks",
                "discrete_models",
                "discrete_models_metrics",
            ),
            (
                "time_scales",
                "TimeScalesOptions",
                "analyses.model_checks",
                "time_scales",
                "time_scales_metrics",
            ),
            ("rls_convergence", "RLSOptions", "analyses.rls_estimates", "rls_convergence", "rls_metrics"),
            (
                "tracking_claims",
                "TrackingClaimsOptions",
                "analyses.tracking",
                "tracking_claims",
                "tracking_claims_metrics",
            ),
            (
                "final_design",
                "FinalDesignOptions",
                "analyses.final_design",
                "final_design",
                "final_design_metrics",
            ),
            (
                "paired_claims",
                "PairedClaimsOptions",
                "analyses.claims",
                "paired_claims",
                "paired_claims_metrics",
            ),
        )
    },
    figures={
        "discrete_errors": f"{_M}.figures:discrete_errors",
        "time_scales": f"{_M}.figures:time_scales",
        "rls_convergence": f"{_M}.figures:rls_convergence",
        "rls_errors": f"{_M}.figures:rls_errors",
        "tracking": f"{_M}.figures:tracking",
        "disturbed": f"{_M}.figures:disturbed",
        "paired": f"{_M}.figures:paired",
    },
    metric_units=TRACKING_UNITS,
)
