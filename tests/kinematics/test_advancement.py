"""Window maxima and certified steps against their direct evaluation."""

from __future__ import annotations

import numpy as np

from phasemp.kinematics.advancement import WindowMax, certified_samples


def test_window_maxima_equal_the_maximum_of_the_window():
    rng = np.random.default_rng(4)
    for n in (1, 63, 64, 65, 300):
        speed = rng.exponential(1.0, n) * (rng.random(n) > 0.2)  # zeros, as at rest
        window = WindowMax(speed)
        for _ in range(200):
            start = int(rng.integers(0, n))
            stop = int(rng.integers(start + 1, n + 1))
            assert window(start, stop) == speed[start:stop].max()


def test_no_skipped_sample_can_reach_the_margin():
    """Within the certified step, the gap closed at the bound stays below the reach."""
    rng = np.random.default_rng(8)
    speed = rng.exponential(0.5, 500)
    window, dt = WindowMax(speed), 1e-3
    for _ in range(200):
        k, reach = int(rng.integers(0, 500)), float(rng.exponential(0.002))
        step = certified_samples(reach, window, k, dt)
        assert step >= 1
        if step > 1:
            closed = np.cumsum(speed[k : k + step - 1]) * dt  # at most this much by k + step - 1
            assert closed[-1] <= reach * (1.0 + 1e-12)
    assert certified_samples(np.inf, window, 3, dt) == 500
    assert certified_samples(0.0, window, 3, dt) == 1
    assert certified_samples(0.01, WindowMax(np.zeros(50)), 3, dt) == 50
