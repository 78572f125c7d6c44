"""Field types the options models of paper A share."""

from typing import Annotated

from pydantic import Field

PositiveFloat = Annotated[float, Field(gt=0)]
Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+$")]
