"""Recognition of a movement and its phase, sample by sample (paper Eq. 9-11, DESIGN.md 6-7).

:class:`RecognitionStream` is the one implementation: :meth:`MovementLibrary.recognize
<phasemp.learning.recognition.MovementLibrary.recognize>` feeds a whole trajectory to a new stream
in one vectorised call, :meth:`RecognitionStream.update` feeds one sample; both run the same code,
so they give the same numbers.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import InvalidDemonstrationError, InvalidParameterError, UnknownNameError
from phasemp.learning.observation_model import logsumexp
from phasemp.learning.phase_filter import forward_step

if TYPE_CHECKING:
    from phasemp.learning.recognition import MovementLibrary

__all__ = ["METHODS", "PhaseEstimator", "RecognitionResult", "RecognitionStream", "StreamUpdate"]

METHODS = ("estimate", "filter", "integral")
"""Recognition methods: Eq. 11, the phase filter, Eq. 9-10."""

PhaseEstimator = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A causal phase estimator: ``(t (n_steps,) [s], y (n_steps, n_dims)) -> phase (n_steps,)``.

Entry n may depend on samples 0..n only; NaN means "no estimate" for that sample."""


class StreamUpdate(NamedTuple):
    """What :meth:`RecognitionStream.update` returns (unpacks as a 3-tuple)."""

    class_posterior: np.ndarray
    """p(class | samples so far), shape (n_classes,)."""
    phase_map: float
    """Most likely grid phase of the last sample, in [0, 1]."""
    phase_mean: float
    """Posterior mean phase of the last sample, in [0, 1]."""


@dataclass(frozen=True)
class RecognitionResult:
    """Class and phase posteriors after every observed sample.

    Attributes:
        labels: Class labels, in the library's order, length n_classes.
        t: Sample times, shape (n_steps,), in [s].
        phase_grid: The library's phase grid, shape (n_phase,).
        log_evidence: Running log-likelihood of the samples so far plus the log prior, per class
            (each sample's term floored, see :class:`MovementLibrary`), shape (n_steps,
            n_classes), in nats.
        class_posterior: p(class | samples 0..n), shape (n_steps, n_classes), rows sum to 1.
        class_phase_posterior: p(phase_j | sample n, class), shape (n_steps, n_classes,
            n_phase), rows sum to 1.
        phase_posterior: p(phase_j | samples), the per-class posteriors weighted by the class
            posterior (Eq. 10, normalised over the grid), shape (n_steps, n_phase).
        phase_map: Grid phase of largest posterior, shape (n_steps,), in [0, 1].
        phase_mean: Posterior mean phase, shape (n_steps,), in [0, 1].
    """

    labels: tuple[str, ...]
    t: np.ndarray
    phase_grid: np.ndarray
    log_evidence: np.ndarray
    class_posterior: np.ndarray
    class_phase_posterior: np.ndarray
    phase_posterior: np.ndarray
    phase_map: np.ndarray
    phase_mean: np.ndarray

    @property
    def predicted_labels(self) -> list[str]:
        """Most likely class after every sample, length n_steps."""
        return [self.labels[k] for k in np.argmax(self.class_posterior, axis=1)]

    @property
    def label(self) -> str:
        """Most likely class after the last sample."""
        return self.labels[int(np.argmax(self.class_posterior[-1]))]

    def class_phase_mean(self) -> np.ndarray:
        """Posterior mean phase per class, shape (n_steps, n_classes), in [0, 1]."""
        return np.asarray(self.class_phase_posterior @ self.phase_grid)

    def class_phase_std(self) -> np.ndarray:
        """Posterior standard deviation of the phase per class, (n_steps, n_classes)."""
        mean = self.class_phase_mean()
        second = self.class_phase_posterior @ self.phase_grid**2
        return np.asarray(np.sqrt(np.maximum(second - mean**2, 0.0)))


class RecognitionStream:
    """Online movement and phase recognition; create with :meth:`MovementLibrary.stream`.

    Args:
        library: The movement library.
        method: "integral" (Eq. 9-10), "estimate" (Eq. 11) or "filter" (the phase filter of
            :mod:`phasemp.learning.phase_filter`).
        phase_estimate: For "estimate": a causal :data:`PhaseEstimator` called with all samples
            seen so far, or ``None`` to pass ``phase`` to every :meth:`update`.
    """

    def __init__(
        self,
        library: MovementLibrary,
        method: str = "integral",
        phase_estimate: PhaseEstimator | None = None,
    ) -> None:
        if method not in METHODS:
            raise UnknownNameError(
                f"unknown recognition method {method!r}; methods are: {', '.join(METHODS)}"
            )
        if phase_estimate is not None and not callable(phase_estimate):
            raise InvalidParameterError(
                "expected phase_estimate a callable (t, y) -> phase for a stream, got "
                f"{type(phase_estimate).__name__}; pass per-sample estimates as update(phase=...)"
            )
        self.library = library
        self.method = method
        self.phase_estimate = phase_estimate
        self._cum = library.log_prior.copy()
        self._alpha: np.ndarray | None = None
        self._t_last: float | None = None
        self._t_hist: list[np.ndarray] = []
        self._y_hist: list[np.ndarray] = []
        self._last: RecognitionResult | None = None

    @property
    def n_samples(self) -> int:
        """Number of samples seen."""
        return int(sum(len(t) for t in self._t_hist))

    @property
    def last(self) -> RecognitionResult | None:
        """The result of the latest :meth:`update` or :meth:`extend` (None before any)."""
        return self._last

    def update(self, t: float, y: ArrayLike, phase: float | None = None) -> StreamUpdate:
        """Take in one sample.

        Args:
            t: Its time, in [s], later than the previous sample's.
            y: The sample, shape (n_dims,); NaN entries are missing (marginalised).
            phase: Its phase estimate, in [0, 1], for method "estimate" without an estimator.

        Returns:
            The class posterior, shape (n_classes,), and the phase MAP and mean of the sample.
        """
        y_arr = np.asarray(y, dtype=float)
        if y_arr.ndim != 1:
            raise InvalidDemonstrationError(
                f"expected one sample y of shape ({self.library.n_dims},), got shape {y_arr.shape}"
            )
        res = self.extend([t], y_arr[None, :], None if phase is None else [phase])
        return StreamUpdate(
            res.class_posterior[0], float(res.phase_map[0]), float(res.phase_mean[0])
        )

    def extend(
        self, t: ArrayLike, y: ArrayLike, phase: ArrayLike | None = None
    ) -> RecognitionResult:
        """Take in a run of samples at once (vectorised over the samples).

        Args:
            t: Times, shape (n_steps,), in [s], strictly increasing, after the previous sample.
            y: Samples, shape (n_steps, n_dims); NaN entries are missing (marginalised).
            phase: Phase estimates, shape (n_steps,), in [0, 1] (NaN: none, the sample falls back
                to the integral), for method "estimate" without an estimator.

        Returns:
            The posteriors after each of these samples.
        """
        t_arr, y_arr = self._checked(t, y)
        est = self._estimates(t_arr, y_arr, phase)
        self._t_hist.append(t_arr)
        self._y_hist.append(y_arr)
        if self.method == "filter":
            inc, class_phase = self._filter_terms(t_arr, y_arr)
        else:
            inc, class_phase = self._independent_terms(t_arr, y_arr, est)
        self._t_last = float(t_arr[-1])
        self._last = self._combine(t_arr, inc, class_phase)
        return self._last

    # ------------------------------------------------------------------ per-sample terms
    def _independent_terms(
        self, t: np.ndarray, y: np.ndarray, est: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 9 (integral over p(phase | t)) or Eq. 11 (at the estimated phase) per sample."""
        obs = self.library.observation_model
        n, k, j = len(t), obs.n_classes, len(obs.phase_grid)
        inc, class_phase = np.zeros((n, k)), np.zeros((n, k, j))
        at = np.zeros(n, dtype=bool) if est is None else np.isfinite(est)
        rows = ~at
        if rows.any():
            joint = obs.log_density_grid(y[rows]) + obs.log_phase_prior(t[rows])
            inc[rows] = logsumexp(joint)
            class_phase[rows] = joint - inc[rows][..., None]
        if est is not None and at.any():
            p = np.clip(est[at], 0.0, 1.0)
            inc[at] = obs.log_density_at(p, y[at])
            class_phase[at] = _log_point_mass(p, obs.phase_grid)[:, None, :]
        inc[np.isnan(y).all(axis=1)] = 0.0
        return inc, class_phase

    def _filter_terms(self, t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The forward filter over the phase grid, one sample after the other."""
        obs = self.library.observation_model
        density = obs.log_density_grid(y)
        missing = np.isnan(y).all(axis=1)
        first_prior = obs.log_phase_prior(t[:1])[0] if self._alpha is None else None
        inc = np.zeros((len(t), obs.n_classes))
        class_phase = np.zeros(density.shape)
        t_prev = self._t_last
        for n in range(len(t)):
            trans = None if t_prev is None else self.library.transition(float(t[n]) - t_prev)
            self._alpha, inc[n] = forward_step(
                self._alpha, first_prior, density[n], trans, missing[n]
            )
            class_phase[n] = self._alpha
            t_prev = float(t[n])
        return inc, class_phase

    def _combine(
        self, t: np.ndarray, inc: np.ndarray, class_phase: np.ndarray
    ) -> RecognitionResult:
        """Floor the terms, accumulate the evidence, mix the per-class phase posteriors."""
        lib = self.library
        floored = np.maximum(inc, inc.max(axis=1, keepdims=True) - lib.sample_log_floor)
        cum = np.cumsum(np.vstack([self._cum, floored]), axis=0)[1:]
        self._cum = cum[-1].copy()
        odds = np.maximum(cum - cum.max(axis=1, keepdims=True), -lib.max_log_odds)
        post = np.exp(odds)
        post = post / post.sum(axis=1, keepdims=True)
        phase_k = np.exp(class_phase)
        mixed = (post[:, :, None] * phase_k).sum(axis=1)
        mixed = mixed / mixed.sum(axis=1, keepdims=True)
        grid = lib.phase_grid
        return RecognitionResult(
            labels=lib.labels,
            t=t,
            phase_grid=grid,
            log_evidence=cum,
            class_posterior=post,
            class_phase_posterior=phase_k,
            phase_posterior=mixed,
            phase_map=grid[np.argmax(mixed, axis=1)],
            phase_mean=(mixed * grid).sum(axis=1),
        )

    # ------------------------------------------------------------------ input checks
    def _checked(self, t: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        y_arr = np.asarray(y, dtype=float)
        d = self.library.n_dims
        if t_arr.ndim != 1 or len(t_arr) == 0:
            raise InvalidDemonstrationError(
                f"expected t of shape (n_steps,) with n_steps >= 1, got shape {t_arr.shape}"
            )
        if y_arr.shape != (len(t_arr), d):
            raise InvalidDemonstrationError(
                f"expected y of shape ({len(t_arr)}, {d}) for {len(t_arr)} times and a library "
                f"of {d} dimensions, got shape {y_arr.shape}"
            )
        if not np.all(np.isfinite(t_arr)):
            bad = int(np.flatnonzero(~np.isfinite(t_arr))[0])
            raise InvalidDemonstrationError(f"expected finite t, got {t_arr[bad]} at index {bad}")
        if np.any(np.isinf(y_arr)):
            row, col = np.argwhere(np.isinf(y_arr))[0]
            raise InvalidDemonstrationError(
                f"expected finite y (NaN for a missing value), got {y_arr[row, col]} at sample "
                f"{row}, dimension {col}"
            )
        steps = np.diff(t_arr)
        if np.any(steps <= 0):
            bad = int(np.flatnonzero(steps <= 0)[0]) + 1
            raise InvalidDemonstrationError(
                "expected t of shape (n_steps,) strictly increasing, got a "
                f"{'repeat' if steps[bad - 1] == 0 else 'decrease'} at index {bad}"
            )
        if self._t_last is not None and t_arr[0] <= self._t_last:
            raise InvalidDemonstrationError(
                f"expected a time after the previous sample's t = {self._t_last}, got {t_arr[0]}"
            )
        return t_arr, y_arr

    def _estimates(
        self, t: np.ndarray, y: np.ndarray, phase: ArrayLike | None
    ) -> np.ndarray | None:
        if self.method != "estimate":
            if phase is not None:
                raise InvalidParameterError(
                    f"phase estimates are used by method 'estimate' only, not {self.method!r}"
                )
            return None
        if phase is None and self.phase_estimate is None:
            raise InvalidParameterError(
                "method 'estimate' needs phase estimates: give phase_estimate (an array of shape "
                "(n_steps,) or a callable (t, y) -> phase), or pass phase= to update"
            )
        if phase is None:
            assert self.phase_estimate is not None
            t_all = np.concatenate([*self._t_hist, t])
            y_all = np.concatenate([*self._y_hist, y])
            est = np.asarray(self.phase_estimate(t_all, y_all), dtype=float)
            if est.shape != t_all.shape:
                raise InvalidParameterError(
                    f"expected the phase estimator to return shape {t_all.shape}, got {est.shape}"
                )
            est = est[-len(t) :]
        else:
            est = np.atleast_1d(np.asarray(phase, dtype=float))
        if est.shape != t.shape:
            raise InvalidParameterError(
                f"expected phase estimates of shape {t.shape}, got shape {est.shape}"
            )
        return est


def _log_point_mass(phase: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Log of a point mass at each phase spread onto its two grid neighbours, (n, n_phase)."""
    n = len(grid)
    lo = np.clip(np.searchsorted(grid, phase, side="right") - 1, 0, n - 2)
    frac = np.clip((phase - grid[lo]) / (grid[lo + 1] - grid[lo]), 0.0, 1.0)
    w = np.zeros((len(phase), n))
    rows = np.arange(len(phase))
    w[rows, lo] = 1.0 - frac
    w[rows, lo + 1] += frac
    with np.errstate(divide="ignore"):
        return np.asarray(np.log(w))
