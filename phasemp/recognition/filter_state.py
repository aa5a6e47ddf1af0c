"""The timing filter's posterior: hypotheses of every class in flat arrays, grouped by class.

Method "filter" (:mod:`phasemp.recognition.phase_filter`) keeps, per class, two lumped states
("waiting" for the onsets to come, "done" for the movements that are over) and its live
hypotheses of an onset and a rate node (docs/design.md, "Phase recognition"). They live in flat
arrays grouped by class, between :attr:`FilterState.bounds`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FilterState"]


@dataclass(frozen=True)
class FilterState:
    """The filter's posterior after some samples (never modified: each step makes a new one).

    Each class's group starts with its two lumped states, "waiting" (phase 0, the onsets to
    come) and "done" (phase 1, the movements that are over), followed by its live hypotheses.

    Attributes:
        bounds: Index of each class's first entry (its "waiting" state), then n_entries,
            shape (n_classes + 1,).
        onset: Onset of each entry, shape (n_entries,), in [s] since t0 (0 for the lumps).
        rate: Its rate, shape (n_entries,), in [1/s] (0 for the lumps).
        node: Index of its rate among the class's rate nodes, shape (n_entries,) (-1 for the
            lumps).
        log_w: Log prior plus log-likelihood of the samples so far, shape (n_entries,); for
            "waiting" the prior is the mass of the onsets to come.
        log_total: Log-likelihood of the samples so far per class, shape (n_classes,).
        next_onset: Lattice index of the next onset to come.
        n_seen: Number of samples taken in.
    """

    bounds: np.ndarray
    onset: np.ndarray
    rate: np.ndarray
    node: np.ndarray
    log_w: np.ndarray
    log_total: np.ndarray
    next_onset: int
    n_seen: int

    @property
    def starts(self) -> np.ndarray:
        """Index of each class's first entry (its "waiting" state), shape (n_classes,)."""
        return self.bounds[:-1]
