"""Field types of paper B's options models (the core's ``PositiveFloat`` is in
``servo_cli.kinds.options``)."""

from typing import Annotated, Literal

from pydantic import Field

Fraction = Annotated[float, Field(gt=0, lt=1)]
Parameter = Literal["a1", "a2", "b1", "b2", "c1", "c2"]
"""A parameter of Eq. (28b), as ``rls.NAMES`` orders them."""
