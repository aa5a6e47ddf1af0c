"""From models to motions: via-points (joint and Cartesian goals) and prediction."""

from phasemp.generation.phase_fit import (
    profile_from_phase_posterior,
    profile_from_phases,
    profile_from_samples,
)
from phasemp.generation.prediction import Prediction, predict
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
    "Prediction",
    "predict",
    "profile_from_phase_posterior",
    "profile_from_phases",
    "profile_from_samples",
]
