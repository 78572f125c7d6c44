"""Paper B's plant kinds: the third-order model (Eq. 3) and the design model (Eqs. 12-13),
input in volts (a load torque through the rig)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from servo_cli.kinds.kind import PlantKind

if TYPE_CHECKING:
    from servo_cli.papers.mirsalim.plants import MotorArm2, MotorArm3


def third_order_plant(p: Mapping[str, float]) -> MotorArm3:
    """Plant kind ``third_order``: Eq. (3) with the arm (``MotorArm3``)."""
    from servo_cli.papers.mirsalim.plants import MotorArm3

    return MotorArm3.from_params(p)


def design_plant(p: Mapping[str, float]) -> MotorArm2:
    """Plant kind ``design``: Eqs. (12)-(13), the reduced model (``MotorArm2``)."""
    from servo_cli.papers.mirsalim.plants import MotorArm2

    return MotorArm2.from_params(p)


THIRD_ORDER = PlantKind(
    third_order_plant, description="motor with the arm, Eq. (3), armature current"
)
DESIGN = PlantKind(design_plant, description="reduced design model, Eqs. (12)-(13)")
