"""The base of every kind's options: the table a spec gives a controller or an analysis.

A paper's options model (``kind = "..."`` and its fields) subclasses ``KindOptions``; the core
calls only the hooks declared here, each with a default, so a kind overrides what it needs.
The kind objects that pair an options model with its functions are ``servo_cli.kinds.kind``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PositiveFloat = Annotated[float, Field(gt=0)]
"""A number > 0 (a time, a gain, a tolerance)."""
Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")]
"""A name a spec gives (a run, an analysis' prefix): letters, digits and underscores."""


class KindOptions(BaseModel):
    """Options of one controller or analysis of a spec (``[runs.controller]``, ``[[analyses]]``).

    Frozen, no unknown keys, no NaN or infinity; a subclass narrows ``kind`` to its own name
    (``kind: Literal["bang_bang"]``).
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    kind: str

    def runs_named(self) -> list[str]:
        """Return the spec's runs these options name; the spec refuses an unknown one on load."""
        return []

    def param_overrides(self) -> Mapping[str, float]:
        """Return the parameters these options set for their own computation (``params``)."""
        return {}

    def simulated_lanes(self, ts: float) -> int:
        """Return how many trajectories an analysis simulates at once at sample period ``ts``.

        Each has the length of the first run it names (``runs_named``); the runs' samples and
        this grid count together against the sample limit (``servo_cli.record.budget``). 0: none
        beyond a handful.
        """
        return 0

    def horizon(self) -> float | None:
        """Return a controller's horizon T [s], which must fit in its run; None without one."""
        return None
