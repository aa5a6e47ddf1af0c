"""Tests of RecognitionStream (phasemp/recognition/stream.py): sample by sample as in one batch.

``MovementLibrary.recognize`` feeds a whole trajectory to a new stream, so its input checks are
the stream's too.
"""

import numpy as np
import pytest

from phasemp.demonstration import DemonstrationSplit
from phasemp.errors import (
    InvalidDemonstrationError,
    InvalidParameterError,
    PhasempError,
    UnknownNameError,
)
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.result import METHODS

T = np.arange(0.0, 1.6, 0.01)  # [s]


def stream_outputs(
    library: MovementLibrary, method: str, t: np.ndarray, y: np.ndarray, phase: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    stream = library.stream(method)
    outs = [
        stream.update(t[i], y[i], None if method != "estimate" else phase[i]) for i in range(len(t))
    ]
    return (
        np.array([o.class_posterior for o in outs]),
        np.array([o.phase_mean for o in outs]),
        np.array([o.phase_std for o in outs]),
    )


# ---------------------------------------------------------------- streaming
@pytest.mark.parametrize("method", METHODS)
def test_streaming_gives_the_batch_numbers(
    library: MovementLibrary, split: DemonstrationSplit, method: str, phase_of, run
) -> None:
    demo = split.test[4]
    y = demo.y.copy()
    y[10] = [3.0, -2.0]  # a far outlier
    y[20, 1] = np.nan  # partly missing
    y[30] = np.nan  # missing
    phase = np.clip(phase_of(demo) + 0.02, 0.0, 1.0)
    batch = run(library, method, demo.t, y, phase)
    post, pmean, pstd = stream_outputs(library, method, demo.t, y, phase)
    np.testing.assert_allclose(post, batch.class_posterior, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pmean, batch.phase_mean, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pstd, batch.phase_std, rtol=0, atol=1e-9)


def test_a_stream_fed_in_chunks_gives_the_batch_numbers(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[2]
    for method in ("integral", "filter"):
        batch = library.recognize(demo.t, demo.y, method, phase_posteriors=True)
        stream = library.stream(method, phase_posteriors=True)
        parts = [stream.extend(demo.t[a:b], demo.y[a:b]) for a, b in ((0, 7), (7, 40), (40, None))]
        post = np.vstack([p.class_posterior for p in parts])
        np.testing.assert_allclose(post, batch.class_posterior, rtol=0, atol=1e-12)
        assert stream.n_samples == len(demo.t)
        last = stream.last
        assert last is not None and last.label == batch.label
        n_classes, n_phase = len(library.labels), len(library.phase_grid)
        assert last.class_posterior.shape == (1, n_classes)
        assert last.class_phase_posterior.shape == (1, n_classes, n_phase)
        assert last.phase_posterior.shape == (1, n_phase)
        np.testing.assert_allclose(
            last.class_phase_posterior[0], batch.class_phase_posterior[-1], rtol=0, atol=1e-12
        )


def test_a_callable_estimator_gives_the_numbers_of_its_estimates(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[1]
    calls: list[int] = []

    def estimator(t: np.ndarray, y: np.ndarray) -> np.ndarray:
        calls.append(len(t))
        return np.clip((t - 0.3) / 0.7, 0.0, 1.0)

    expected = library.recognize(demo.t, demo.y, "estimate", estimator(demo.t, demo.y))
    batch = library.recognize(demo.t, demo.y, "estimate", estimator)
    np.testing.assert_array_equal(batch.class_posterior, expected.class_posterior)
    stream = library.stream("estimate", estimator)
    post = np.array(
        [stream.update(t, y).class_posterior for t, y in zip(demo.t, demo.y, strict=True)]
    )
    np.testing.assert_allclose(post, expected.class_posterior, rtol=0, atol=1e-12)
    assert calls[-1] == len(demo.t)  # the stream passes all samples seen so far


def test_an_estimator_with_a_window_sees_only_its_window_in_a_stream(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    class Windowed:
        window = 5

        def __init__(self) -> None:
            self.lengths: list[int] = []

        def __call__(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
            self.lengths.append(len(t))
            return np.clip(np.abs(y).sum(axis=1) / 0.3, 0.0, 1.0)  # causal: sample by sample

    demo = split.test[6]
    batch = library.recognize(demo.t, demo.y, "estimate", Windowed())
    est = Windowed()
    stream = library.stream("estimate", est)
    post = np.array(
        [stream.update(t, y).class_posterior for t, y in zip(demo.t, demo.y, strict=True)]
    )
    np.testing.assert_allclose(post, batch.class_posterior, rtol=0, atol=1e-12)
    assert max(est.lengths) <= Windowed.window + 1


# ---------------------------------------------------------------- robustness
@pytest.mark.parametrize("method", METHODS)
def test_far_outliers_give_finite_normalised_posteriors_with_no_class_at_zero(
    library: MovementLibrary, method: str, run
) -> None:
    y = library.models[0].sample(1, t=T, rng=3)[0]
    y[40:120] = [1e6, -1e6]
    est = np.linspace(0, 1, len(T)) if method == "estimate" else None
    res = library.recognize(T, y, method, est, phase_posteriors=True)
    assert res.phase_posterior is not None
    for arr in (res.class_posterior, res.phase_posterior, res.phase_mean, res.log_evidence):
        assert np.all(np.isfinite(arr))
    assert np.all(res.class_posterior > 0.0)
    np.testing.assert_allclose(res.class_posterior.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(res.phase_posterior.sum(axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("method", METHODS)
def test_missing_samples_are_skipped(
    library: MovementLibrary, split: DemonstrationSplit, method: str, phase_of, run
) -> None:
    demo = split.test[5]
    phase = np.clip(phase_of(demo), 0.0, 1.0)
    gone = np.zeros(len(demo.t), dtype=bool)
    gone[[0, 5, 6, 7, 50, len(demo.t) - 1]] = True
    y = demo.y.copy()
    y[gone] = np.nan
    full = library.recognize(demo.t, y, method, phase if method == "estimate" else None, t0=0.0)
    kept = library.recognize(
        demo.t[~gone], demo.y[~gone], method, phase[~gone] if method == "estimate" else None, t0=0.0
    )
    np.testing.assert_allclose(full.class_posterior[~gone], kept.class_posterior, atol=1e-12)
    np.testing.assert_allclose(full.phase_mean[~gone], kept.phase_mean, atol=1e-12)
    # a missing sample leaves the class posterior where it was
    np.testing.assert_allclose(full.class_posterior[6], full.class_posterior[5], atol=1e-15)


# ---------------------------------------------------------------- bad input
def test_samples_of_the_wrong_dimension_are_refused(library: MovementLibrary) -> None:
    with pytest.raises(
        InvalidDemonstrationError, match=r"expected y of shape \(3, 2\).*got shape \(3, 3\)"
    ):
        library.recognize(T[:3], np.zeros((3, 3)))
    with pytest.raises(InvalidDemonstrationError, match=r"shape \(2,\), got shape \(3,\)"):
        library.stream().update(0.0, np.zeros(3))


def test_times_that_decrease_are_refused(library: MovementLibrary) -> None:
    t = np.array([0.0, 0.1, 0.05, 0.2])
    with pytest.raises(
        InvalidDemonstrationError, match="strictly increasing, got a decrease at index 2"
    ):
        library.recognize(t, np.zeros((4, 2)))
    stream = library.stream()
    stream.update(0.5, [0.0, 0.0])
    with pytest.raises(
        InvalidDemonstrationError, match=r"after the previous sample's t = 0.5, got 0.4"
    ):
        stream.update(0.4, [0.0, 0.0])


def test_an_unknown_method_lists_the_methods(library: MovementLibrary) -> None:
    with pytest.raises(
        UnknownNameError,
        match="unknown recognition method 'viterbi'; methods are: estimate, filter, integral",
    ):
        library.recognize(T[:2], np.zeros((2, 2)), "viterbi")


def test_estimates_are_required_for_the_estimate_method_only(library: MovementLibrary) -> None:
    with pytest.raises(InvalidParameterError, match="needs phase estimates"):
        library.recognize(T[:2], np.zeros((2, 2)), "estimate")
    with pytest.raises(InvalidParameterError, match=r"shape \(2,\), got shape \(3,\)"):
        library.recognize(T[:2], np.zeros((2, 2)), "estimate", [0.1, 0.2, 0.3])
    with pytest.raises(InvalidParameterError, match="method 'estimate' only"):
        library.recognize(T[:2], np.zeros((2, 2)), "integral", [0.1, 0.2])
    with pytest.raises(PhasempError):
        library.recognize(T[:2], np.array([[0.0, np.inf], [0.0, 0.0]]))
