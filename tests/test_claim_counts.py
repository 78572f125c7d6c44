"""exp9's wins, ties and losses are counted on the per-seed values (issue 29: ``more_rapid``
under load counted 142 wins where ``per_seed.csv`` has 139, 9 ties and 52 losses)."""

from pathlib import Path

import pandas as pd
import pytest

from servo_cli.papers.mirsalim.analyses.claims import CLAIMS, CONDITIONS, claims_table
from servo_cli.papers.mirsalim.kinds.analyses import PairedClaimsOptions

RESULTS = Path(__file__).resolve().parents[1] / "results" / "exp9"


def _per_seed(mv: list[float], pp: list[float]) -> pd.DataFrame:
    """A per-seed table in which every claim's measure is ``mv`` for MV and ``pp`` for PP."""
    rows = []
    for law, values in (("mv", mv), ("pp", pp)):
        for cond in CONDITIONS:
            for pulse in ("nominal", "fast"):
                for seed, v in enumerate(values):
                    rows.append(
                        {
                            "controller": law,
                            "condition": cond,
                            "pulse": pulse,
                            "seed": seed,
                            "unsettled": 0,
                            "settling_mean": 1.0,
                        }
                        | {c.measure: v for c in CLAIMS.values()}
                    )
    return pd.DataFrame(rows)


def test_a_float_rounding_tie_is_a_tie_not_a_win():
    # mean(0.28, 0.30) and mean(0.29, 0.29) are both 0.29, but in floats they differ by 6e-17:
    # the first two seeds are ties (either way round); then a win (0.28 < 0.29) and a loss
    mv = [(0.28 + 0.30) / 2, (0.29 + 0.29) / 2, 0.28, 0.31]
    pp = [(0.29 + 0.29) / 2, (0.28 + 0.30) / 2, 0.29, 0.29]
    assert mv[0] > pp[0] and mv[1] < pp[1]  # the noise the count must not take for a result
    m: dict[str, float] = {}
    table = claims_table(_per_seed(mv, pp), PairedClaimsOptions(kind="paired_claims"), m)
    for name in CLAIMS:
        for cond in CONDITIONS:
            assert (
                m[f"{name}.{cond}.wins"],
                m[f"{name}.{cond}.ties"],
                m[f"{name}.{cond}.losses"],
            ) == (1.0, 2.0, 1.0)
    assert set(table["tied in"]) == {"2/4"}


def test_exp9_counts_match_the_committed_per_seed_values():
    # the committed per_seed.csv (rise means to 10 digits): more_rapid under load has 139 wins,
    # 9 exact ties (seeds 16, 55, 82, 105, 129, 151, 159, 162, 171) and 52 losses
    per_seed = pd.read_csv(RESULTS / "per_seed.csv")
    metrics = pd.read_csv(RESULTS / "metrics.csv").set_index("metric")["value"]
    load = per_seed[(per_seed["condition"] == "load") & (per_seed["pulse"] == "nominal")]
    mv, pp = (load[load["controller"] == law].sort_values("seed") for law in ("mv", "pp"))
    equal = mv["rise_mean"].to_numpy() == pp["rise_mean"].to_numpy()
    assert list(mv["seed"][equal]) == [16, 55, 82, 105, 129, 151, 159, 162, 171]
    assert (
        metrics["more_rapid.load.wins"],
        metrics["more_rapid.load.ties"],
        metrics["more_rapid.load.losses"],
    ) == (139, 9, 52)


def test_the_paired_statistics_of_a_claim_by_hand():
    # d = MV - PP = (-1, 0, -2, -1): mean -1, sample SD sqrt(2 / 3) (n - 1 = 3 in the
    # denominator), SE = SD / sqrt(4) = 0.408248..., t = -2.449490..., effect = 1 / mean(PP) =
    # 1 / 3.5 (MV better by 28.57 % of PP's mean); one tie (d = 0), three wins
    mv, pp = [1.0, 2.0, 3.0, 4.0], [2.0, 2.0, 5.0, 5.0]
    m: dict[str, float] = {}
    claims_table(_per_seed(mv, pp), PairedClaimsOptions(kind="paired_claims"), m)
    se = (2.0 / 3.0) ** 0.5 / 2.0
    for name in CLAIMS:
        for cond in CONDITIONS:
            got = {k: m[f"{name}.{cond}.{k}"] for k in ("mv", "pp", "diff", "se", "t", "effect")}
            assert got == pytest.approx(
                {"mv": 2.5, "pp": 3.5, "diff": -1.0, "se": se, "t": -1.0 / se, "effect": 1 / 3.5},
                rel=1e-12,
            )
            assert (m[f"{name}.{cond}.wins"], m[f"{name}.{cond}.ties"]) == (3.0, 1.0)
