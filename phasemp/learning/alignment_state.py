"""The parameters an alignment moves: every demonstration's profile, its bounds and starts.

Internal to :mod:`phasemp.learning` (docs/design.md, "Alignment"). A state holds every
demonstration's profile (shape, onset and end times); the bounds keep each window inside its
limits and above a floor on its duration; the classic normalisation and the windows detected
from each recording's progress are the states an alignment starts from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import special

from phasemp.learning.phase import BetaPhase
from phasemp.learning.regression import PaddedDemonstrations

__all__ = ["AlignmentState", "WindowBounds", "classic_state", "detected_state"]


@dataclass
class AlignmentState:
    """Per-demonstration profile parameters: shape (a, b), onset and end times in [s]."""

    a: np.ndarray
    b: np.ndarray
    onset: np.ndarray
    end: np.ndarray

    def copy(self) -> AlignmentState:
        """An independent copy."""
        return AlignmentState(self.a.copy(), self.b.copy(), self.onset.copy(), self.end.copy())

    def profiles(self) -> tuple[tuple[BetaPhase, ...], float]:
        """The profiles, expressed against ``t_ref`` = the mean end time, and ``t_ref``."""
        t_ref = float(self.end.mean())
        return (
            tuple(
                BetaPhase(a, b, on, en - t_ref, t_ref)
                for a, b, on, en in zip(self.a, self.b, self.onset, self.end, strict=True)
            ),
            t_ref,
        )


class WindowBounds:
    """Box bounds on (onset, end) and a floor on the duration, per demonstration."""

    def __init__(self, batch: PaddedDemonstrations, min_duration: float) -> None:
        t0, t1 = batch.t_first, batch.t_last
        rec = t1 - t0
        self.floor = min_duration * rec
        self.on_lo, self.on_hi = t0 - 0.5 * rec, t1 - self.floor
        self.end_lo, self.end_hi = t0 + self.floor, t1 + 0.5 * rec

    def project(self, state: AlignmentState, step: np.ndarray) -> AlignmentState:
        """The state moved by ``step`` (n_demos, 2), projected onto the bounds."""
        onset = np.clip(state.onset + step[:, 0], self.on_lo, self.on_hi)
        end = np.clip(state.end + step[:, 1], self.end_lo, self.end_hi)
        short = end - onset < self.floor
        mid = 0.5 * (onset + end)
        onset = np.where(short, mid - 0.5 * self.floor, onset)
        end = np.where(short, mid + 0.5 * self.floor, end)
        return AlignmentState(state.a.copy(), state.b.copy(), onset, end)


def classic_state(batch: PaddedDemonstrations) -> AlignmentState:
    """The classic normalisation: linear profiles over each whole recording."""
    n = len(batch.counts)
    return AlignmentState(np.ones(n), np.ones(n), batch.t_first.copy(), batch.t_last.copy())


def detected_state(batch: PaddedDemonstrations, a: float, b: float, level: float) -> AlignmentState:
    """Profiles placed where each recording's progress crosses ``level`` and ``1 - level``.

    Progress is the path length travelled so far over the whole path length (dimensions scaled
    by their range, speeds below twice the recording's tenth-percentile speed counted as rest, so
    sensor noise during rest adds nothing). Under a profile of shape (a, b) it crosses those
    levels near the normalised times ``I^-1_{a,b}(level)`` and ``I^-1_{a,b}(1 - level)``, which
    fixes onset and duration. For rest-to-rest movements this starts the search near the
    movement instead of at the recording's ends, where the flat tails of a sigmoid make a local
    minimum.
    """
    span = batch.y.max(axis=1, keepdims=True) - batch.y.min(axis=1, keepdims=True)
    step = np.linalg.norm(np.diff(batch.y / np.maximum(span, 1e-12), axis=1), axis=2)
    floor = 2.0 * _row_quantile(step, batch.mask[:, 1:], 0.1)
    step = np.where(batch.mask[:, 1:], np.maximum(step - floor, 0.0), 0.0)
    path = np.concatenate([np.zeros((len(step), 1)), np.cumsum(step, axis=1)], axis=1)
    progress = path / np.maximum(path[:, -1:], 1e-12)
    rows = np.arange(len(batch.counts))
    t_lo = batch.t[rows, np.argmax(progress >= level, axis=1)]
    t_hi = batch.t[rows, np.argmax(progress >= 1.0 - level, axis=1)]
    u_lo, u_hi = special.betaincinv(a, b, [level, 1.0 - level])
    duration = np.maximum(t_hi - t_lo, 1e-6) / (u_hi - u_lo)
    onset = t_lo - duration * u_lo
    n = len(rows)
    return AlignmentState(np.full(n, a), np.full(n, b), onset, onset + duration)


def _row_quantile(values: np.ndarray, valid: np.ndarray, q: float) -> np.ndarray:
    """The q-quantile of each row's valid values, shape (n_rows, 1) (at least one per row).

    ``np.nanquantile``'s linear rule, arithmetic included, on all rows at once (it goes row by
    row when rows have different counts: 2 ms of a reaching class's 60).
    """
    ordered = np.sort(np.where(valid, values, np.inf), axis=1)
    count = valid.sum(axis=1)
    virtual = (count - 1) * q
    lo = np.floor(virtual).astype(int)
    rows = np.arange(len(values))
    a, b = ordered[rows, lo], ordered[rows, np.minimum(lo + 1, count - 1)]
    gamma, diff = virtual - lo, b - a
    return np.where(gamma >= 0.5, b - diff * (1.0 - gamma), a + diff * gamma)[:, None]
