"""From models to motions: via-points, prediction, timing under limits, constrained weights.

Every module here imports :mod:`phasemp.learning`; the timing and task-space programs also
import :mod:`phasemp.kinematics` (Pinocchio) and CasADi, the constrained weights qpsolvers.
"""

from phasemp.generation.constrained import (
    ConstrainedResult,
    FeasibilityReport,
    constrained_samples,
    most_likely_weights,
)
from phasemp.generation.phase_fit import (
    profile_from_phase_posterior,
    profile_from_phases,
    profile_from_samples,
)
from phasemp.generation.prediction import Prediction, predict
from phasemp.generation.solver_stats import SolverStats
from phasemp.generation.task_refinement import TaskRefinementReport, refine_task_space
from phasemp.generation.timing import (
    FreePhaseViaPoint,
    TimedTrajectory,
    refine_timing,
    timing_prior,
)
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
    "ConstrainedResult",
    "FeasibilityReport",
    "FreePhaseViaPoint",
    "JointViaPoint",
    "Prediction",
    "SolverStats",
    "TaskRefinementReport",
    "TimedTrajectory",
    "constrained_samples",
    "most_likely_weights",
    "predict",
    "profile_from_phase_posterior",
    "profile_from_phases",
    "profile_from_samples",
    "refine_task_space",
    "refine_timing",
    "timing_prior",
]
