"""p(phase | t) of every class of a library at once, restricted to where it has mass.

Recognition by the integral (paper Eq. 9-10; docs/design.md, "p(phase | t)") weighs each
class's densities on the phase grid by that class's p(phase | t), a Gaussian whose mean and
deviation are piecewise linear in time
(:class:`~phasemp.learning.phase_distribution.PhaseDistribution`). :class:`PhasePrior` evaluates
it for all classes with one lookup: the classes' mean and deviation are tabulated on the union of
their time grids (exact, since each is linear between its own grid times), so a batch of times
costs one search and one interpolation, not a loop of ``np.interp`` calls over the classes.

Most of the grid carries no weight: at each (sample, class) only the grid points within
``half_width`` deviations of the mean are kept. The mass left out is below ``2 Phi(-half_width)``
of the prior's, and every density lies between the outlier floor and the largest Gaussian peak
(:class:`~phasemp.recognition.observation_model.ObservationModel`), so leaving it out changes
a sample's log-likelihood by less than ``2 Phi(-half_width) exp(max_sample_log_odds)``, a bound
:func:`half_width_for` turns into a half-width.
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np
from scipy import special

from phasemp.learning.phase_distribution import PhaseDistribution

__all__ = ["PhasePrior", "half_width_for"]

_MAX_HALF_WIDTH = 40.0  # deviations; beyond it the window is the whole grid anyway


def half_width_for(max_sample_log_odds: float, tolerance: float) -> float:
    """Half-width, in deviations, that keeps the error of a sample's log-likelihood below bound.

    Args:
        max_sample_log_odds: Largest log-ratio of two densities of one sample, in nats.
        tolerance: Largest change of a sample's log-likelihood allowed, in nats (> 0).

    Returns:
        ``c`` with ``2 Phi(-c) exp(max_sample_log_odds) <= tolerance``, at most 40.
    """
    log_tail = np.log(0.5 * tolerance) - max_sample_log_odds
    if not np.isfinite(log_tail) or log_tail < -700.0:
        return _MAX_HALF_WIDTH
    return float(min(-special.ndtri(np.exp(log_tail)), _MAX_HALF_WIDTH))


class PhasePrior:
    """The classes' p(phase | t) on one phase grid, vectorised over classes and samples.

    Args:
        distributions: p(phase | t) of each class (n_classes).
        phase_grid: Increasing phases, shape (n_phase,), in [0, 1].
        half_width: Grid points farther than this many deviations from the mean are left out.

    Attributes:
        phase_grid: shape (n_phase,).
        half_width: In deviations.
    """

    def __init__(
        self,
        distributions: Sequence[PhaseDistribution],
        phase_grid: np.ndarray,
        half_width: float,
    ) -> None:
        times = np.unique(np.concatenate([d.t_grid for d in distributions]))
        if len(times) == 1:
            times = np.array([times[0], times[0] + 1.0])
        self._times = times
        self._time_list = times.tolist()  # for one sample: bisect, no array calls
        self._table = np.stack(
            [
                np.stack(
                    [
                        np.interp(times, d.t_grid, d.mean_grid),
                        np.interp(times, d.t_grid, d.std_grid),
                    ],
                    axis=-1,
                )
                for d in distributions
            ],
            axis=1,
        )  # (T, K, 2): mean and deviation at the union's times
        self._slope = np.diff(self._table, axis=0) / np.diff(times)[:, None, None]  # per [s]
        self.phase_grid = np.asarray(phase_grid, dtype=float)
        cell = np.gradient(self.phase_grid)  # the trapezoid rule of PhaseQuadrature
        cell[0] = 0.5 * (self.phase_grid[1] - self.phase_grid[0])
        cell[-1] = 0.5 * (self.phase_grid[-1] - self.phase_grid[-2])
        self._log_cell = np.log(cell)
        self.half_width = float(half_width)
        self._points_per_std = 2.0 * self.half_width / float(np.diff(self.phase_grid).min())

    @property
    def n_phase(self) -> int:
        """Number of grid phases."""
        return len(self.phase_grid)

    def moments(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and deviation of p(phase | t) per sample and class, each (n, n_classes).

        Args:
            t: Times, shape (n,), in [s] on the training recordings' clock.
        """
        if len(t) == 1:
            return self._moments_one(float(t[0]))
        times = self._times
        t = np.minimum(np.maximum(t, times[0]), times[-1])  # constant outside the table
        i = np.minimum(times.searchsorted(t, side="right") - 1, len(times) - 2)
        v = self._table[i] + (t - times[i])[:, None, None] * self._slope[i]
        return v[..., 0], v[..., 1]

    def _moments_one(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`moments` of one time: the same clamp, search and arithmetic on floats.

        A stream's update: one bisection and two array operations where the vectorised
        path makes nine (3.0 us against 7.2 us on 30 classes, medians of 15 runs over a
        401-sample recording, alternated processes); the same bits, since every step is the
        same IEEE operation.
        """
        times = self._time_list
        t = min(max(t, times[0]), times[-1])
        i = min(bisect.bisect_right(times, t) - 1, len(times) - 2)
        v = self._table[i] + (t - times[i]) * self._slope[i]
        return v[None, :, 0], v[None, :, 1]

    def widths(self, mean: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First grid index and number of grid points within the half-width, each (n, K)."""
        lo = self.phase_grid.searchsorted(mean - self.half_width * std)
        hi = self.phase_grid.searchsorted(mean + self.half_width * std, side="right")
        lo = np.minimum(lo, self.n_phase - 1)
        return lo, np.maximum(hi - lo, 1)

    def most_points(self, std: np.ndarray) -> np.ndarray:
        """A bound on the grid points within the half-width of any class, per sample, (n,).

        At least :meth:`widths`' largest width of each sample: an interval of length ``2 c
        std`` holds at most ``2 c std / h + 1`` points of a grid whose steps are at least h.

        Args:
            std: Deviations, shape (n, K), in units of phase.
        """
        return np.maximum.reduce(std, axis=1) * self._points_per_std + 1.0

    def most_points_one(self, std: np.ndarray) -> float:
        """:meth:`most_points` of one sample, its deviations of shape (n_classes,): a float."""
        return float(np.maximum.reduce(std)) * self._points_per_std + 1.0

    def window(self, lo: np.ndarray, width: int) -> np.ndarray:
        """Grid indices of windows of ``width`` points holding each (sample, class)'s points.

        Args:
            lo: First grid index wanted, shape (n, K).
            width: At least the number of points wanted of every (sample, class).

        Returns:
            Indices, shape (n, K, width), increasing, within the grid.
        """
        start = np.minimum(lo, self.n_phase - width)
        return start[..., None] + np.arange(width)

    def log_weights(
        self, index: np.ndarray, mean: np.ndarray, std: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Unnormalised log quadrature weights at grid points, and their log-sum.

        The weights of :class:`~phasemp.learning.phase_distribution.PhaseQuadrature` (the
        trapezoid rule of the Gaussian over the grid's cells), at the points ``index`` only.

        Args:
            index: Grid indices, shape (n, K, m).
            mean: Means, shape (n, K), in units of phase.
            std: Deviations, shape (n, K) (> 0).

        Returns:
            The log-weights, shape (n, K, m), and their log-sum over the last axis, (n, K).
        """
        z = (self.phase_grid[index] - mean[..., None]) * (np.sqrt(0.5) / std)[..., None]
        lp = self._log_cell[index] - z * z
        top = np.maximum.reduce(lp, axis=-1)
        log_norm = np.log(np.add.reduce(np.exp(lp - top[..., None]), axis=-1)) + top
        return lp, log_norm

    def log_phase_prior(self, t: np.ndarray) -> np.ndarray:
        """Log of the normalised quadrature weights on the whole grid (Eq. 9).

        Args:
            t: Times, shape (n,), in [s].

        Returns:
            shape (n, n_classes, n_phase); each (sample, class) row log-sums to 0.
        """
        mean, std = self.moments(t)
        index = np.broadcast_to(np.arange(self.n_phase), (*mean.shape, self.n_phase))
        lp, log_norm = self.log_weights(index, mean, std)
        return np.asarray(lp - log_norm[..., None])
