"""Gaussian log-densities from precomputed whitening factors, elementwise per sample.

The densities of recognition (paper Eq. 9-11) are those of small Gaussians, ``N(y; mean, cov)``
with ``n_dims`` of 1 to a few, evaluated for many samples, classes and phases at once. Two
layouts serve them:

- :class:`GaussianTable`: the mean, the whitening factor ``sqrt(1/2) L^-1`` (``L L^T = cov``) and
  the normaliser of every (grid point, class), stacked into one array, so that evaluating any
  batch of (sample, class, position) triples is one gather and a handful of elementwise
  operations. Between grid points every one of them is interpolated linearly, so the
  log-density is second-order accurate in the grid step; the table lays those out one row per
  cell for the compiled loop that evaluates them
  (:func:`~phasemp.recognition.cell_kernels.cell_log_density`).
- :func:`log_normal_pairs`: moments given per sample (the covariance as its lower-triangle
  pairs), factorised by explicit formulas up to ``_EXPLICIT_DIMS`` dimensions.

Nothing here calls BLAS: every sum is an elementwise reduction, so a batch of samples and the
same samples one at a time give the same bits, and a loaded machine's threaded BLAS is never
involved.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from phasemp.recognition.cell_kernels import cells_log_density

__all__ = ["GaussianTable", "log_normal_pairs", "pair_index"]

_LOG_2PI = float(np.log(2.0 * np.pi))
_EXPLICIT_DIMS = 4  # most observed dimensions factorised by explicit formulas


def pair_index(i: int, j: int) -> int:
    """Index of the entry (i, j), i >= j, of a lower triangle stored row after row."""
    return i * (i + 1) // 2 + j


@dataclass(frozen=True)
class GaussianTable:
    """Whitening factors of Gaussians on a grid, per class, for the observed dimensions ``dims``.

    ``table[p, g * n_classes + k]`` holds, for grid point g of class k, parameter p: the mean
    of the observed dimensions (``n_obs`` entries), the lower triangle of ``sqrt(1/2) L^-1``
    row after row, and ``-log det L - n_obs/2 log(2 pi)``; shape (n_params, n_grid *
    n_classes). Parameter first, so that each one gathered is a contiguous array.
    """

    dims: np.ndarray
    table: np.ndarray
    n_classes: int

    @classmethod
    def from_moments(cls, obs: np.ndarray, mean: np.ndarray, cov: np.ndarray) -> GaussianTable:
        """Factors of the marginals over the observed dimensions.

        Args:
            obs: Which dimensions are observed, bool shape (n_dims,).
            mean: Means, shape (n_classes, n_grid, n_dims).
            cov: Covariances, shape (n_classes, n_grid, n_dims, n_dims), positive definite.

        Returns:
            The table.
        """
        idx = np.flatnonzero(obs)
        m = len(idx)
        chol = np.linalg.cholesky(cov[..., idx[:, None], idx[None, :]])
        white = np.sqrt(0.5) * np.linalg.inv(chol)
        rows, cols = np.tril_indices(m)
        log_norm = -np.log(np.diagonal(chol, axis1=-2, axis2=-1)).sum(axis=-1) - 0.5 * m * _LOG_2PI
        parts = [mean[..., idx], white[..., rows, cols], log_norm[..., None]]
        table = np.concatenate(parts, axis=-1)  # (K, G, P)
        flat = np.moveaxis(table, (0, 1, 2), (2, 1, 0)).reshape(table.shape[2], -1)
        return cls(dims=idx, table=np.ascontiguousarray(flat), n_classes=table.shape[0])

    @property
    def n_grid(self) -> int:
        """Number of grid points."""
        return int(self.table.shape[1] // self.n_classes)

    @property
    def peak(self) -> float:
        """The largest log-density any class reaches on the grid (at its mean)."""
        return float(self.table[-1].max())

    def log_density(
        self, y: np.ndarray, position: np.ndarray, classes: np.ndarray | None = None
    ) -> np.ndarray:
        """Log-densities of samples at (fractional) grid positions, per class.

        Args:
            y: Samples, shape (n, n_dims) (only ``dims`` are read).
            position: Grid positions, shape (n, ...), in [0, n_grid - 1]; integers pick grid
                points; between grid points the mean, the whitening factor and the normaliser
                are interpolated linearly. (The nearer point's factor, first-order accurate,
                erred by 0.02 nats a sample on the bundled reaching models at 101 points, up to
                0.3, where a narrow covariance changes by a few percent from one point to the
                next; interpolated, 0.003, and four times less at each halving of the step.)
            classes: Class of each position, an integer array broadcastable to ``position``;
                default ``arange(n_classes)`` along axis 1 of a (n, n_classes, m) position.

        Returns:
            The shape of ``position``.
        """
        n_classes = self.n_classes
        k = np.arange(n_classes)[None, :, None] if classes is None else classes
        if position.dtype.kind in "iu":
            gathered = np.take(self.table, position * n_classes + k, axis=1)
            shape = (len(y), *(1,) * (position.ndim - 1))
            return _whitened([y[:, d].reshape(shape) for d in self.dims], list(gathered))
        lo = np.minimum(position.astype(np.intp), self.n_grid - 2)
        return self.log_density_cells(y, lo + k * (self.n_grid - 1), position - lo)

    def log_density_cells(self, y: np.ndarray, cell: np.ndarray, frac: np.ndarray) -> np.ndarray:
        """Log-densities of samples inside grid cells, every parameter interpolated linearly.

        Args:
            y: Samples, shape (n, n_dims) (only ``dims`` are read).
            cell: Cell of each position, an integer array of shape (n, ...): ``k (n_grid - 1) +
                j`` for the cell from grid point j to j + 1 of class k.
            frac: Where in its cell each position lies, same shape, in [0, 1] (of the cell's
                width; 0 at grid point j).

        Returns:
            The shape of ``cell``.
        """
        obs = np.ascontiguousarray(y[:, self.dims], dtype=float)
        n = len(y)
        flat_cell = np.ascontiguousarray(cell.reshape(n, -1), dtype=np.intp)
        flat_frac = np.ascontiguousarray(frac.reshape(n, -1), dtype=float)
        return cells_log_density(self.cell_rows, flat_cell, flat_frac, obs).reshape(cell.shape)

    @functools.cached_property
    def cell_rows(self) -> np.ndarray:
        """Each cell's parameters at its lower point, then their steps to the upper one.

        Shape ((n_grid - 1) n_classes, 2 n_params), class after class (row ``k (n_grid - 1) +
        j``: cell j of class k), so that one position reads one contiguous row (see
        :func:`~phasemp.recognition.cell_kernels.cell_log_density`).
        """
        p, g, k = len(self.table), self.n_grid, self.n_classes
        grid = self.table.reshape(p, g, k)
        both = np.concatenate([grid[:, :-1], grid[:, 1:] - grid[:, :-1]])  # (2p, g - 1, k)
        return np.ascontiguousarray(np.transpose(both, (2, 1, 0))).reshape(-1, 2 * p)

    def log_density_grid(self, y: np.ndarray) -> np.ndarray:
        """Log-densities of samples at every grid point of every class, (n, n_classes, n_grid).

        Args:
            y: Samples, shape (n, n_dims) (only ``dims`` are read).
        """
        out = _whitened([y[:, d, None] for d in self.dims], self._grid_params)
        return out.reshape(len(y), self.n_classes, self.n_grid)

    @functools.cached_property
    def _grid_params(self) -> list[np.ndarray]:
        """The parameters laid out (1, n_classes * n_grid), class after class.

        Against samples as a column, every operation then runs along rows of
        n_classes * n_grid contiguous entries (on 30 classes and 101 grid points, 0.6 of the
        time of a (n_grid, n, n_classes) layout, measured in one run).
        """
        shape = (self.n_grid, self.n_classes)
        return [np.ascontiguousarray(p.reshape(shape).T).reshape(1, -1) for p in self.table]


def _whitened(y: list[np.ndarray], params: list[np.ndarray]) -> np.ndarray:
    """``log N`` from the factors: y[b] broadcast against the parameter arrays (see the table).

    In place after the residuals: ``m + 3`` arrays of the broadcast shape in all, for ``m``
    observed dimensions.
    """
    m = len(y)
    r = [np.subtract(y[b], params[b]) for b in range(m)]
    z, part, out = np.empty_like(r[0]), np.empty_like(r[0]), np.empty_like(r[0])
    w = m
    with np.errstate(over="ignore", invalid="ignore"):  # far samples: -inf, floored later
        for a in range(m):
            np.multiply(params[w], r[0], out=z)
            for b in range(1, a + 1):
                z += np.multiply(params[w + b], r[b], out=part)
            np.square(z, out=z)
            if a == 0:
                np.subtract(params[-1], z, out=out)
            else:
                out -= z
            w += a + 1
    return out


def log_normal_pairs(resid: np.ndarray, cov: np.ndarray, dims: Sequence[int]) -> np.ndarray:
    """``log N(resid; 0, cov)`` of the dimensions ``dims`` (increasing), elementwise per batch.

    Args:
        resid: Residuals, shape (n_dims, *batch).
        cov: Lower-triangle pairs of the covariances (see :func:`pair_index`), (n_pairs, *batch).
        dims: The dimensions to use (the marginal over them).

    Returns:
        shape (*batch).

    Up to ``_EXPLICIT_DIMS`` dimensions the Cholesky factor and the whitened residual come from
    explicit formulas (a handful of elementwise operations, far cheaper than LAPACK's call
    overhead for small matrices); above, from batched LAPACK.
    """
    m = len(dims)
    if m > _EXPLICIT_DIMS:
        full = cov[[[pair_index(max(a, b), min(a, b)) for b in dims] for a in dims]]
        factor = np.linalg.cholesky(np.moveaxis(full, (0, 1), (-2, -1)))
        white = np.linalg.solve(factor, np.moveaxis(resid[dims], 0, -1)[..., None])[..., 0]
        log_det = np.log(np.diagonal(factor, axis1=-2, axis2=-1)).sum(axis=-1)
        quad = np.add.reduce(white * white, axis=-1)
        return np.asarray(-0.5 * quad - log_det - 0.5 * m * _LOG_2PI)
    chol: dict[tuple[int, int], np.ndarray] = {}  # Cholesky-Banachiewicz, row after row
    z: list[np.ndarray] = []  # chol^-1 resid, by forward substitution
    for i in range(m):
        for j in range(i + 1):
            s = cov[pair_index(dims[i], dims[j])]
            for k in range(j):
                s = s - chol[i, k] * chol[j, k]
            chol[i, j] = np.sqrt(s) if i == j else s / chol[j, j]
        s = resid[dims[i]]
        for k in range(i):
            s = s - chol[i, k] * z[k]
        z.append(s / chol[i, i])
    with np.errstate(over="ignore", invalid="ignore"):  # far samples: -inf, floored later
        quad, log_det = z[0] * z[0], np.log(chol[0, 0])
        for i in range(1, m):
            quad, log_det = quad + z[i] * z[i], log_det + np.log(chol[i, i])
        return np.asarray(-0.5 * quad - log_det - 0.5 * m * _LOG_2PI)
