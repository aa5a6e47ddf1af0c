"""What recognition returns (paper Eq. 9-11): class and phase posteriors after every sample."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

__all__ = ["METHODS", "PhaseEstimateFunction", "RecognitionResult", "StreamUpdate"]

METHODS = ("estimate", "filter", "integral")
"""Recognition methods: Eq. 11, the timing filter, Eq. 9-10."""

PhaseEstimateFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""A causal phase estimator: ``(t (n_steps,) [s] since t0, y (n_steps, n_dims)) -> phase``.

Entry n may depend on samples 0..n only; it is in [0, 1], or NaN (or inf) for "no estimate"
for that sample."""


class StreamUpdate(NamedTuple):
    """What :meth:`RecognitionStream.update` returns (unpacks as a 3-tuple)."""

    class_posterior: np.ndarray
    """p(class | samples so far), shape (n_classes,)."""
    phase_mean: float
    """Posterior mean phase of the last sample, mixed over the classes, in [0, 1]."""
    phase_std: float
    """Posterior standard deviation of the phase of the last sample, in units of phase."""


@dataclass(frozen=True)
class RecognitionResult:
    """Class and phase posteriors after every observed sample.

    Attributes:
        labels: Class labels, in the library's order, length n_classes.
        t: Sample times, shape (n_steps,), in [s] on the caller's clock.
        phase_grid: The library's phase grid, shape (n_phase,).
        log_evidence: Running log-likelihood of the samples so far plus the log prior, per class,
            shape (n_steps, n_classes), in nats.
        class_posterior: p(class | samples 0..n), shape (n_steps, n_classes), rows sum to 1.
        class_phase_moments: Mean and second moment of p(phase | samples, class) (for
            "filter" given samples 0..n, otherwise given sample n), shape (n_steps, n_classes,
            2).
        phase_mean: Posterior mean phase, the class means weighted by the class posterior
            (Eq. 10), shape (n_steps,), in [0, 1].
        phase_std: Its posterior standard deviation, shape (n_steps,).
        class_phase_posterior: p(phase_j | samples, class) on the grid (for "estimate": the
            estimate split onto its two grid neighbours), shape (n_steps, n_classes, n_phase),
            rows sum to 1; None unless asked for (``phase_posteriors=True``).
        phase_posterior: p(phase_j | samples), the per-class posteriors weighted by the class
            posterior (Eq. 10, normalised over the grid), shape (n_steps, n_phase); None
            unless asked for.
        phase_map: Grid phase of largest ``phase_posterior``, shape (n_steps,); None unless
            asked for.
    """

    labels: tuple[str, ...]
    t: np.ndarray
    phase_grid: np.ndarray
    log_evidence: np.ndarray
    class_posterior: np.ndarray
    class_phase_moments: np.ndarray
    phase_mean: np.ndarray
    phase_std: np.ndarray
    class_phase_posterior: np.ndarray | None = None
    phase_posterior: np.ndarray | None = None
    phase_map: np.ndarray | None = None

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
        return np.asarray(self.class_phase_moments[..., 0])

    def class_phase_std(self) -> np.ndarray:
        """Posterior standard deviation of the phase per class, (n_steps, n_classes)."""
        mean, second = self.class_phase_moments[..., 0], self.class_phase_moments[..., 1]
        return np.asarray(np.sqrt(np.maximum(second - mean**2, 0.0)))
