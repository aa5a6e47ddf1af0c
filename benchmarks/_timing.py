"""Shared timing helper for the benchmark scripts: medians over repeated runs."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np


def median_seconds(fn: Callable[[], object], repeats: int, number: int = 1) -> float:
    """Median over ``repeats`` runs of the time per call of ``fn`` (called ``number`` times)."""
    fn()  # warm up caches and lazy imports
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - start) / number)
    return float(np.median(times))


def interleaved_ratio(
    ours: Callable[[], object], theirs: Callable[[], object], repeats: int, number: int = 1
) -> tuple[float, float, float]:
    """Median times of two functions timed in alternation, and the median of their ratios.

    Alternating the two within each repeat makes the ratio robust to the machine's load
    changing during the run.

    Returns:
        (median seconds per call of ``ours``, of ``theirs``, median of the per-repeat ratios).
    """
    ours()
    theirs()
    a, b = [], []
    for _ in range(repeats):
        for fn, out in ((ours, a), (theirs, b)):
            start = time.perf_counter()
            for _ in range(number):
                fn()
            out.append((time.perf_counter() - start) / number)
    ratios = np.array(a) / np.array(b)
    return float(np.median(a)), float(np.median(b)), float(np.median(ratios))


NOISE_NOTE = (
    "medians over repeated runs on a shared 2-core machine; expect +-20 % between runs, "
    "compare the ratios rather than the absolute numbers"
)
