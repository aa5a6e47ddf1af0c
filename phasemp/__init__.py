"""phasemp: Probabilistic Movement Primitives that separate timing from shape.

Each demonstration gets its own sigmoidal phase profile, fitted so that the spatial variability
left in the weights is as small as the fit allows. The top level re-exports the learning API,
the data sets and the error family; robots live in :mod:`phasemp.kinematics`,
:mod:`phasemp.generation` and :mod:`phasemp.robots` (they import Pinocchio and CasADi).
"""

from phasemp.datasets import (
    Demonstration,
    DemonstrationSplit,
    load_demonstrations,
    parabolas,
    reaching,
    save_demonstrations,
)
from phasemp.errors import (
    InvalidDemonstrationError,
    InvalidParameterError,
    InvalidViaPointError,
    ModelFormatError,
    NotFittedError,
    PhasempError,
    SolverError,
    UnknownNameError,
    UnreachableTargetError,
)
from phasemp.learning import (
    BetaPhase,
    GaussianBasis,
    JointViaPoint,
    LinearPhase,
    MovementLibrary,
    PhaseDistribution,
    PhaseEstimator,
    ProMP,
    align_demonstrations,
)

__version__ = "0.1.0"

__all__ = [
    "BetaPhase",
    "Demonstration",
    "DemonstrationSplit",
    "GaussianBasis",
    "InvalidDemonstrationError",
    "InvalidParameterError",
    "InvalidViaPointError",
    "JointViaPoint",
    "LinearPhase",
    "ModelFormatError",
    "MovementLibrary",
    "NotFittedError",
    "PhaseDistribution",
    "PhaseEstimator",
    "PhasempError",
    "ProMP",
    "SolverError",
    "UnknownNameError",
    "UnreachableTargetError",
    "__version__",
    "align_demonstrations",
    "load_demonstrations",
    "parabolas",
    "reaching",
    "save_demonstrations",
]
