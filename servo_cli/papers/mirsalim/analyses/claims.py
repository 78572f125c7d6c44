"""exp9 (paper B, Sec. 7, Fig. 3): minimum variance against pole placement, claim by claim.

The runs are the two self-tuners (``LAW`` in mv, pp) on the same motor and reference, each in
three conditions (``clean``: encoder only; ``noise``: angle noise; ``load``: a random load
torque), on the pulse of Sec. 6 and on a faster one (``_fast``); the noise and load runs have
replicates, and MV and PP share their draws (a paired comparison). ``paired_claims`` measures
every replicate (``metrics.pulse_metrics`` and ``dev_rms``) and tests each claim of Sec. 7 on
the paired differences.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from servo_cli.errors import SpecError
from servo_cli.kinds.context import AnalysisContext, Output
from servo_cli.papers.mirsalim.analyses.tracking import command_table
from servo_cli.papers.mirsalim.kinds.analyses import PairedClaimsOptions
from servo_cli.papers.mirsalim.metrics import pulse_metrics
from servo_cli.spec.placeholders import VERDICTS, verdict

LAWS = ("mv", "pp")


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
        ``nominal`` (the pulse of Sec. 6) or ``fast`` (the ``_fast`` runs).
    """

    statement: str
    measure: str
    unit: str
    pulse: str


CLAIMS = {
    "less_sensitive_dev": Claim(
        "less sensitive to environmental noises", "dev_rms", "rad", "nominal"
    ),
    "less_sensitive_steady": Claim(
        "less sensitive to environmental noises", "steady_rms", "rad", "nominal"
    ),
    "more_rapid": Claim("its response was more rapid", "rise_mean", "s", "nominal"),
    "high_frequency": Claim(
        "could be used in tracking problems with high frequency command signals",
        "rms_error",
        "rad",
        "fast",
    ),
}
"""The claims of Sec. 7 and how each is measured.

Sensitivity twice: ``dev_rms``, the RMS difference between the disturbed run and the same
self-tuner's undisturbed run after the first transient (how far the disturbance moves the
response), and ``steady_rms``, the RMS error over the second half of each level (what is left
at rest). Rapidity: the mean rise time to ``[metrics] rise_fraction`` of the step (90 % by
default). High-frequency commands: the RMS tracking error at the faster pulse.
"""

TIE_RTOL = 1e-9
"""Two per-seed values within this relative distance are a tie: a rise time is a difference of
sample times, so two means of equal rise times can differ by float rounding (~1e-16 s; exp9's
more_rapid load had 9 such ties, 3 of them counted as wins), while two that differ do so by at
least a sample over the steps (0.0025 s)."""

CONDITIONS = ("noise", "load")
"""The two kinds of environmental noise: sensor noise on the angle, load-torque disturbance."""


def per_seed_table(options: PairedClaimsOptions, ctx: AnalysisContext) -> pd.DataFrame:
    """Return one row per self-tuner, condition, pulse and replicate with its numbers.

    The numbers are ``pulse_metrics`` on the true angle after ``t_from`` (``[metrics]``; one
    nominal pulse period by default) and ``dev_rms``, the RMS difference of the angle from the
    same self-tuner's clean run on the same pulse over the same samples.
    """
    settings = ctx.spec.metric_settings("self_tuner")
    t_from = settings["t_from"] if settings["t_from"] is not None else ctx.params["pulse_period"]
    band, rise_fraction = settings["band"], settings["rise_fraction"]
    if band is None or rise_fraction is None:
        raise SpecError("paired_claims: metrics.band and metrics.rise_fraction need values")
    rows = []
    for law in LAWS:
        for pulse, suffix in (("nominal", ""), ("fast", "_fast")):
            clean = ctx.trajectories[f"{law}_clean{suffix}"]
            late = clean.t >= t_from - 1e-9
            for cond in ("clean", *CONDITIONS):
                tr = ctx.trajectories[f"{law}_{cond}{suffix}"]
                for s in range(tr.n_runs):
                    numbers = pulse_metrics(
                        tr.t,
                        tr.x[s, :, 0],
                        tr.signals["u_c"][s],
                        tr.u_cmd[s],
                        ctx.spec.rig.u_bound,
                        t_from,
                        band,
                        rise_fraction=rise_fraction,
                    )
                    dev = tr.x[s, late, 0] - clean.x[0, late, 0]
                    numbers["dev_rms"] = float(np.sqrt(np.mean(dev**2)))
                    rows.append(
                        {"controller": law, "condition": cond, "pulse": pulse, "seed": s} | numbers
                    )
    return pd.DataFrame(rows)


def paired_claims(options: PairedClaimsOptions, ctx: AnalysisContext) -> Output:
    """Test the claims of Sec. 7 of paper B: minimum variance (MV) against pole placement (PP).

    Per claim (``CLAIMS``) and condition: the mean of its measure for MV and PP, the mean
    paired difference MV - PP with its standard error, the number of seeds in which MV is
    better, in which the two tie and in which PP is better, and the verdict
    (``servo_cli.spec.placeholders.verdict``: holds if MV is better by more than ``z`` standard
    errors and by at least ``min_effect``; the opposite if PP is, by the same rule; otherwise
    which way and short of which threshold). Also the claim of Sec. 6 that MV "is
    also able to maintain the system performance in more noisy environments": every step settles
    under sensor noise in every seed.

    Returns tables ``claims``, ``per_seed``, ``tracking`` (the clean runs' commands) and
    ``disturbed`` (the first replicate of each disturbed run), metrics ``CLAIM.CONDITION.{mv,
    pp, diff, se, t, effect, wins, ties, losses, holds}``, ``maintains.noise.*`` and
    ``clean.{mv, pp}.{nominal, fast}.*``.
    """
    per_seed = per_seed_table(options, ctx)
    metrics: dict[str, float] = {}
    claims = claims_table(per_seed, options, metrics)
    u_unit = ctx.u_unit
    tracking = command_table([f"{law}_clean" for law in LAWS], ctx.trajectories, u_unit)
    disturbed = command_table(
        [f"{law}_{cond}" for law in LAWS for cond in CONDITIONS], ctx.trajectories, u_unit
    )
    return Output(
        metrics=metrics,
        tables={
            "per_seed": per_seed,
            "claims": claims,
            "tracking": tracking[["run", "t [s]", "u_c [rad]"]],
            "disturbed": disturbed[["run", "t [s]", "u_c [rad]"]],
        },
    )


def claims_table(
    per_seed: pd.DataFrame, options: PairedClaimsOptions, m: dict[str, float]
) -> pd.DataFrame:
    """Return the table of ``CLAIMS`` per condition and add their metrics to ``m``.

    For each claim and condition the paired differences d_s = MV_s - PP_s over the seeds give
    the mean, the standard error std(d) / sqrt(n), t = mean / SE and the effect -mean / mean(PP)
    (how much better MV is; NaN, undefined, where mean(PP) = 0, as without noise), the seeds
    MV wins, ties (``TIE_RTOL``) and loses, and the verdict code from t, the effect, z and
    min_effect (``servo_cli.spec.placeholders.verdict``; ``holds`` is the code 1). Also adds
    ``claims.z``, ``claims.min_effect``,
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
            tied = np.isclose(mv, pp, rtol=TIE_RTOL, atol=0.0)
            mean = float(np.mean(diff))
            se = float(np.std(diff, ddof=1) / math.sqrt(len(diff)))
            t = mean / se if se > 0.0 else math.nan
            pp_mean = float(np.mean(pp))
            stats = {
                "mv": float(np.mean(mv)),
                "pp": pp_mean,
                "diff": mean,
                "se": se,
                "t": t,
                # relative to a zero mean (no deviation at all) an effect is undefined: NaN
                "effect": -mean / pp_mean if pp_mean != 0.0 else math.nan,
                "wins": float(np.sum((diff < 0.0) & ~tied)),
                "ties": float(np.sum(tied)),
                "losses": float(np.sum((diff > 0.0) & ~tied)),
            }
            stats["n"] = float(len(diff))
            stats["verdict"] = verdict(t, stats["effect"], options.z, options.min_effect)
            stats["holds"] = float(stats["verdict"] == 1.0)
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
                    "tied in": f"{int(stats['ties'])}/{len(diff)}",
                    "PP better in": f"{int(stats['losses'])}/{len(diff)}",
                    "verdict": VERDICTS[stats["verdict"]]
                    + (
                        ""
                        if pp_mean != 0.0
                        else f" (effect undefined: PP's mean {claim.measure} is 0)"
                    ),
                }
            )
    m["claims.z"], m["claims.min_effect"] = options.z, options.min_effect
    noisy = per_seed[(per_seed["condition"] == "noise") & (per_seed["pulse"] == "nominal")]
    for kind in ("mv", "pp"):
        sel = noisy[noisy["controller"] == kind]
        m[f"maintains.noise.{kind}_unsettled"] = float(sel["unsettled"].sum())
        m[f"maintains.noise.{kind}_settling"] = float(sel["settling_mean"].mean())
        m[f"maintains.noise.{kind}_steady_rms"] = float(sel["steady_rms"].mean())
    m["maintains.noise.holds"] = float(m["maintains.noise.mv_unsettled"] == 0.0)
    clean = per_seed[per_seed["condition"] == "clean"]
    for row in clean.to_dict("records"):
        for key in (
            "settling_mean",
            "rise_mean",
            "overshoot_max",
            "rms_error",
            "steady_rms",
            "saturated",
        ):
            m[f"clean.{row['controller']}.{row['pulse']}.{key}"] = float(row[key])
    return pd.DataFrame(rows)
