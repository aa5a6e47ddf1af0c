"""Conservative advancement along a sampled motion: how many samples one distance certifies.

docs/design.md, "Motions a robot executes". An exact distance ``d`` at sample ``k`` keeps its
side of the margin for as long as the two bodies cannot close ``|d - margin|`` at the bounded
approach speed; :func:`certified_samples` counts those samples, :class:`WindowMax` answers the
largest speed bound over a window of samples in a few microseconds (the loop that uses them is
scalar, one pair at a time, so both work on Python lists).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["WindowMax", "certified_samples"]

_BLOCK = 64  # samples per block of the window maxima


def certified_samples(reach: float, speed: WindowMax, k: int, dt: float) -> int:
    """How many samples from ``k`` on cannot close a gap of ``reach`` at the bounded speed.

    Args:
        reach: The gap to close, ``|d - margin|``, in [m].
        speed: Bounds on the approach speed at every sample, in [m/s].
        k: The sample of the exact distance.
        dt: Time between samples, in [s].

    Returns:
        The step to the next sample that needs an exact distance (>= 1; the number of samples
        where nothing can reach the margin any more).
    """
    n = speed.n
    if not math.isfinite(reach):
        return n
    if reach <= 0.0:
        return 1
    first = speed.values[k]
    if first <= 0.0 and speed(k, n) <= 0.0:
        return n
    guess = int(reach / (max(first, 1e-12) * dt))
    window = speed(k, min(n, k + guess + 2))
    return max(1, int(reach / (max(window, 1e-12) * dt)))


class WindowMax:
    """The largest of a pair's approach-speed bounds over any window of samples.

    The maxima of blocks of :data:`_BLOCK` samples answer the inner part of a window, the
    samples themselves its ends: a few microseconds per window whatever its length.

    Args:
        speed: The bounds, shape (n,), in [m/s].
    """

    def __init__(self, speed: np.ndarray) -> None:
        self.n = speed.size
        self.values = speed.tolist()
        padded = np.full(-(-self.n // _BLOCK) * _BLOCK, -np.inf)
        padded[: self.n] = speed
        self.blocks = padded.reshape(-1, _BLOCK).max(axis=1).tolist()

    def __call__(self, start: int, stop: int) -> float:
        """The largest bound of the samples ``start`` to ``stop - 1`` (non-empty), in [m/s]."""
        first, last = -(-start // _BLOCK), stop // _BLOCK  # whole blocks first to last - 1
        if first >= last:
            return max(self.values[start:stop])
        out = max(self.blocks[first:last])
        if start < first * _BLOCK:
            out = max(out, *self.values[start : first * _BLOCK])
        if last * _BLOCK < stop:
            out = max(out, *self.values[last * _BLOCK : stop])
        return out
