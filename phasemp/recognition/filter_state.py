"""The timing filter's posterior: hypotheses of every class in flat arrays, grouped by class.

Method "filter" (:mod:`phasemp.recognition.phase_filter`) keeps, per class, two lumped states
("waiting" for the onsets to come, "done" for the movements that are over) and its live
hypotheses of an onset and a rate node (docs/design.md, "Phase recognition"). They live in flat
arrays grouped by class, so per-class sums are segment reductions over
:attr:`FilterState.starts`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

__all__ = ["FilterState", "segment_logsumexp", "segment_starts"]


@dataclass(frozen=True)
class FilterState:
    """The filter's posterior after some samples (never modified: each step makes a new one).

    Each class's group starts with its two lumped states, "waiting" (phase 0, the onsets to
    come) and "done" (phase 1, the movements that are over), followed by its live hypotheses.

    Attributes:
        klass: Class of each entry, shape (n_entries,), nondecreasing.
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

    klass: np.ndarray
    onset: np.ndarray
    rate: np.ndarray
    node: np.ndarray
    log_w: np.ndarray
    log_total: np.ndarray
    next_onset: int
    n_seen: int

    @functools.cached_property
    def starts(self) -> np.ndarray:
        """Index of each class's first entry (its "waiting" state), shape (n_classes,)."""
        return segment_starts(self.klass)

    @functools.cached_property
    def lumps(self) -> np.ndarray:
        """Whether each entry is a lumped state ("waiting" or "done"), shape (n_entries,)."""
        out = np.zeros(len(self.klass), dtype=bool)
        out[self.starts], out[self.starts + 1] = True, True
        return out

    def subset(self, keep: np.ndarray, log_w: np.ndarray | None = None) -> FilterState:
        """The entries ``keep`` (bool, every class's lumps among them), with new log-weights."""
        return FilterState(
            self.klass[keep],
            self.onset[keep],
            self.rate[keep],
            self.node[keep],
            self.log_w[keep] if log_w is None else log_w,
            self.log_total,
            self.next_onset,
            self.n_seen,
        )


def segment_starts(klass: np.ndarray) -> np.ndarray:
    """Index of the first entry of each class in a nondecreasing class array."""
    return np.concatenate([[0], np.flatnonzero(klass[1:] != klass[:-1]) + 1])


def segment_logsumexp(x: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Log-sum-exp of each segment of x (all of whose segments hold an entry), (n_segments,)."""
    top = np.maximum.reduceat(x, starts)
    safe = np.where(np.isfinite(top), top, 0.0)
    seg = np.repeat(np.arange(len(starts)), np.diff(np.append(starts, len(x))))
    with np.errstate(divide="ignore"):
        return np.asarray(np.log(np.add.reduceat(np.exp(x - safe[seg]), starts)) + safe)
