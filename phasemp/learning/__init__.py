"""From demonstrations to models: features, phase profiles, alignment, ProMPs, recognition."""

from phasemp.learning.alignment import AlignmentResult, align_demonstrations, alignment_cost
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.phase import BetaPhase, LinearPhase
from phasemp.learning.phase_distribution import PhaseDistribution
from phasemp.learning.phase_estimator import PhaseEstimator
from phasemp.learning.phase_filter import PhaseFilter
from phasemp.learning.promp import ProMP
from phasemp.learning.recognition import MovementLibrary
from phasemp.learning.recognition_result import PhaseEstimateFunction, RecognitionResult
from phasemp.learning.recognition_stream import RecognitionStream, StreamUpdate
from phasemp.learning.via_points import JointViaPoint

__all__ = [
    "AlignmentResult",
    "BetaPhase",
    "GaussianBasis",
    "JointViaPoint",
    "LinearPhase",
    "MovementLibrary",
    "PhaseDistribution",
    "PhaseEstimateFunction",
    "PhaseEstimator",
    "PhaseFilter",
    "ProMP",
    "RecognitionResult",
    "RecognitionStream",
    "StreamUpdate",
    "align_demonstrations",
    "alignment_cost",
]
