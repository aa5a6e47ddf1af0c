"""From models to motions: via-points (joint and Cartesian goals)."""

from phasemp.generation.via_points import (
    DEFAULT_ORIENTATION_VARIANCE,
    DEFAULT_POSITION_VARIANCE,
    CartesianViaPoint,
    JointViaPoint,
)

__all__ = [
    "DEFAULT_ORIENTATION_VARIANCE",
    "DEFAULT_POSITION_VARIANCE",
    "CartesianViaPoint",
    "JointViaPoint",
]
