"""The schema of a built-in sweep file (``experiments/sweeps/NAME.toml``)."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field


class SweepSpec(BaseModel):
    """A built-in sweep (``experiments/sweeps/NAME.toml``): options of ``servo sweep``."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    experiment: str
    title: str
    description: str = ""
    vary: Annotated[list[str], Field(min_length=1)]
    seeds: Annotated[int, Field(ge=1)] = 1
    set: list[str] = Field(default_factory=list)
    runs: list[str] = Field(default_factory=list)
    metrics: list[str] = Field(default_factory=list)
