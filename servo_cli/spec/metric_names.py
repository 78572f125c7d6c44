"""The metric names a spec's analyses declare, checked in time linear in their number.

A spec's ``[reported]`` rows and notes name metrics; those an analysis gives are checked
against the names and ``fnmatch`` patterns the analysis declares (``metric_names``), once per
name, before any run.
"""

from __future__ import annotations

import fnmatch
import re
from collections.abc import Sequence
from dataclasses import dataclass

from servo_cli.kinds import registry
from servo_cli.kinds.options import KindOptions


@dataclass(frozen=True)
class AnalysisMetrics:
    """The metric names a spec's analyses declare: plain names in a set, ``fnmatch`` patterns
    compiled once into one expression, so checking a name costs the same for a list of ten
    encoders as for twenty thousand (one compiled pattern per name was quadratic: fnmatch's
    cache of 32,768 patterns overflowed at about 2,000 encoders, 30 s)."""

    plain: frozenset[str]
    patterns: tuple[str, ...]
    matcher: re.Pattern[str] | None

    @classmethod
    def of(cls, analyses: Sequence[KindOptions]) -> AnalysisMetrics:
        """The names ``analyses`` declare, split into plain names and patterns (those with
        ``*``, ``?`` or ``[``)."""
        names = [n for a in analyses for n in registry.analysis_kind(a.kind)[1].metric_names(a)]
        patterns = tuple(dict.fromkeys(n for n in names if any(c in n for c in "*?[")))
        joined = "|".join(f"(?:{fnmatch.translate(p)})" for p in patterns)
        matcher = re.compile(joined) if patterns else None
        return cls(frozenset(names) - set(patterns), patterns, matcher)

    def gives(self, metric: str) -> bool:
        """Whether some analysis gives ``metric``."""
        return metric in self.plain or bool(self.matcher and self.matcher.match(metric))

    def near(self, metric: str, most: int = 1000) -> list[str]:
        """Candidates for a did-you-mean hint, at most ``most`` (a bounded search): the
        patterns, then the plain names of the same shape as ``metric`` (alike but for their
        numbers) with the nearest numbers first, then the others."""
        numbers = [int(d) for d in re.findall(r"\d+", metric)]
        shape = re.sub(r"\d+", "0", metric)
        alike = [n for n in self.plain if re.sub(r"\d+", "0", n) == shape]
        alike.sort(key=lambda n: (_distance(n, numbers), n))
        others = sorted(self.plain - set(alike))
        return [*self.patterns, *alike, *others][:most]


def _distance(name: str, numbers: list[int]) -> int:
    """How far the numbers in ``name`` are from ``numbers`` (names of one shape)."""
    found = [int(d) for d in re.findall(r"\d+", name)]
    return sum(abs(a - b) for a, b in zip(found, numbers, strict=True))
