"""What a recognition stream shows its phase estimator (paper Eq. 11).

docs/design.md, "Perception": a stream calls its estimator with the samples seen so far and
their times since ``t0``; only the latest ``window`` of them (and the new ones) when the
estimator has an integer attribute ``window`` (it must then look no further back), and, for one
new sample, its ``estimate_latest(t, y) -> float`` when it has one. Both attributes are read
once, when the stream is made.

The samples are kept in a buffer that new samples are written into in place (and that is
replaced, not overwritten, when full), so that an update copies one sample rather than
concatenating the whole window: the estimator receives read-only views of it. New samples
count only once :meth:`EstimatorFeed.commit` is called, when the stream's update has succeeded:
an estimator that raises or returns the wrong shape leaves the feed as it was.
"""

from __future__ import annotations

import numpy as np

from phasemp.errors import InvalidParameterError
from phasemp.recognition.result import PhaseEstimateFunction

__all__ = ["EstimatorFeed"]

_MIN_CAPACITY = 64  # rows of a new buffer, at least


class EstimatorFeed:
    """The samples a stream shows its phase estimator, and the calls that show them.

    Args:
        estimate: The causal estimator, ``(t (n,) [s] since t0, y (n, n_dims)) -> phase (n,)``.
        n_dims: Number of dimensions of a sample.
    """

    def __init__(self, estimate: PhaseEstimateFunction, n_dims: int) -> None:
        self.estimate = estimate
        window = getattr(estimate, "window", None)
        self._keep = window if isinstance(window, int) and window > 0 else None
        latest = getattr(estimate, "estimate_latest", None)
        self._latest = latest if callable(latest) else None
        self._t = np.empty(_MIN_CAPACITY)
        self._y = np.empty((_MIN_CAPACITY, n_dims))
        self._start = 0  # first row shown to the estimator
        self._end = 0  # rows committed

    def phases(self, since: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The estimates of new samples, shape (n,); the samples count once committed.

        Args:
            since: Their times since t0, shape (n,), in [s], after the committed ones.
            y: The samples, shape (n, n_dims).

        Raises:
            InvalidParameterError: The estimator returned something that is not numbers of
                the expected shape. Whatever the estimator raises passes through.
        """
        t_all, y_all = self._shown(since, y)
        if len(since) == 1 and self._latest is not None:  # only the new sample's phase
            out = _floats(self._latest(t_all, y_all), "the estimator's phase").reshape(-1)
            expected: tuple[int, ...] = (1,)
        else:
            out = _floats(self.estimate(t_all, y_all), "the estimator's phases")
            expected = t_all.shape
        if out.shape != expected:
            raise InvalidParameterError(
                f"expected the phase estimator to return shape {expected}, got {out.shape}"
            )
        return out[-len(since) :]

    def commit(self, n_new: int) -> None:
        """Keep the ``n_new`` samples last passed to :meth:`phases`."""
        self._end += n_new
        if self._keep is not None:
            self._start = max(self._start, self._end - self._keep)

    def _shown(self, since: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The kept samples and the new ones after them, as read-only views of the buffer."""
        n = len(since)
        if self._end + n > len(self._t):
            self._grow(n)
        end = self._end + n
        self._t[self._end : end] = since
        self._y[self._end : end] = y
        t_all, y_all = self._t[self._start : end], self._y[self._start : end]
        t_all.flags.writeable = False
        y_all.flags.writeable = False
        return t_all, y_all

    def _grow(self, n: int) -> None:
        """A new buffer for the kept samples and ``n`` more (the old one stays as it was)."""
        kept = self._end - self._start
        size = max(2 * (kept + n), _MIN_CAPACITY)
        t, y = np.empty(size), np.empty((size, self._y.shape[1]))
        t[:kept], y[:kept] = self._t[self._start : self._end], self._y[self._start : self._end]
        self._t, self._y, self._start, self._end = t, y, 0, kept


def _floats(value: object, name: str) -> np.ndarray:
    """``value`` as a float array, or an InvalidParameterError saying what came."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"expected {name} numbers, got {value!r}") from None
