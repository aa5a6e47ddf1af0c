"""Data sets: the demonstration record, synthetic benchmarks, and file import and export.

``reaching`` is the analogue of the paper's reaching benchmark, ``parabolas`` the set of paper
Fig. 2; ``save_demonstrations`` and ``load_demonstrations`` write and read CSV and NPZ files.
"""

from phasemp.datasets.demonstration import (
    Demonstration,
    DemonstrationSplit,
    validate_demonstrations,
)
from phasemp.datasets.io import load_demonstrations, save_demonstrations
from phasemp.datasets.parabolas import parabolas
from phasemp.datasets.reaching import reaching

__all__ = [
    "Demonstration",
    "DemonstrationSplit",
    "load_demonstrations",
    "parabolas",
    "reaching",
    "save_demonstrations",
    "validate_demonstrations",
]
