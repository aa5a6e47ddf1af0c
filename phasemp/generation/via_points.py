"""Via-points: what a goal is, in joint space or in task space (DESIGN.md points 9 and 10).

The records live next to the code that conditions on them, so that neither
:mod:`phasemp.learning` nor :mod:`phasemp.kinematics` imports :mod:`phasemp.generation`:
:class:`JointViaPoint` in :mod:`phasemp.learning.via_points`, :class:`CartesianViaPoint` in
:mod:`phasemp.kinematics.cartesian_via_point`. This module gathers both.
"""

from phasemp.kinematics.cartesian_via_point import (
    DEFAULT_ORIENTATION_VARIANCE,
    DEFAULT_POSITION_VARIANCE,
    CartesianViaPoint,
)
from phasemp.learning.via_points import JointViaPoint

__all__ = [
    "DEFAULT_ORIENTATION_VARIANCE",
    "DEFAULT_POSITION_VARIANCE",
    "CartesianViaPoint",
    "JointViaPoint",
]
