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


NOISE_NOTE = (
    "medians over repeated runs on a shared 2-core machine; expect +-20 % between runs, "
    "compare the ratios rather than the absolute numbers"
)
