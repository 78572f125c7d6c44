"""A spec's figures (``[[plots]]``): which kind draws them, which runs, and the paper's values
marked on them."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, field_validator

from servo_cli.kinds import registry
from servo_cli.spec.base import SpecModel


class MarkSpec(SpecModel):
    """A paper value drawn on a figure: ``time`` as a vertical line at the reported time,
    ``angle_error`` as a point at (t, x1f (1 + value / 100)) for a reported error in %,
    ``steady_error`` as a point at x1f (1 - value / 100) at the end of the run (or at ``t``)."""

    quantity: str
    kind: Literal["time", "angle_error", "steady_error"]
    t: float | None = None


class PlotSpec(SpecModel):
    """One figure (``[[plots]]``)."""

    kind: str
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")]
    title: str
    runs: list[str] = Field(default_factory=list)
    t_from: float = 0.0
    marks: list[MarkSpec] = Field(default_factory=list)

    @field_validator("kind")
    @classmethod
    def _known(cls, value: str) -> str:
        registry.owner("plot", value)
        return value
