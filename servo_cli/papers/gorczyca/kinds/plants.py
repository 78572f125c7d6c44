"""Paper A's plant kinds: the linear model (Eqs. 2-3) and the nonlinear model (Eqs. 15-16) as
nominal models with ideal measurements, and the nonlinear model behind the rig's effects."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from servo_cli.kinds.kind import PlantKind

if TYPE_CHECKING:
    from servo_cli.papers.gorczyca.plants import LinearServo, NonlinearServo


def linear_plant(p: Mapping[str, float]) -> LinearServo:
    """Plant kind ``linear``: Eqs. (2)-(3) of paper A."""
    from servo_cli.papers.gorczyca.plants import linear_model

    return linear_model(p)


def nonlinear_plant(p: Mapping[str, float]) -> NonlinearServo:
    """Plant kinds ``nonlinear`` and ``rig``: Eqs. (15)-(16) with the corrected Table 1."""
    from servo_cli.papers.gorczyca.plants import nonlinear_model

    return nonlinear_model(p)


LINEAR = PlantKind(linear_plant, rig=False, description="linear model, Eqs. (2)-(3), ideal sensors")
NONLINEAR = PlantKind(
    nonlinear_plant, rig=False, description="nonlinear model, Eqs. (15)-(16), ideal sensors"
)
RIG = PlantKind(nonlinear_plant, description="nonlinear model behind the rig's effects ([rig])")
