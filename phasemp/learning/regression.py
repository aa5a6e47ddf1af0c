"""Weights of demonstrations under given phase profiles (ridge regression, paper Eq. 4).

Demonstrations of one set may differ in length; they are padded to a common length and masked,
so every operation below is vectorised over demonstrations. The samples are divided by a power
of two that brings their largest magnitude near 1: exact in floating point (away from subnormal
numbers), so fits in these units are the fits of the data, while values of 1e200 or 1e-200
neither overflow nor underflow when squared.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from phasemp.learning.basis import GaussianBasis

__all__ = ["NOISE_FLOOR", "PaddedDemonstrations", "WeightFit", "batch_features", "fit_weights"]

NOISE_FLOOR = 1e-9
"""Absolute floor on the observation noise's deviation, in the data's units (1 nm, 1 nrad)."""


@dataclass(frozen=True)
class PaddedDemonstrations:
    """A set of demonstrations padded to a common length.

    Attributes:
        t: Times, shape (n_demos, n_max), in [s]; padding repeats the last time.
        y: Samples divided by ``scale``, shape (n_demos, n_max, n_dims); padding repeats the
            last sample.
        ydot: Time derivatives of ``y`` (finite differences), shape (n_demos, n_max, n_dims),
            in units of y per [s].
        mask: True for real samples, shape (n_demos, n_max).
        counts: Number of real samples per demonstration, shape (n_demos,).
        scale: The power of two the samples were divided by (1 when they are all zero).
    """

    t: np.ndarray
    y: np.ndarray
    ydot: np.ndarray
    mask: np.ndarray
    counts: np.ndarray
    scale: float = 1.0

    @classmethod
    def from_arrays(
        cls, t_list: Sequence[np.ndarray], y_list: Sequence[np.ndarray]
    ) -> PaddedDemonstrations:
        """Pad validated arrays: ``t_list[i]`` (n_i,), ``y_list[i]`` (n_i, n_dims)."""
        counts = np.array([len(t) for t in t_list])
        n, n_max, n_dims = len(t_list), int(counts.max()), y_list[0].shape[1]
        top = max(float(np.abs(yi).max(initial=0.0)) for yi in y_list)
        exponent = int(np.clip(np.round(np.log2(top)), -1000, 1000)) if top > 0 else 0
        scale = float(np.ldexp(1.0, exponent))
        t = np.empty((n, n_max))
        y = np.empty((n, n_max, n_dims))
        ydot = np.zeros((n, n_max, n_dims))
        mask = np.zeros((n, n_max), dtype=bool)
        for i, (ti, yi) in enumerate(zip(t_list, y_list, strict=True)):
            k = len(ti)
            t[i, :k], t[i, k:] = ti, ti[-1]
            y[i, :k], y[i, k:] = yi / scale, yi[-1] / scale
            ydot[i, :k] = np.gradient(y[i, :k], ti, axis=0)
            mask[i, :k] = True
        return cls(t, y, ydot, mask, counts, scale)

    def noise_floor(self) -> np.ndarray:
        """Floor on the observation noise variance of each dimension, shape (n_dims,).

        ``1e-12`` of the dimension's variance over every sample, plus an absolute part: the
        larger of :data:`NOISE_FLOOR` in the data's units and ``2^-50`` of the largest sample
        (a few units in the last place: nothing is recorded finer), squared. A dimension that
        never moves (a locked joint, all zeros) still gets a positive noise, and no noise is so
        small that its inverse overflows. In the units of ``y`` (divided by ``scale``).
        """
        values = self.y[self.mask]
        resolution = max(NOISE_FLOOR / self.scale, 2.0**-50)
        return 1e-12 * values.var(axis=0) + resolution**2

    @property
    def t_first(self) -> np.ndarray:
        """Time of each demonstration's first sample, shape (n_demos,), in [s]."""
        return self.t[:, 0]

    @property
    def t_last(self) -> np.ndarray:
        """Time of each demonstration's last sample, shape (n_demos,), in [s]."""
        return self.t[np.arange(len(self.counts)), self.counts - 1]

    def resample(self, tq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Linear interpolation of every demonstration, and of its velocity, at its own times.

        Both from one search for the samples around each query (the alignment needs the
        velocity at every point whose values it needs, once it accepts the point).

        Args:
            tq: Query times, shape (n_demos, n_query), in [s]; clamped to each recording.

        Returns:
            Values of ``y`` and of ``ydot`` (zero outside the recording), each shape
            (n_demos, n_query, n_dims).
        """
        n, n_max = self.t.shape
        t0, t1 = self.t_first[:, None], self.t_last[:, None]
        inside = (tq >= t0) & (tq <= t1)
        tc = np.clip(tq, t0, t1)
        # One searchsorted over all rows: offset each row's (relative) times by a gap larger
        # than any recording, so the rows cannot interleave.
        span = float((self.t_last - self.t_first).max()) + 1.0
        offset = (np.arange(n) * span)[:, None]
        # Padding repeats each row's last time, so the flattened array stays sorted.
        flat_t = (self.t - t0 + offset).ravel()
        idx = np.searchsorted(flat_t, (tc - t0 + offset).ravel(), side="right") - 1
        rows = np.repeat(np.arange(n), tq.shape[1])
        # Each query's earlier sample as an index into the flattened samples (one gather each).
        lo = np.clip(idx - rows * n_max, 0, self.counts[rows] - 2) + rows * n_max
        t_flat = self.t.ravel()
        ta, tb = t_flat[lo], t_flat[lo + 1]
        frac = ((tc.ravel() - ta) / (tb - ta))[:, None]
        values, velocities = (
            ((1.0 - frac) * v[lo] + frac * v[lo + 1]).reshape(n, tq.shape[1], -1)
            for v in (self.y.reshape(n * n_max, -1), self.ydot.reshape(n * n_max, -1))
        )
        return values, velocities * inside[..., None]


@dataclass(frozen=True)
class WeightFit:
    """Ridge fit of each demonstration against the features at its own phases.

    Attributes:
        W: Weights, shape (n_demos, n_basis, n_dims) (column d holds dimension d's weights).
        residual: Residuals ``y - Phi W`` (zero at padding), shape (n_demos, n_max, n_dims).
        cost: Mean squared residual per demonstration, summed over dimensions, shape (n_demos,).
        Phi: Features at the samples' phases (zero at padding), shape (n_demos, n_max, n_basis).
        A: Normal matrices ``Phi^T Phi / n + ridge I``, shape (n_demos, n_basis, n_basis).
    """

    W: np.ndarray
    residual: np.ndarray
    cost: np.ndarray
    Phi: np.ndarray
    A: np.ndarray

    def flat_weights(self) -> np.ndarray:
        """Weights as dimension-major vectors, shape (n_demos, n_dims * n_basis)."""
        return np.swapaxes(self.W, 1, 2).reshape(self.W.shape[0], -1)


def batch_features(
    basis: GaussianBasis, phase: np.ndarray, mask: np.ndarray, max_derivative: int = 0
) -> tuple[np.ndarray, ...]:
    """``Phi`` (and its phase derivatives) at every real sample of a padded batch.

    Computed only where the phase moves: padding gets zeros, and the samples of a rest, at
    phase exactly 0 or 1 (a third of a reaching recording), copy the features of that phase
    (measured: 1000 reaching demonstrations, 38 % less time than every padded sample).

    Args:
        basis: The features.
        phase: Phase of every sample, shape (n_demos, n_max), in [0, 1].
        mask: True for real samples, shape (n_demos, n_max).
        max_derivative: 0, 1 or 2.

    Returns:
        ``max_derivative + 1`` arrays of shape (n_demos, n_max, n_basis).
    """
    moving = mask & (phase > 0.0) & (phase < 1.0)
    n_moving = int(np.count_nonzero(moving))
    # One call: the moving samples' phases, then the two edges; a row of zeros for padding.
    # Every sample then takes its row by index, in one pass (filling zeros and assigning
    # through three masks took 40 % of this function on reaching's classes).
    values = basis.features_and_derivatives(np.r_[phase[moving], 0.0, 1.0], max_derivative)
    row = np.where(mask, np.where(phase >= 1.0, n_moving + 1, n_moving), n_moving + 2)
    row[moving] = np.arange(n_moving)
    zero = np.zeros((1, basis.n_basis))
    return tuple(np.concatenate([value, zero])[row] for value in values)


def fit_weights(
    batch: PaddedDemonstrations,
    phase: np.ndarray,
    basis: GaussianBasis,
    ridge: float,
    features: np.ndarray | None = None,
) -> WeightFit:
    """Ridge least squares of every demonstration against ``Phi(phase)`` (Eq. 4).

    Args:
        batch: The padded demonstrations.
        phase: Phase of every sample, shape (n_demos, n_max), in [0, 1].
        basis: The features.
        ridge: Ridge factor added to ``Phi^T Phi / n_steps`` (dimensionless, >= 0).
        features: ``Phi(phase)`` if already computed (by :func:`batch_features`: zero at
            padding), shape (n_demos, n_max, n_basis).

    Returns:
        The fit; see :class:`WeightFit`.
    """
    m = batch.mask[..., None]
    Phi = batch_features(basis, phase, batch.mask)[0] if features is None else features
    inv_n = (1.0 / batch.counts)[:, None, None]
    PhiT = np.swapaxes(Phi, 1, 2)
    A = (PhiT @ Phi) * inv_n + ridge * np.eye(basis.n_basis)
    W = np.linalg.solve(A, (PhiT @ batch.y) * inv_n)
    residual = Phi @ W
    np.subtract(batch.y, residual, out=residual)
    residual *= m
    cost = (residual**2).sum(axis=(1, 2)) / batch.counts
    return WeightFit(W, residual, cost, Phi, A)
