"""A forward filter (hidden Markov model) over the phase grid: recognition method "filter".

The paper's recognisers treat samples as independent given the time (Eq. 9-10): the phase
estimate of one sample knows nothing of the previous one and may run backwards. Here the phase is
a hidden Markov chain on the grid instead. Its transition over a time step ``dt`` is learned from
the phase profiles of the training demonstrations: from grid phase ``phase_j`` each profile
``i`` moves on to ``phase_i(t_i(phase_j) + dt)`` (its own time of that phase plus the step);
the chain takes each profile's move with equal probability, spread onto the two neighbouring grid
phases by linear interpolation (so the expected increment is the profiles' mean increment).
Increments are nonnegative: the phase never runs backwards. Phase 1 is absorbing.

The filter starts from p(phase | t_0) (the prior of Eq. 9 at the first sample's time) and
alternates prediction with the transition and the update with the sample's log-density. The
per-class normaliser of each update is the sample's log-likelihood given the past samples, which
replaces the paper's independence assumption.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from phasemp.errors import InvalidParameterError
from phasemp.learning.observation_model import logsumexp
from phasemp.learning.phase import BetaPhase

__all__ = ["PhaseTransition", "forward_step"]


class PhaseTransition:
    """Transition matrix of the phase over a time step, learned from phase profiles.

    Args:
        profiles: Phase profiles of the training demonstrations of one class.
        phase_grid: Increasing phases, shape (n_phase,), in [0, 1], from 0 to 1.
        resolution: Time steps are rounded to a multiple of this, in [s], so a stream with
            jittered sampling times reuses a few matrices.
    """

    def __init__(
        self, profiles: Sequence[BetaPhase], phase_grid: np.ndarray, resolution: float = 1e-4
    ) -> None:
        if len(profiles) == 0:
            raise InvalidParameterError("expected at least one phase profile, got none")
        self.profiles = tuple(profiles)
        self.phase_grid = np.asarray(phase_grid, dtype=float)
        self.resolution = float(resolution)
        self._times = np.stack([p.time_of_phase(self.phase_grid) for p in self.profiles])
        self._cache: dict[int, np.ndarray] = {}

    def key(self, dt: float) -> int:
        """The cache key of a time step ``dt`` in [s] (its rounded multiple of resolution)."""
        return max(int(round(dt / self.resolution)), 0)

    def matrix(self, dt: float) -> np.ndarray:
        """``T[j, l] = p(phase_{n+1} = grid[l] | phase_n = grid[j])`` for the step ``dt``.

        Args:
            dt: Time step, in [s] (> 0).

        Returns:
            shape (n_phase, n_phase), rows sum to 1, zero below the diagonal.
        """
        k = self.key(dt)
        if k not in self._cache:
            self._cache[k] = self._build(k * self.resolution)
        return self._cache[k]

    def _build(self, dt: float) -> np.ndarray:
        grid = self.phase_grid
        n = len(grid)
        nxt = np.stack([p.phase(t + dt) for p, t in zip(self.profiles, self._times, strict=True)])
        nxt = np.maximum(nxt, grid)  # round-off of t(phase) must not step backwards
        lo = np.clip(np.searchsorted(grid, nxt, side="right") - 1, 0, n - 2)
        frac = np.clip((nxt - grid[lo]) / (grid[lo + 1] - grid[lo]), 0.0, 1.0)
        T = np.zeros((n, n))
        rows = np.broadcast_to(np.arange(n), lo.shape)
        weight = 1.0 / len(self.profiles)
        np.add.at(T, (rows, lo), weight * (1.0 - frac))
        np.add.at(T, (rows, lo + 1), weight * frac)
        return T / T.sum(axis=1, keepdims=True)


def forward_step(
    log_alpha: np.ndarray | None,
    log_prior: np.ndarray | None,
    log_density: np.ndarray,
    transition: np.ndarray | None,
    missing: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """One prediction and update of the per-class phase filters.

    Args:
        log_alpha: Previous log-posterior over the grid per class, shape (n_classes, n_phase)
            (rows log-sum to 0), or ``None`` at the first sample.
        log_prior: Log p(phase | t) at the first sample's time, shape (n_classes, n_phase);
            needed (and used) only at the first sample.
        log_density: Log-density of the sample per class and grid phase, (n_classes, n_phase).
        transition: Per-class transition matrices for the step since the previous sample,
            shape (n_classes, n_phase, n_phase); ignored at the first sample.
        missing: Nothing of the sample was observed: its log-likelihood is exactly 0.

    Returns:
        The new log-posterior, shape (n_classes, n_phase), and the sample's log-likelihood given
        the previous samples per class, shape (n_classes,).
    """
    if log_alpha is None or transition is None:
        if log_prior is None:
            raise InvalidParameterError("the first step of the phase filter needs its prior")
        log_pred = log_prior
    else:
        top = log_alpha.max(axis=1, keepdims=True)
        pred = np.matmul(np.exp(log_alpha - top)[:, None, :], transition)[:, 0, :]
        with np.errstate(divide="ignore"):
            log_pred = np.log(pred) + top
    joint = log_pred + log_density
    increment = logsumexp(joint)
    posterior = joint - increment[:, None]
    if missing:
        increment = np.zeros_like(increment)
    return posterior, increment
