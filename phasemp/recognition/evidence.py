"""What each observed sample says about each class (the terms of paper Eq. 9-11).

:class:`Evidence` holds what a :class:`~phasemp.recognition.library.MovementLibrary` precomputes
for recognition (the robust observation model on the phase grid, the classes' p(phase | t), the
phase filter, the priors) and computes, for a run of samples, each sample's log-likelihood
under each class and the moments of each class's phase posterior: by the integral over
p(phase | t) (Eq. 9-10), restricted to the grid points where p(phase | t) has mass, or at a phase
estimate (Eq. 11). The per-class phase posteriors on the whole grid are computed only when
asked for. It keeps no state; the filter's state and the running sums are the
:class:`~phasemp.recognition.stream.RecognitionStream`'s.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from phasemp.learning.phase_distribution import PhaseQuadrature
from phasemp.recognition.observation_model import EXP_FLOOR, ObservationModel
from phasemp.recognition.phase_filter import PhaseFilter
from phasemp.recognition.phase_grid import spread
from phasemp.recognition.phase_prior import PhasePrior

__all__ = ["Evidence", "Terms"]

_MIN_WINDOW = 4  # fewest grid points a window holds
_BLOCK = 8  # samples evaluated at once: arrays of about 200 kB on 30 classes stay in cache
_SHIFT_MARGIN = 300.0  # nats below 0 that the largest shifted exponent may lie (exp: -708)


class Terms(NamedTuple):
    """Per-sample terms of a run of n samples.

    ``increment`` (n, K): each sample's log-likelihood per class (given the previous samples,
    for the filter), in nats; ``moments`` (n, K, 2): mean and second moment of each class's
    phase posterior; ``grid_posterior`` (n, K, n_phase) on the library's grid, or None when
    not asked for.
    """

    increment: np.ndarray
    moments: np.ndarray
    grid_posterior: np.ndarray | None


@dataclass(frozen=True, eq=False)
class Evidence:
    """The per-sample terms of recognition for a set of classes, precomputed once.

    Attributes:
        labels: Class labels, length n_classes.
        log_prior: Log prior probability of each class, shape (n_classes,).
        phase_grid: The phase grid, shape (n_phase,), in [0, 1].
        observation: Robust per-sample densities on the grid and at given phases.
        phase_prior: p(phase | t) of every class on the grid.
        phase_filter: The timing filters of method "filter".
        max_log_odds: The reported posterior of a class is at least ``exp(-max_log_odds)``
            times the best class's.
    """

    labels: tuple[str, ...]
    log_prior: np.ndarray
    phase_grid: np.ndarray
    observation: ObservationModel
    phase_prior: PhasePrior
    phase_filter: PhaseFilter
    max_log_odds: float

    @functools.cached_property
    def _quadrature(self) -> PhaseQuadrature:
        return PhaseQuadrature(self.phase_grid)

    @property
    def n_classes(self) -> int:
        """Number of classes."""
        return len(self.labels)

    @property
    def max_sample_log_odds(self) -> float:
        """Largest change of the log-odds of two classes one sample can cause, in nats.

        Every density of every method lies between the outlier floor and the largest Gaussian
        peak on its grid (see :class:`ObservationModel`).
        """
        filt = self.phase_filter.emission.max_sample_log_odds
        return max(self.observation.max_sample_log_odds, filt)

    @property
    def n_dims(self) -> int:
        """Number of dimensions of a sample."""
        return int(self.observation.n_dims)

    def integral(self, t: np.ndarray, y: np.ndarray, any_missing: bool, grid: bool) -> Terms:
        """Eq. 9-10: each sample's likelihood integrated over p(phase | t) on the grid.

        Only the grid points within ``phase_prior.half_width`` deviations of each class's
        p(phase | t) enter (see :mod:`~phasemp.recognition.phase_prior` for the bound): samples
        whose classes all need less than half the grid are evaluated on windows of the grid,
        grouped by how many points they need; the others on the whole grid, by broadcasting
        (cheaper there than gathering). Which is which is decided first from a bound on the
        points needed (:meth:`PhasePrior.most_points`), so that a sample bound for the whole
        grid costs no search. Blocks of ``_BLOCK`` samples keep the arrays in cache.

        Args:
            t: Times, shape (n,), in [s] since t0.
            y: Samples, shape (n, n_dims); NaN entries missing.
            any_missing: Whether y may hold NaN.
            grid: Whether to return the phase posteriors on the whole grid.
        """
        if len(t) == 1:
            return self._integral_one(t, y, any_missing, grid)
        prior = self.phase_prior
        mean, std = prior.moments(t)
        windowed = prior.most_points(std) <= self._largest_window  # else the whole grid
        n, k = len(t), self.n_classes
        sizes = np.full(n, prior.n_phase)
        lo = np.zeros((n, k), dtype=np.intp)
        small = np.flatnonzero(windowed)
        if len(small):
            lo[small], width = prior.widths(mean[small], std[small])
            sizes[small] = self._window_sizes[np.maximum.reduce(width, axis=1)]
        inc, moments = np.empty((n, k)), np.empty((n, k, 2))
        post = np.zeros((n, k, prior.n_phase)) if grid else None
        for w in np.unique(sizes).tolist():
            rows = np.flatnonzero(sizes == w)
            for start in range(0, len(rows), _BLOCK):
                r = rows[start : start + _BLOCK]
                parts = self._block(w, y[r], lo[r], mean[r], std[r], any_missing, grid)
                inc[r], moments[r] = parts[0], parts[1]
                if post is not None:
                    post[r] = parts[2]
        return Terms(inc, moments, post)

    def _integral_one(self, t: np.ndarray, y: np.ndarray, any_missing: bool, grid: bool) -> Terms:
        """:meth:`integral` of one sample (a stream's update): no grouping, no copies.

        The same decision and the same arithmetic as a row of the vectorised path, with the
        bound on the points needed on a float.
        """
        prior = self.phase_prior
        mean, std = prior.moments(t)
        if prior.most_points_one(std[0]) > self._largest_window:
            return Terms(*self._on_grid(y, mean, std, any_missing, grid))
        lo, width = prior.widths(mean, std)
        size = int(self._window_sizes[int(np.maximum.reduce(width, axis=None))])
        return Terms(*self._block(size, y, lo, mean, std, any_missing, grid))

    def _block(
        self,
        width: int,
        y: np.ndarray,
        lo: np.ndarray,
        mean: np.ndarray,
        std: np.ndarray,
        any_missing: bool,
        grid: bool,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The integral of a block of samples on windows of ``width`` points (or the grid)."""
        if width == self.phase_prior.n_phase:
            return self._on_grid(y, mean, std, any_missing, grid)
        return self._on_window(y, lo, width, mean, std, any_missing, grid)

    def _on_grid(
        self, y: np.ndarray, mean: np.ndarray, std: np.ndarray, any_missing: bool, grid: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The integral on the whole grid, laid out (sample, class, grid point).

        The arrays are updated in place, and the weights' sum and their first two moments over
        the grid come from one matrix product with the columns 1, phase, phase^2. The
        exponents of each (sample, class) are shifted by :meth:`_grid_top`.
        """
        joint = self.observation.log_density_grid(y, any_missing)  # (n, K, J)
        log_w, log_norm = self._quadrature.log_weights(mean, std)
        joint += log_w
        top = self._grid_top(joint, log_norm)
        joint -= top[..., None]
        e = np.exp(np.maximum(joint, EXP_FLOOR, out=joint), out=joint)
        sums = (e.reshape(-1, e.shape[2]) @ self._quadrature.powers.T).reshape(*top.shape, 3)
        total = sums[..., 0]
        moments = sums[..., 1:] / total[..., None]
        post = e / total[..., None] if grid else None
        return np.log(total) + top - log_norm, moments, post

    def _grid_top(self, joint: np.ndarray, log_norm: np.ndarray) -> np.ndarray:
        """The shift of the exponents ``joint`` (n, K, J) of each (sample, class), (n, K).

        ``log_norm + peak`` (the log-sum of the weights plus the largest log-density on the
        grid) where the outlier floor holds the densities within ``max_sample_log_odds`` of
        the peak: no exponent is then above 0 (each log-weight is below its log-sum) and the
        largest is above ``-(max_sample_log_odds + log n_phase)``, far from the floor of exp
        (a sample with missing values, held to the full sample's peak, moves that bound by the
        log-deviations and log-widths of what is missing). It spares the reduction over the
        grid: 3.7 us of the 62 us of one sample's integral on 30 classes. Without such a floor,
        the largest exponent itself.
        """
        if self._peak is None:
            return np.maximum.reduce(joint, axis=2)
        return log_norm + self._peak

    @functools.cached_property
    def _peak(self) -> float | None:
        """The largest log-density on the grid, if it may shift the exponents (else None)."""
        obs = self.observation
        if not obs.max_sample_log_odds + np.log(len(self.phase_grid)) < _SHIFT_MARGIN:
            return None
        return obs.table(np.ones(self.n_dims, dtype=bool)).peak

    @functools.cached_property
    def _window_sizes(self) -> np.ndarray:
        """Window width by number of points needed, shape (n_phase + 1,)."""
        return _window_sizes(self.phase_prior.n_phase)

    @functools.cached_property
    def _largest_window(self) -> int:
        """The most points a window has (more: the whole grid); 0 on a grid too short."""
        sizes = self._window_sizes
        return int(sizes[sizes < len(self.phase_grid)].max(initial=0))

    def _on_window(
        self,
        y: np.ndarray,
        lo: np.ndarray,
        width: int,
        mean: np.ndarray,
        std: np.ndarray,
        any_missing: bool,
        grid: bool,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The integral on a window of ``width`` grid points per (sample, class)."""
        prior = self.phase_prior
        index = prior.window(lo, width)
        joint = self.observation.log_density(y, index, any_missing)
        log_w, log_norm = prior.log_weights(index, mean, std)
        joint += log_w
        top = np.maximum.reduce(joint, axis=2)
        e = np.exp(np.maximum(joint - top[..., None], EXP_FLOOR))
        total = np.add.reduce(e, axis=2)
        e /= total[..., None]
        post = None
        if grid:
            post = np.zeros(e.shape[:2] + (prior.n_phase,))
            np.put_along_axis(post, index, e, axis=2)
        return np.log(total) + top - log_norm, _moments(e, self.phase_grid[index]), post

    def at_estimates(
        self, t: np.ndarray, y: np.ndarray, est: np.ndarray, any_missing: bool, grid: bool
    ) -> Terms:
        """Eq. 11 at each finite estimate; the integral (Eq. 9) where there is none.

        Args:
            t: Times, shape (n,), in [s] since t0.
            y: Samples, shape (n, n_dims); NaN entries missing.
            est: Phase estimates, shape (n,), in [0, 1], or NaN / inf for none.
            any_missing: Whether y may hold NaN.
            grid: Whether to return the phase posteriors on the whole grid.
        """
        if len(est) == 1:  # a stream's update: the test on a float
            if math.isfinite(float(est[0])):
                return self._at(est, y, any_missing, grid)
            return self.integral(t, y, any_missing, grid)
        at = np.isfinite(est)
        if not np.logical_or.reduce(at):
            return self.integral(t, y, any_missing, grid)
        if np.logical_and.reduce(at):
            return self._at(est, y, any_missing, grid)
        first = self._at(est[at], y[at], any_missing, grid)
        rest = self.integral(t[~at], y[~at], any_missing, grid)

        def merged(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            both = np.empty((len(t), *a.shape[1:]))
            both[at], both[~at] = a, b
            return both

        post = None
        if first.grid_posterior is not None and rest.grid_posterior is not None:
            post = merged(first.grid_posterior, rest.grid_posterior)
        return Terms(
            merged(first.increment, rest.increment), merged(first.moments, rest.moments), post
        )

    def _at(self, est: np.ndarray, y: np.ndarray, any_missing: bool, grid: bool) -> Terms:
        """Every sample at its estimate: the mass split onto the estimate's grid neighbours.

        The second moment of that split mass is phase^2 interpolated linearly between the two
        neighbours, which ``np.interp`` computes: 0.7 us against 4.8 us for the neighbours
        and the interpolation by hand at one estimate, 5.0 us against 13.8 us at 401 (minima
        of 7 runs of 20000; they agree to 4e-18).
        """
        inc = self.observation.log_density_at(est, y, any_missing)
        moments = np.empty((len(est), self.n_classes, 2))
        moments[..., 0] = est[:, None]
        moments[..., 1] = np.interp(est, self.phase_grid, self._quadrature.powers[2])[:, None]
        post = None
        if grid:
            post = np.empty((len(est), self.n_classes, len(self.phase_grid)))
            post[...] = spread(est, self.phase_grid)[:, None, :]
        return Terms(inc, moments, post)


def _moments(weights: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Mean and second moment of phases under normalised weights over the last axis."""
    first = np.add.reduce(weights * phase, axis=-1)
    return np.stack([first, np.add.reduce(weights * phase * phase, axis=-1)], axis=-1)


def _window_sizes(n_phase: int) -> np.ndarray:
    """Window width for each number of points needed, 0 to n_phase, shape (n_phase + 1,).

    Rounded up to a power of two (at least ``_MIN_WINDOW``), or the whole grid where that
    exceeds half of it.
    """
    need = np.maximum(np.arange(n_phase + 1), _MIN_WINDOW)
    size = 2 ** np.ceil(np.log2(need)).astype(int)
    size[size > n_phase // 2] = n_phase
    return size
