"""Per-sample log-densities of a library of ProMPs (the terms of paper Eq. 9-11).

For class k and grid phase j the density of one sample is
``N(y; Psi_j mean_w_k, Psi_j cov_w_k Psi_j^T + cov_y_k)``. Its mean and the inverse of the
Cholesky factor of its covariance depend only on the grid, so they are computed once, and a batch
of samples is evaluated for every class and phase with a handful of elementwise array operations
(no Python loop over samples, classes or phases). Missing dimensions (NaN) are marginalised: the
density of the observed dimensions is their marginal Gaussian, whose factors are computed once per
pattern of observed dimensions; a sample with nothing observed has log-density 0.

Every operation is elementwise per sample, so a batch of samples and the same samples one at a
time give the same numbers (the streaming recogniser relies on this).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from phasemp.learning.promp import ProMP

__all__ = ["ObservationModel", "logsumexp"]

_LOG_2PI = float(np.log(2.0 * np.pi))


def logsumexp(x: np.ndarray, axis: int = -1) -> np.ndarray:
    """``log(sum(exp(x), axis))`` without overflow; entries may be -inf (not all of a slice)."""
    top = np.max(x, axis=axis, keepdims=True)
    with np.errstate(divide="ignore"):
        out = np.log(np.sum(np.exp(x - top), axis=axis)) + np.squeeze(top, axis=axis)
    return np.asarray(out)


@dataclass(frozen=True)
class _Factors:
    """Whitening of the observed dimensions ``obs``: arrays laid out dimension first.

    ``mean`` (n_obs, *batch), ``white`` (n_obs, n_obs, *batch) the inverse Cholesky factor
    (lower triangular), ``log_norm`` (*batch) ``-log det L - n_obs / 2 log(2 pi)``.
    """

    obs: np.ndarray
    mean: np.ndarray
    white: np.ndarray
    log_norm: np.ndarray


def _factors(obs: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> _Factors:
    """Factors of the marginal over ``obs`` (bool (n_dims,)); mean (*b, d), cov (*b, d, d)."""
    idx = np.flatnonzero(obs)
    sub = cov[..., idx[:, None], idx[None, :]]
    chol = np.linalg.cholesky(sub)
    white = np.linalg.inv(chol)
    log_norm = (
        -np.log(np.diagonal(chol, axis1=-2, axis2=-1)).sum(axis=-1) - 0.5 * len(idx) * _LOG_2PI
    )
    return _Factors(
        obs=obs,
        mean=np.ascontiguousarray(np.moveaxis(mean[..., idx], -1, 0)),
        white=np.ascontiguousarray(np.moveaxis(white, (-2, -1), (0, 1))),
        log_norm=log_norm,
    )


def _log_density(y_cols: list[np.ndarray], f: _Factors) -> np.ndarray:
    """``log N`` of the observed columns ``y_cols[b]`` (broadcastable to f.mean[b])."""
    r = [y_cols[b] - f.mean[b] for b in range(len(y_cols))]
    quad = np.zeros(np.broadcast_shapes(r[0].shape, f.log_norm.shape))
    for a in range(len(r)):
        z = f.white[a, 0] * r[0]
        for b in range(1, a + 1):
            z = z + f.white[a, b] * r[b]
        quad = quad + z * z
    return f.log_norm - 0.5 * quad


class ObservationModel:
    """Log-densities of samples under every model of a library.

    Args:
        models: Fitted ProMPs with the same ``n_dims_``, one per class.
        phase_grid: Increasing phases, shape (n_phase,), in [0, 1].

    Attributes:
        phase_grid: shape (n_phase,).
        means: ``Psi_j mean_w``, shape (n_classes, n_phase, n_dims).
        covs: ``Psi_j cov_w Psi_j^T + cov_y``, shape (n_classes, n_phase, n_dims, n_dims).
        chol: Lower Cholesky factors of ``covs``, same shape.
    """

    def __init__(self, models: Sequence[ProMP], phase_grid: np.ndarray) -> None:
        self.models = tuple(models)
        self.phase_grid = np.asarray(phase_grid, dtype=float)
        self.n_dims = self.models[0].n_dims_
        self.means = np.stack([m.mean(self.phase_grid) for m in self.models])
        self.covs = np.stack([m.cov(self.phase_grid, observation_noise=True) for m in models])
        self.chol = np.linalg.cholesky(self.covs)
        self._grid_cache: dict[bytes, _Factors] = {}
        cell = np.gradient(self.phase_grid)
        cell[0] = 0.5 * (self.phase_grid[1] - self.phase_grid[0])
        cell[-1] = 0.5 * (self.phase_grid[-1] - self.phase_grid[-2])
        self._log_cell = np.log(cell)
        dists = [m.phase_distribution_ for m in self.models]
        self._prior_grids = [(d.t_grid, d.mean_grid, d.std_grid) for d in dists]

    @property
    def n_classes(self) -> int:
        """Number of classes."""
        return len(self.models)

    def _grid_factors(self, obs: np.ndarray) -> _Factors:
        key = obs.tobytes()
        if key not in self._grid_cache:
            self._grid_cache[key] = _factors(obs, self.means, self.covs)
        return self._grid_cache[key]

    def log_density_grid(self, y: np.ndarray) -> np.ndarray:
        """Log-density of each sample under each class at each grid phase.

        Args:
            y: Samples, shape (n_steps, n_dims); NaN marks a missing value.

        Returns:
            shape (n_steps, n_classes, n_phase); 0 for a sample with nothing observed.
        """
        out = np.zeros((len(y), self.n_classes, len(self.phase_grid)))
        for obs, rows in _patterns(y):
            f = self._grid_factors(obs)
            cols = [y[rows, b, None, None] for b in np.flatnonzero(obs)]
            out[rows] = _log_density(cols, f)
        return out

    def log_density_at(self, phase: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Log-density of each sample under each class at its own phase (Eq. 11).

        Args:
            phase: One phase per sample, shape (n_steps,), in [0, 1].
            y: Samples, shape (n_steps, n_dims); NaN marks a missing value.

        Returns:
            shape (n_steps, n_classes); 0 for a sample with nothing observed.
        """
        mean, cov = self._moments_at(phase)
        out = np.zeros((len(y), self.n_classes))
        for obs, rows in _patterns(y):
            f = _factors(obs, mean[rows], cov[rows])
            cols = [y[rows, b, None] for b in np.flatnonzero(obs)]
            out[rows] = _log_density(cols, f)
        return out

    def _moments_at(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means (n, K, d) and covariances (n, K, d, d) of a sample at each phase.

        Written with elementwise products and sums over the last axis (no BLAS), so each row is
        computed the same way however many rows there are.
        """
        means, covs = [], []
        for m in self.models:
            feats = m.basis.features(phase)  # (n, nb)
            nb = feats.shape[1]
            mean_w = m.mean_w_.reshape(self.n_dims, nb)
            blocks = m.cov_w_.reshape(self.n_dims, nb, self.n_dims, nb)
            means.append((feats[:, None, :] * mean_w).sum(axis=-1))
            half = (feats[:, None, None, None, :] * blocks).sum(axis=-1)  # (n, d, nb, d)
            cov = (np.swapaxes(half, 2, 3) * feats[:, None, None, :]).sum(axis=-1)
            covs.append(0.5 * (cov + np.swapaxes(cov, 1, 2)) + m.cov_y_)
        return np.stack(means, axis=1), np.stack(covs, axis=1)

    def log_phase_prior(self, t: np.ndarray) -> np.ndarray:
        """Log of the quadrature weights of p(phase | t) of each class on the grid (Eq. 9).

        The same trapezoid-rule weights as :meth:`PhaseDistribution.weights`, computed in log
        space for all classes at once (no weight underflows to zero).

        Args:
            t: Times, shape (n_steps,), in [s].

        Returns:
            shape (n_steps, n_classes, n_phase); each (step, class) row log-sums to 0.
        """
        mu = np.stack([np.interp(t, tg, mg) for tg, mg, _ in self._prior_grids], axis=1)
        sd = np.stack([np.interp(t, tg, sg) for tg, _, sg in self._prior_grids], axis=1)
        lp = -0.5 * ((self.phase_grid - mu[..., None]) / sd[..., None]) ** 2 + self._log_cell
        return lp - logsumexp(lp)[..., None]


def _patterns(y: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Groups of rows by their pattern of observed dimensions, skipping fully missing rows."""
    obs = ~np.isnan(y)
    if obs.all():
        return [(obs[0], np.arange(len(y)))] if len(y) else []
    groups = []
    for pattern in np.unique(obs, axis=0):
        if pattern.any():
            groups.append((pattern, np.flatnonzero((obs == pattern).all(axis=1))))
    return groups
