"""The base of every table of a spec's schema: frozen, no unknown keys, no NaN or infinity."""

from pydantic import BaseModel, ConfigDict


class SpecModel(BaseModel):
    """A table of a spec (``[rig]``, ``[[runs]]``, ``[[plots]]``, the spec itself)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
