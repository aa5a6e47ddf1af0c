"""The held-out log-likelihood: the one criterion of every choice a fit makes.

docs/design.md, "Fit". For a set of demonstrations and one phase profile each, the criterion is
``sum_j log p(y_j | model fitted without j)``: each demonstration's marginal density (the
weights integrated out, Woodbury) under the ProMP fitted to the others, with its own timing
fitted to that model. Leave-one-out for sets of up to :data:`LEAVE_ONE_OUT_MAX` demonstrations,
:data:`N_FOLDS`-fold (demonstration i in fold ``i mod N_FOLDS``) for larger ones.

Nothing is refitted from scratch: the weights of every demonstration are fitted once; the model
without a fold has the set's mean with the fold's part taken out (a rank-|fold| downdate), the
scatter of the others' weights about it, and the others' residuals as observation noise.
Every shrinkage intensity of ``cov_w`` is weighed from one eigendecomposition per fold
(:class:`ShrinkagePath`).

A held-out demonstration keeps the timing fitted to it: its own profile (the alignment's, or
its recording's window for the classic normalisation), or, if its marginal density is higher
so, its recording's window with the set's shape, which no clipping can spoil. Its timing is not
refitted to the held-out model's mean by Eq. 7: that squared distance trades the
demonstration's spatial deviation from the mean for timing (on noise-free parabolas that differ
by an offset it cost the held-out log-likelihood a million nats).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from phasemp.learning.alignment_state import AlignmentState
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.covariance import ShrinkagePath, ledoit_wolf_intensity, shrinkage_path
from phasemp.learning.linear_gaussian import ObservedTrajectories
from phasemp.learning.regression import (
    PaddedDemonstrations,
    WeightFit,
    batch_features,
    fit_weights,
)
from phasemp.learning.window_fit import window_phase

__all__ = [
    "LEAVE_ONE_OUT_MAX",
    "N_FOLDS",
    "HeldOutCriterion",
    "HeldOutScore",
    "fold_of",
]

LEAVE_ONE_OUT_MAX = 20
"""Largest set scored by leave-one-out; larger sets are scored by :data:`N_FOLDS`-fold."""

N_FOLDS = 10
"""Number of folds of the larger sets."""


def fold_of(n_demos: int) -> np.ndarray:
    """The fold of each demonstration, shape (n_demos,): its index, or index mod N_FOLDS."""
    index = np.arange(n_demos)
    return index if n_demos <= LEAVE_ONE_OUT_MAX else index % N_FOLDS


@dataclass(frozen=True)
class HeldOutScore:
    """The criterion's values for one set of profiles, at every shrinkage intensity tried.

    Attributes:
        shrinkages: Intensities tried, shape (n_alpha,) (nan where each fold used its own
            Ledoit-Wolf intensity).
        fitted: Held-out log-likelihood of each demonstration with its timing fitted to the
            held-out model, shape (n_alpha, n_demos), in [nats].
        window: The same with its timing the set's shape over its own recording.
    """

    shrinkages: np.ndarray
    fitted: np.ndarray
    window: np.ndarray

    @property
    def per_demo(self) -> np.ndarray:
        """Held-out log-likelihood of each demonstration (the better timing), (n_alpha, n_demos)."""
        return np.maximum(self.fitted, self.window)

    @property
    def totals(self) -> np.ndarray:
        """The criterion at each intensity, shape (n_alpha,), in [nats]."""
        return self.per_demo.sum(axis=1)

    @property
    def best(self) -> int:
        """Index of the best intensity (the smallest among equals)."""
        totals = np.where(np.isnan(self.totals), -np.inf, self.totals)
        return int(np.argmax(totals))

    @property
    def value(self) -> float:
        """The criterion at the best intensity, in [nats]."""
        return float(self.totals[self.best])


class HeldOutCriterion:
    """Scores sets of phase profiles of one set of demonstrations by held-out likelihood.

    Args:
        batch: The demonstrations, padded.
        basis: The features of the model.
        ridge: Ridge factor of the weight fit.
        noise_floor: Floor on the observation noise variance of each dimension, shape
            (n_dims,), in squared units of y (> 0).
    """

    def __init__(
        self,
        batch: PaddedDemonstrations,
        basis: GaussianBasis,
        ridge: float,
        noise_floor: np.ndarray,
    ) -> None:
        self.batch, self.basis, self.ridge = batch, basis, ridge
        self.noise_floor = noise_floor
        self.fold = fold_of(len(batch.counts))
        self.n_folds = int(self.fold.max()) + 1
        self.in_fold = self.fold[None, :] == np.arange(self.n_folds)[:, None]  # (K, N)
        self._windows: dict[bytes, np.ndarray] = {}

    def score(
        self, state: AlignmentState, shrinkages: np.ndarray | str, fit: WeightFit | None = None
    ) -> HeldOutScore:
        """The criterion of one set of profiles at several shrinkage intensities.

        Args:
            state: One profile per demonstration (all of one shape).
            shrinkages: Intensities in [0, 1], shape (n_alpha,), or "ledoit-wolf" (each fold
                its own Ledoit-Wolf intensity, towards the scaled identity).
            fit: The weight fit of the demonstrations under ``state``'s profiles, if the caller
                has it (the alignment has: its objective fitted the same weights).

        Returns:
            The scores.
        """
        batch = self.batch
        if fit is None:
            phase, _, _ = window_phase(
                batch.t, state.a, state.b, state.onset, state.end - state.onset
            )
            fit = fit_weights(batch, phase, self.basis, self.ridge)
        wf = fit
        X = wf.flat_weights()
        centre = X.mean(axis=0)
        Xc = X - centre
        train = ~self.in_fold
        n_train = train.sum(axis=1)
        fold_mean = centre + (train @ Xc) / n_train[:, None]  # (K, p)
        sse = (wf.residual**2).sum(axis=1)  # (N, d)
        noise = (train @ sse) / (train @ batch.counts)[:, None]
        noise = np.maximum(noise, self.noise_floor)  # (K, d)
        path, alphas = self._covariances(Xc, fold_mean - centre, n_train, shrinkages)
        W = np.swapaxes(fold_mean.reshape(self.n_folds, -1, self.basis.n_basis), 1, 2)
        W = W[self.fold]  # (N, n_basis, d): each demonstration's held-out mean weights
        cov_y = np.eye(noise.shape[1]) * noise[self.fold][:, :, None]
        scales = path.scales(alphas)[:, self.fold]  # (n_alpha, N, p)
        U = path.U[self.fold]
        own = np.stack([state.onset, state.end - state.onset], axis=1)
        features = [wf.Phi]  # at the own timing, as fitted
        if not np.array_equal(own, self._window()):
            features.append(self._window_features(state))
        ll = [
            self._observed(Phi, W, cov_y).rotated(U).log_density(scales, diagonal=True)
            for Phi in features
        ]
        alpha_out = alphas[:, 0] if isinstance(shrinkages, np.ndarray) else np.full(1, np.nan)
        return HeldOutScore(alpha_out, ll[0], ll[-1])

    def _covariances(
        self, Xc: np.ndarray, shift: np.ndarray, n_train: np.ndarray, shrinkages: np.ndarray | str
    ) -> tuple[ShrinkagePath, np.ndarray]:
        """The shrinkage path of each fold's covariance, and the intensities, (n_alpha, K).

        Each fold's scatter is summed from its training rows' deviations from the fold's mean
        (O(n_demos p^2) per fold): a downdate of the whole set's scatter cancels to negative
        variances of 1e-26 where the weights do not vary (a dimension that never moves).
        """
        train = (~self.in_fold).astype(float)
        D = Xc[None, :, :] - shift[:, None, :]  # (K, N, p)
        scatter = np.einsum("kn,knp,knq->kpq", train, D, D)
        S = scatter / np.maximum(n_train - 1, 1)[:, None, None]
        floor = float(self.noise_floor.min())
        n_dims = self.batch.y.shape[2]
        if isinstance(shrinkages, str):
            path = shrinkage_path(S, n_train, "identity", self.basis, n_dims, floor)
            own_lw = [ledoit_wolf_intensity(Xc[~m]) for m in self.in_fold]
            return path, np.array(own_lw)[None, :]
        path = shrinkage_path(S, n_train, "trajectory", self.basis, n_dims, floor)
        return path, np.broadcast_to(shrinkages[:, None], (len(shrinkages), self.n_folds))

    def _window(self) -> np.ndarray:
        """(onset, duration) of every recording's window, shape (n_demos, 2)."""
        batch = self.batch
        return np.stack([batch.t_first, batch.t_last - batch.t_first], axis=1)

    def _window_features(self, state: AlignmentState) -> np.ndarray:
        """Phi at every sample with the state's shapes over the recordings (n_demos, n_max, nb).

        They depend on the shapes alone: computed once per shape, for every option of it.
        """
        key = state.a.tobytes() + state.b.tobytes()
        if key not in self._windows:
            batch, x = self.batch, self._window()
            phase, _, _ = window_phase(batch.t, state.a, state.b, x[:, 0], x[:, 1])
            self._windows[key] = batch_features(self.basis, phase, batch.mask)[0]
        return self._windows[key]

    def _observed(self, Phi: np.ndarray, W: np.ndarray, cov_y: np.ndarray) -> ObservedTrajectories:
        """The statistics of every demonstration with features Phi (n_demos, n_max, nb) under W."""
        batch = self.batch
        residual = (batch.y - Phi @ W) * batch.mask[..., None]
        return ObservedTrajectories.from_features(Phi, residual, cov_y)
