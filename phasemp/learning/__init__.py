"""From demonstrations to models: features, phase profiles, alignment and ProMPs."""

from phasemp.learning.alignment import AlignmentResult, align_demonstrations, alignment_cost
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.phase import BetaPhase, LinearPhase
from phasemp.learning.phase_distribution import PhaseDistribution
from phasemp.learning.promp import ProMP
from phasemp.learning.via_points import JointViaPoint

__all__ = [
    "AlignmentResult",
    "BetaPhase",
    "GaussianBasis",
    "JointViaPoint",
    "LinearPhase",
    "PhaseDistribution",
    "ProMP",
    "align_demonstrations",
    "alignment_cost",
]
