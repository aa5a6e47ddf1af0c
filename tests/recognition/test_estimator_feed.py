"""Tests of EstimatorFeed (phasemp/recognition/estimator_feed.py): what an estimator is shown."""

import numpy as np
import pytest

from phasemp.errors import InvalidParameterError
from phasemp.recognition.estimator_feed import EstimatorFeed


class Recorder:
    """A causal estimator that records what it is shown; phase = the time, clipped to [0, 1]."""

    def __init__(self, window: int | None = None, latest: bool = True) -> None:
        if window is not None:
            self.window = window
        if latest:
            self.estimate_latest = self._latest
        self.shown: list[tuple[np.ndarray, np.ndarray]] = []
        self.fail = False

    def __call__(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        self.shown.append((t.copy(), y.copy()))
        if self.fail:
            raise RuntimeError("estimator down")
        return np.clip(t, 0.0, 1.0)

    def _latest(self, t: np.ndarray, y: np.ndarray) -> float:
        return float(self(t, y)[-1])


def _samples(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.uniform(0.005, 0.02, n)), rng.normal(size=(n, 2))


@pytest.mark.parametrize("window", [None, 1, 5, 40])
def test_one_sample_at_a_time_shows_the_window_and_the_new_sample_in_order(window) -> None:
    t, y = _samples(300)  # more than a buffer holds: it is replaced several times
    est = Recorder(window)
    feed = EstimatorFeed(est, 2)
    for i in range(len(t)):
        phase = feed.phases(t[i : i + 1], y[i : i + 1])
        feed.commit(1)
        assert phase.shape == (1,) and phase[0] == min(t[i], 1.0)
        first = 0 if window is None else max(i - window, 0)
        np.testing.assert_array_equal(est.shown[-1][0], t[first : i + 1])
        np.testing.assert_array_equal(est.shown[-1][1], y[first : i + 1])


def test_runs_of_samples_are_shown_with_the_window_before_them() -> None:
    t, y = _samples(200, seed=1)
    est = Recorder(window=7)
    feed = EstimatorFeed(est, 2)
    start = 0
    for stop in (3, 4, 60, 61, 200):  # runs of 3, 1, 56, 1 and 139 samples
        phase = feed.phases(t[start:stop], y[start:stop])
        feed.commit(stop - start)
        first = max(start - 7, 0)
        np.testing.assert_array_equal(est.shown[-1][0], t[first:stop])
        np.testing.assert_array_equal(phase, np.clip(t[start:stop], 0.0, 1.0))
        start = stop


def test_the_estimator_gets_read_only_views_and_earlier_ones_never_change() -> None:
    t, y = _samples(150, seed=2)
    views: list[tuple[np.ndarray, np.ndarray]] = []

    class Keeper:
        window = 10

        def __call__(self, t_in: np.ndarray, y_in: np.ndarray) -> np.ndarray:
            with pytest.raises(ValueError, match="read-only"):
                t_in[0] = -1.0
            with pytest.raises(ValueError, match="read-only"):
                y_in[0, 0] = -1.0
            views.append((t_in, y_in))
            return np.full(len(t_in), 0.5)

    feed = EstimatorFeed(Keeper(), 2)
    for i in range(len(t)):
        feed.phases(t[i : i + 1], y[i : i + 1])
        feed.commit(1)
    for i, (t_seen, y_seen) in enumerate(views):  # still what they were when handed out
        first = max(i - 10, 0)
        np.testing.assert_array_equal(t_seen, t[first : i + 1])
        np.testing.assert_array_equal(y_seen, y[first : i + 1])


def test_uncommitted_samples_are_not_shown_again() -> None:
    t, y = _samples(30, seed=3)
    est = Recorder(window=4)
    feed = EstimatorFeed(est, 2)
    for i in range(10):
        feed.phases(t[i : i + 1], y[i : i + 1])
        feed.commit(1)
    est.fail = True
    with pytest.raises(RuntimeError, match="estimator down"):
        feed.phases(t[10:11] + 100.0, y[10:11] + 100.0)
    est.fail = False
    feed.phases(t[10:11], y[10:11])
    np.testing.assert_array_equal(est.shown[-1][0], t[6:11])
    np.testing.assert_array_equal(est.shown[-1][1], y[6:11])


def test_without_estimate_latest_the_estimator_is_called_and_its_last_entries_kept() -> None:
    t, y = _samples(12, seed=4)
    est = Recorder(window=3, latest=False)
    feed = EstimatorFeed(est, 2)
    for i in range(len(t)):
        np.testing.assert_array_equal(feed.phases(t[i : i + 1], y[i : i + 1]), [min(t[i], 1.0)])
        feed.commit(1)
    assert len(est.shown[-1][0]) == 4


@pytest.mark.parametrize(
    ("returned", "message"),
    [
        (np.zeros(3), r"return shape \(1,\), got \(3,\)"),
        ("abc", "expected the estimator's phase numbers, got 'abc'"),
    ],
)
def test_what_the_estimator_returns_is_checked(returned, message) -> None:
    class Bad:
        def __call__(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
            return np.zeros(len(t))

        def estimate_latest(self, t: np.ndarray, y: np.ndarray) -> object:
            return returned

    feed = EstimatorFeed(Bad(), 2)
    with pytest.raises(InvalidParameterError, match=message):
        feed.phases(np.array([0.1]), np.zeros((1, 2)))
