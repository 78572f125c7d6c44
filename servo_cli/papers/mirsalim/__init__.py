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

from servo_cli.kinds.registry import Paper
from servo_cli.papers.mirsalim.kinds.controllers import TRACKING_UNITS
from servo_cli.papers.mirsalim.params import PAPER_B

_K = "servo_cli.papers.mirsalim.kinds"

PAPER = Paper(
    key="B",
    title="Mirsalim, Mansuri: Modeling and Adaptive Control of a Permanent Magnet DC Motor "
    "with Nonlinear Load Using Feedback Linearization",
    params=PAPER_B,
    u_unit="V",
    plants={"third_order": f"{_K}.plants:THIRD_ORDER", "design": f"{_K}.plants:DESIGN"},
    controllers={"self_tuner": f"{_K}.controllers:SELF_TUNER"},
    analyses={
        "datasheet": f"{_K}.analyses:DATASHEET",
        "discrete_models": f"{_K}.analyses:DISCRETE_MODELS",
        "time_scales": f"{_K}.analyses:TIME_SCALES",
        "rls_convergence": f"{_K}.analyses:RLS_CONVERGENCE",
        "tracking_claims": f"{_K}.analyses:TRACKING_CLAIMS",
        "final_design": f"{_K}.analyses:FINAL_DESIGN",
        "paired_claims": f"{_K}.analyses:PAIRED_CLAIMS",
    },
    figures={
        "discrete_errors": f"{_K}.figures:DISCRETE_ERRORS",
        "time_scales": f"{_K}.figures:TIME_SCALES",
        "rls_convergence": f"{_K}.figures:RLS_CONVERGENCE",
        "rls_errors": f"{_K}.figures:RLS_ERRORS",
        "tracking": f"{_K}.figures:TRACKING",
        "disturbed": f"{_K}.figures:DISTURBED",
        "paired": f"{_K}.figures:PAIRED",
    },
    metric_units=TRACKING_UNITS,
)
