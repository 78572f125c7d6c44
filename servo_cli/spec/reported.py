"""A value a paper reports and how a spec compares it (``[reported.NAME]`` of a spec)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from servo_cli.spec.placeholders import placeholders

_BandEnd = Annotated[float, Field(allow_inf_nan=True)]
Band = tuple[_BandEnd, _BandEnd]
"""A closed interval ``[lo, hi]`` (``inf`` allowed, NaN not) that a measured value must stay in."""


class Reported(BaseModel):
    """A number the paper reports, and how it is compared (``[reported.NAME]``).

    How the reproduced value was obtained decides its status
    (``servo_cli.record.comparison.compare``): computed and within ``tolerance`` is ``reproduced``;
    ``calibrated`` names the constant that was fitted to this very number (agreement by
    construction, status ``calibrated``); ``by_construction`` says why the value is an input or
    follows from a definition (status ``by_construction``). A value outside the tolerance is a
    ``deviation`` only with a ``reason``, and a reason is a measured claim: ``expected`` is the band
    of the value it explains, ``evidence`` the bands of further metrics its words rest on (a t
    statistic, an effect size). A value or an evidence metric outside its band is ``fail``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    paper: float
    unit: str
    source: str
    metric: str
    tolerance: Annotated[float, Field(ge=0)]
    relative: bool = False
    reason: str | None = None
    expected: Band | None = None
    evidence: dict[str, Band] = Field(default_factory=dict)
    calibrated: str | None = None
    by_construction: str | None = None
    note: str | None = None
    reading_of: str | None = None
    """The row whose paper value this row reads another way (exp3's angle at T and at rest):
    the report counts the paper's value once, with its readings under it."""
    origin: Literal["printed", "derived", "check"] = "printed"
    """What the row compares: a number or claim the paper prints (``printed``, counted as the
    paper's); a value derived from printed ones and not itself printed (``derived``: exp5's
    S_lq / S_opt = 13341.2 / 12465.24); a check of the paper's printed data (``check``: a
    printed equation or datasheet tested for consistency, not a claim the paper makes). The
    tally counts only ``printed`` rows as the paper's and lists the other two apart."""

    @model_validator(mode="after")
    def _how_obtained(self) -> Reported:
        given = {
            "reason": self.reason,
            "calibrated": self.calibrated,
            "by_construction": self.by_construction,
        }
        ways = [k for k, v in given.items() if v]
        if len(ways) > 1:
            raise ValueError(f"give one of reason, calibrated, by_construction (got {ways})")
        if self.reason and self.expected is None:
            raise ValueError("a reason needs expected = [lo, hi], the band of what it explains")
        for text in (self.reason, self.note):
            placeholders(text or "")  # ValueError: malformed brace or format spec
        for name, (lo, hi) in [("expected", self.expected or (0.0, 0.0)), *self.evidence.items()]:
            if not lo <= hi:
                raise ValueError(f"band {name} = [{lo}, {hi}] is empty (lo > hi)")
        return self
