"""Per-sample log-densities of a library of ProMPs (the terms of paper Eq. 9-11), made robust.

For class k at phase ``phase`` the density of one sample is
``N(y; Psi(phase) mean_w_k, Psi(phase) cov_w_k Psi(phase)^T + cov_y_k)``. On a grid of phases
per class its mean and whitening factor are computed once
(:class:`~phasemp.recognition.whitening.GaussianTable`), and any batch of (sample, class, grid
position) triples costs one gather and a handful of elementwise operations; at a phase of its
own per sample (Eq. 11) the moments come from the weight distributions laid out per pair of
dimensions (one feature evaluation per basis). Missing dimensions (NaN) are marginalised: the
density of the observed dimensions is their marginal, whose factors are computed once per
pattern of observed dimensions; a sample with nothing observed has log-density 0.

Robustness (docs/design.md, "Movement recognition"): every density is floored at that of an
outlier, ``eps * U(y)``, ``U`` the uniform density over a box that holds every class's mean
+- 5 standard deviations at every phase (extended as a constant outside it). This is the lower
envelope of the mixture ``(1 - eps) N + eps U`` (a sample is a sensor glitch with probability
``eps``; within log 2 of it), and it bounds what one sample can say: no state's density is
below ``eps U``, none above the largest Gaussian peak, so one sample moves the log-odds of two
classes by at most :attr:`ObservationModel.max_sample_log_odds` nats, and a glitch that no class
explains leaves every posterior where it was.

Every operation is per sample, so a batch of samples and the same samples one at a time give
the same numbers (the streaming recogniser relies on this): on the grid to the bit, at a phase
of its own (a matrix product with the features) to rounding.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from phasemp.errors import InvalidParameterError
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.promp import ProMP
from phasemp.recognition.whitening import GaussianTable, log_normal_pairs

__all__ = ["EXP_FLOOR", "ObservationModel", "logsumexp"]

_BOX_SIGMAS = 5.0  # the outlier box holds every mean +- this many standard deviations

EXP_FLOOR = -700.0
"""Exponents are floored here before ``np.exp``: below about -708 its results are subnormal,
and numpy's exp of an array was 17 times slower on such arguments (measured on 3030 values);
``exp(-700)`` is below 1e-304 of the largest term of any sum it enters."""


def logsumexp(x: np.ndarray, axis: int = 0) -> np.ndarray:
    """``log(sum(exp(x), axis))`` without overflow; entries may be -inf (not all of a slice)."""
    top = np.maximum.reduce(x, axis=axis, keepdims=True)
    with np.errstate(divide="ignore"):
        out = np.log(np.add.reduce(np.exp(x - top), axis=axis)) + np.squeeze(top, axis=axis)
    return np.asarray(out)


@dataclass(frozen=True)
class _BasisGroup:
    """Classes that share a basis, laid out for :meth:`ObservationModel._moments_at`.

    ``classes`` (k_g,) their indices; ``mean_w`` (nb, d * k_g), the means' weights as columns,
    dimension-major; ``quadratic`` (nb (nb + 1) / 2, n_pairs * k_g), the cov_w blocks of the
    lower-triangle pairs of dimensions as columns over the products ``Phi_i Phi_j``, ``i <= j``
    (``upper``: those ``i`` and ``j``), so that one matrix product with the products gives
    ``Phi^T cov_w_block Phi`` of every pair and class; ``cov_y`` those entries of cov_y,
    (n_pairs, 1, k_g).
    """

    basis: GaussianBasis
    classes: np.ndarray
    mean_w: np.ndarray
    quadratic: np.ndarray
    upper: tuple[np.ndarray, np.ndarray]
    cov_y: np.ndarray


class ObservationModel:
    """Robust log-densities of samples under every model of a library.

    Args:
        models: Fitted ProMPs with the same ``n_dims_``, one per class.
        grids: Phases of the grid of each class, shape (n_classes, n_grid), in [0, 1].
        outlier_probability: ``eps``, the probability that a sample is an outlier, in [0, 1);
            0 turns the floor off.
        outlier_box: Lower and upper corner of the outlier box, shape (2, n_dims), in units of
            y; default: every class's mean +- 5 standard deviations on ``grids``.

    Attributes:
        grids: shape (n_classes, n_grid).
        means: ``Psi_j mean_w``, shape (n_classes, n_grid, n_dims).
        covs: ``Psi_j cov_w Psi_j^T + cov_y``, shape (n_classes, n_grid, n_dims, n_dims).
        chol: Lower Cholesky factors of ``covs``, same shape.
        outlier_box: shape (2, n_dims).
        max_sample_log_odds: Largest change of the log-odds of two classes one fully observed
            sample can cause, in nats (inf without the floor).
    """

    def __init__(
        self,
        models: Sequence[ProMP],
        grids: np.ndarray,
        outlier_probability: float = 1e-3,
        outlier_box: np.ndarray | None = None,
    ) -> None:
        self.models = tuple(models)
        self.grids = np.asarray(grids, dtype=float)
        self.n_dims = int(self.models[0].n_dims_)
        pairs = zip(self.models, self.grids, strict=True)
        moments = [(m.mean(g), m.cov(g, observation_noise=True)) for m, g in pairs]
        self.means = np.stack([mean for mean, _ in moments])
        self.covs = np.stack([cov for _, cov in moments])
        try:
            self.chol = np.linalg.cholesky(self.covs)
        except np.linalg.LinAlgError:
            bad = int(np.flatnonzero(np.any(np.linalg.eigvalsh(self.covs) <= 0, axis=-1))[0])
            raise InvalidParameterError(
                "expected each model's Psi cov_w Psi^T + cov_y positive definite on the grid, "
                f"got a singular one in class {bad // self.n_grid}"
            ) from None
        if outlier_box is None:
            sd = np.sqrt(np.diagonal(self.covs, axis1=-2, axis2=-1))
            low = (self.means - _BOX_SIGMAS * sd).min(axis=(0, 1))
            high = (self.means + _BOX_SIGMAS * sd).max(axis=(0, 1))
            outlier_box = np.stack([low, high])
        self.outlier_box = np.asarray(outlier_box, dtype=float)
        self.outlier_probability = float(outlier_probability)
        with np.errstate(divide="ignore"):
            self._log_eps = np.log(self.outlier_probability)
        width = self.outlier_box[1] - self.outlier_box[0]
        self._log_width = np.log(np.maximum(width, np.finfo(float).tiny))
        self._log_floor_all = float(self._log_eps - self._log_width.sum())
        self._tables: dict[bytes, GaussianTable] = {}
        self._all = np.ones(self.n_dims, dtype=bool)
        self._pairs = [(i, j) for i in range(self.n_dims) for j in range(i + 1)]
        self._groups = self._basis_groups()
        peak = self.table(self._all).peak
        self.max_sample_log_odds = float(peak - self._log_eps + self._log_width.sum())

    @property
    def n_classes(self) -> int:
        """Number of classes."""
        return len(self.models)

    @property
    def n_grid(self) -> int:
        """Number of grid points of each class."""
        return int(self.grids.shape[1])

    def table(self, obs: np.ndarray) -> GaussianTable:
        """The whitening factors of the marginal over the observed dimensions ``obs``."""
        key = obs.tobytes()
        found = self._tables.get(key)
        if found is None:  # threads racing here compute equal factors; setdefault keeps one
            table = GaussianTable.from_moments(obs, self.means, self.covs)
            found = self._tables.setdefault(key, table)
        return found

    def __getstate__(self) -> dict[str, Any]:
        """The arrays, without the factors cached per pattern of missing entries."""
        return {**self.__dict__, "_tables": {}}

    def log_outlier(self, y: np.ndarray, any_missing: bool = True) -> np.ndarray:
        """``log(eps U)`` of the observed dimensions of each sample, shape (n,) (-inf: no floor).

        ``any_missing=False`` promises that y has no NaN.
        """
        if not any_missing:
            return np.full(len(y), self._log_floor_all)
        return np.asarray(self._log_eps - np.where(np.isnan(y), 0.0, self._log_width).sum(axis=1))

    def log_density(
        self,
        y: np.ndarray,
        position: np.ndarray,
        any_missing: bool = True,
        classes: np.ndarray | None = None,
    ) -> np.ndarray:
        """Floored log-density of each sample under each class at grid positions.

        Args:
            y: Samples, shape (n, n_dims); NaN marks a missing value.
            position: Positions on the classes' grids, shape (n, n_classes, m) (or (n, ...)
                with ``classes``), in [0, n_grid - 1] (integers: grid points; fractions: see
                :meth:`GaussianTable.log_density`).
            any_missing: False promises that y has no NaN (skips the search for patterns).
            classes: Class of each position, broadcastable to ``position`` (see
                :meth:`GaussianTable.log_density`).

        Returns:
            The shape of ``position``; 0 for a sample with nothing observed.
        """

        def density(table: GaussianTable, rows: slice | np.ndarray) -> np.ndarray:
            return table.log_density(y[rows], position[rows], classes)

        return self._robust(y, position.shape, any_missing, density)

    def _robust(
        self,
        y: np.ndarray,
        shape: tuple[int, ...],
        any_missing: bool,
        density: Callable[[GaussianTable, slice | np.ndarray], np.ndarray],
    ) -> np.ndarray:
        """``density(table, rows)`` of the rows of each pattern of observed dimensions, floored."""
        floor = self.log_outlier(y, any_missing).reshape(len(y), *(1,) * (len(shape) - 1))
        if not any_missing:
            out = density(self.table(self._all), slice(None))
            return np.maximum(out, floor, out=out)
        out = np.zeros(shape)
        for obs, rows in _patterns(y):
            out[rows] = density(self.table(obs), rows)
        return _floored(out, floor, y)

    def log_density_grid(self, y: np.ndarray, any_missing: bool = True) -> np.ndarray:
        """Floored log-density of each sample at every grid point of every class.

        Args:
            y: Samples, shape (n, n_dims); NaN marks a missing value.
            any_missing: False promises that y has no NaN (skips the search for patterns).

        Returns:
            shape (n, n_classes, n_grid); 0 for a sample with nothing observed.
        """
        if not any_missing:
            out = self.table(self._all).log_density_grid(y)
            return np.maximum(out, self._log_floor_all, out=out)
        out = np.zeros((len(y), self.n_classes, self.n_grid))
        for obs, rows in _patterns(y):
            out[rows] = self.table(obs).log_density_grid(y[rows])
        return _floored(out, self.log_outlier(y)[:, None, None], y)

    def log_density_at(
        self, phase: np.ndarray, y: np.ndarray, any_missing: bool = True
    ) -> np.ndarray:
        """Floored log-density of each sample under each class at its own phase (Eq. 11).

        Args:
            phase: One phase per sample, shape (n,), in [0, 1].
            y: Samples, shape (n, n_dims); NaN marks a missing value.
            any_missing: False promises that y has no NaN (skips the search for patterns).

        Returns:
            shape (n, n_classes); 0 for a sample with nothing observed.
        """
        mean, cov = self._moments_at(phase)
        resid = y.T[:, :, None] - mean  # (n_dims, n, K)
        if not any_missing:
            out = log_normal_pairs(resid, cov, range(self.n_dims))
            return np.maximum(out, self._log_floor_all, out=out)
        out = np.zeros((len(y), self.n_classes))
        for obs, rows in _patterns(y):
            dims = np.flatnonzero(obs).tolist()
            out[rows] = log_normal_pairs(resid[:, rows], cov[:, rows], dims)
        return _floored(out, self.log_outlier(y)[:, None], y)

    def _moments_at(self, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means (n_dims, n, K) and covariance pairs (n_pairs, n, K) of a sample at each phase.

        The pairs are the lower triangle ``(i, j)``, ``i >= j``, in row order. Classes with the
        same basis share one feature evaluation and two matrix products (whose rows agree with
        the same rows computed alone to rounding, not to the bit).
        """
        if len(self._groups) == 1:
            return self._group_moments(self._groups[0], phase)
        n, k = len(phase), self.n_classes
        mean, cov = np.empty((self.n_dims, n, k)), np.empty((len(self._pairs), n, k))
        for g in self._groups:
            mean[:, :, g.classes], cov[:, :, g.classes] = self._group_moments(g, phase)
        return mean, cov

    @staticmethod
    def _group_moments(g: _BasisGroup, phase: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_moments_at` of the classes of one group, (d, n, k_g) and (n_pairs, n, k_g).

        Two matrix products: ``Phi mean_w``, and the products ``Phi_i Phi_j`` (``i <= j``)
        with the blocks' symmetric parts (off the diagonal twice) for ``Phi^T cov_w_block Phi``.
        On 30 classes of 2-D with 15 basis functions, against ``cov_w_block Phi`` by one product
        and ``Phi^T`` of it elementwise, timed in alternation on one BLAS thread: a 401-sample
        batch 0.65 ms against 3.2 ms, one sample 13.3 us against 16.9 us (elementwise products
        over (pair, sample, class, basis, basis) had taken 44 ms and 58 us); they agree to
        1e-17 absolute.
        """
        f = g.basis.features_at(phase)  # Phi (Eq. 2), (n, nb)
        n, k = len(f), len(g.classes)
        mean = (f @ g.mean_w).reshape(n, -1, k)  # (n, d, k_g)
        products = f[:, g.upper[0]] * f[:, g.upper[1]]  # (n, nb (nb + 1) / 2)
        cov = (products @ g.quadratic).reshape(n, -1, k)  # (n, n_pairs, k_g)
        cov = np.transpose(cov, (1, 0, 2)) + g.cov_y
        return np.transpose(mean, (1, 0, 2)), cov

    def _basis_groups(self) -> list[_BasisGroup]:
        """Classes grouped by basis, with their weight distributions stacked."""
        keys: dict[tuple[int, float], list[int]] = {}
        for i, m in enumerate(self.models):
            keys.setdefault((m.basis.n_basis, m.basis.width), []).append(i)
        d = self.n_dims
        rows, cols = np.array(self._pairs).T
        groups = []
        for (nb, _), idx in keys.items():
            ms = [self.models[i] for i in idx]
            mean_w = np.stack([m.mean_w_.reshape(d, nb) for m in ms], axis=1)  # (d, k_g, nb)
            blocks = np.stack([m.cov_w_.reshape(d, nb, d, nb)[rows, :, cols] for m in ms], 1)
            up, low = np.triu_indices(nb)  # blocks (n_pairs, k_g, nb, nb): both their entries
            twice = np.where(up == low, 1.0, 2.0)
            quadratic = twice * 0.5 * (blocks[..., up, low] + blocks[..., low, up])
            cov_y = np.stack([m.cov_y_[rows, cols] for m in ms], axis=1)  # (n_pairs, k_g)
            groups.append(
                _BasisGroup(
                    basis=ms[0].basis,
                    classes=np.array(idx),
                    mean_w=np.ascontiguousarray(mean_w.reshape(-1, nb).T),
                    quadratic=np.ascontiguousarray(quadratic.reshape(-1, up.size).T),
                    upper=(up, low),
                    cov_y=np.ascontiguousarray(cov_y[:, None]),
                )
            )
        return groups


def _floored(out: np.ndarray, floor: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``out`` floored, except the rows of samples with nothing observed (which stay 0)."""
    seen = ~np.logical_and.reduce(np.isnan(y), axis=1)
    floor = np.where(seen.reshape((-1,) + (1,) * (out.ndim - 1)), floor, 0.0)
    return np.maximum(out, floor, out=out)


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
