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


# ---------------------------------------------------------------- glitches and clocks
def _given(method: str, phase: np.ndarray) -> np.ndarray | None:
    return phase if method == "estimate" else None


@pytest.mark.parametrize("method", METHODS)
def test_a_glitch_of_1e8_changes_no_label_and_costs_only_its_sample(
    library: MovementLibrary, split: DemonstrationSplit, method: str, phase_of
) -> None:
    """A glitch is worth a lost sample: no method can know what the sensor would have said.

    Against the glitch-free recording the posterior is back within 0.01 within 5 samples where
    the recognition has settled (sample 60); at sample 5, while it is still open, the one
    sample's evidence that is lost moves it by up to a few hundredths for good, exactly as if
    the sample had been dropped (NaN), which is what is asserted there.
    """
    demo = split.test[4]
    phase = np.clip(phase_of(demo), 0.0, 1.0)
    clean = library.recognize(demo.t, demo.y, method, _given(method, phase))
    for at in (5, 60):  # at sample 5, as in the report, and while the movement goes on
        y = demo.y.copy()
        y[at] = [1e8, -1e8]
        res = library.recognize(demo.t, y, method, _given(method, phase))
        assert np.all(np.isfinite(res.class_posterior)) and np.all(np.isfinite(res.phase_mean))
        assert res.label == clean.label == demo.label
        y[at] = np.nan
        lost = library.recognize(demo.t, y, method, _given(method, phase))
        np.testing.assert_allclose(res.class_posterior, lost.class_posterior, atol=0.01)
        np.testing.assert_allclose(res.phase_mean, lost.phase_mean, atol=0.01)
        odds = res.log_evidence[at + 1 :] - res.log_evidence[at + 1 :, [0]]
        assert np.ptp(odds, axis=0).max() > 10.0  # later samples still count: not frozen
    gap = np.abs(res.class_posterior[60 + 5 :] - clean.class_posterior[60 + 5 :]).max()
    assert gap <= 0.01


@pytest.mark.parametrize("method", METHODS)
def test_one_sample_moves_the_log_odds_by_at_most_the_documented_bound(
    library: MovementLibrary, split: DemonstrationSplit, method: str, phase_of
) -> None:
    demo = split.test[2]
    rng = np.random.default_rng(4)
    y = demo.y + rng.normal(0.0, 0.02, demo.y.shape) * (rng.uniform(size=(len(demo.t), 1)) < 0.2)
    y[::17] = rng.normal(0.0, 5.0, (len(y[::17]), 2))  # far outliers
    bound = library.evidence.max_sample_log_odds
    res = library.recognize(demo.t, y, method, _given(method, np.clip(phase_of(demo), 0, 1)))
    inc = np.diff(res.log_evidence, axis=0)
    spread = inc.max(axis=1) - inc.min(axis=1)
    assert np.all(spread <= bound + 1e-9)
    assert 0 < bound < 50  # a handful of samples decide, none alone


@pytest.mark.parametrize("method", METHODS)
def test_a_clock_offset_of_5_s_changes_nothing_when_t0_is_given(
    library: MovementLibrary, split: DemonstrationSplit, method: str, phase_of
) -> None:
    for demo in split.test[::3]:
        phase = _given(method, np.clip(phase_of(demo), 0.0, 1.0))
        base = library.recognize(demo.t, demo.y, method, phase, t0=0.0)
        shifted = library.recognize(demo.t + 5.0, demo.y, method, phase, t0=5.0)
        np.testing.assert_allclose(shifted.class_posterior, base.class_posterior, atol=1e-6)
        np.testing.assert_allclose(shifted.phase_mean, base.phase_mean, atol=1e-6)
        assert shifted.predicted_labels == base.predicted_labels
        np.testing.assert_array_equal(shifted.t, demo.t + 5.0)  # the caller's clock
        # By default the clock starts at the first sample: the recordings start at 0.
        default = library.recognize(demo.t + 5.0, demo.y, method, phase)
        np.testing.assert_allclose(default.class_posterior, base.class_posterior, atol=1e-6)


# ---------------------------------------------------------------- failed updates
def test_a_failing_estimator_leaves_the_stream_unchanged(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[1]
    seen: list[np.ndarray] = []

    class Flaky:
        def __init__(self) -> None:
            self.mode = "ok"

        def __call__(self, t: np.ndarray, y: np.ndarray) -> np.ndarray:
            seen.append(t.copy())
            if self.mode == "raise":
                raise RuntimeError("sensor driver died")
            if self.mode == "shape":
                return np.zeros(len(t) + 1)
            return np.clip(t / 1.2, 0.0, 1.0)

    est = Flaky()
    stream = library.stream("estimate", est)
    for i in range(3):
        stream.update(demo.t[i], demo.y[i])
    before = (stream.n_samples, stream.last)
    for mode, error in (("raise", RuntimeError), ("shape", InvalidParameterError)):
        est.mode = mode
        with pytest.raises(error):
            stream.update(demo.t[3], demo.y[3])
        assert stream.n_samples == before[0]
        assert stream.last is not None and before[1] is not None
        np.testing.assert_array_equal(stream.last.class_posterior, before[1].class_posterior)
    est.mode = "ok"
    stream.update(demo.t[3], demo.y[3])
    np.testing.assert_allclose(seen[-1], demo.t[:4] - demo.t[0])  # no rejected sample kept
    batch = library.recognize(demo.t[:4], demo.y[:4], "estimate", Flaky())
    np.testing.assert_allclose(stream.last.class_posterior, batch.class_posterior[-1:], atol=1e-12)


def test_phase_estimates_outside_the_unit_interval_are_refused(library: MovementLibrary) -> None:
    y = np.zeros((3, 2))
    for bad in ([0.1, 7.0, 0.2], [-1.0, 0.5, 2.0]):
        with pytest.raises(InvalidParameterError, match=r"in \[0, 1\].*got (7.0 at sample 1|-1.0)"):
            library.recognize(T[:3], y, "estimate", bad)
        with pytest.raises(InvalidParameterError, match=r"in \[0, 1\]"):
            library.recognize(T[:3], y, "estimate", lambda t, _y, b=bad: np.array(b))
    stream = library.stream("estimate")
    with pytest.raises(InvalidParameterError, match="got 7.0 at sample 0"):
        stream.update(0.0, [0.0, 0.0], phase=7.0)
    assert stream.n_samples == 0
    # NaN and inf mean "no estimate": those samples fall back to the integral.
    mixed = library.recognize(T[:3], y, "estimate", [np.nan, np.inf, 0.5])
    integral = library.recognize(T[:2], y[:2], "integral")
    np.testing.assert_allclose(mixed.class_posterior[:2], integral.class_posterior, atol=1e-12)


def test_values_that_are_not_numbers_raise_phasemp_errors(library: MovementLibrary) -> None:
    stream = library.stream("estimate")
    with pytest.raises(
        InvalidDemonstrationError, match="expected t a number in \\[s\\], got 'abc'"
    ):
        stream.update("abc", [0.0, 0.0])  # type: ignore[arg-type]
    with pytest.raises(InvalidDemonstrationError, match="expected y numbers"):
        stream.update(0.0, ["a", "b"])
    with pytest.raises(InvalidParameterError, match="expected phase numbers"):
        stream.update(0.0, [0.0, 0.0], phase="x")  # type: ignore[arg-type]
    with pytest.raises(InvalidDemonstrationError, match="expected t numbers"):
        library.recognize(["a", "b"], np.zeros((2, 2)))
    assert stream.n_samples == 0


# ---------------------------------------------------------------- one sample against a run
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("offset", [None, 5.0])
def test_updates_give_the_batch_numbers_with_glitches_gaps_clocks_and_posteriors(
    library: MovementLibrary, split: DemonstrationSplit, method: str, offset, phase_of
) -> None:
    """Each update against the batch's row: a glitch of 1e8, gaps, a clock origin t0."""
    demo = split.test[9]
    t = demo.t + (0.0 if offset is None else offset)
    y = demo.y.copy()
    y[6] = [1e8, -1e8]
    y[[15, 16], 1] = np.nan
    y[25] = np.nan
    phase = np.clip(phase_of(demo), 0.0, 1.0) if method == "estimate" else None
    if phase is not None:
        phase[[2, 40]] = np.nan  # no estimate: the integral stands in
    t0 = None if offset is None else offset - 0.05
    batch = library.recognize(t, y, method, phase, t0=t0, phase_posteriors=True)
    stream = library.stream(method, t0=t0, phase_posteriors=True)
    for i in range(len(t)):
        out = stream.update(t[i], y[i], None if phase is None else phase[i])
        np.testing.assert_allclose(out.class_posterior, batch.class_posterior[i], atol=1e-12)
        assert out.phase_mean == pytest.approx(batch.phase_mean[i], abs=1e-12)
        assert out.phase_std == pytest.approx(batch.phase_std[i], abs=1e-9)
    last = stream.last
    assert last is not None and stream.t0 == (t[0] if t0 is None else t0)
    # The filter prunes the classes out of the race (here 700 nats behind) by how the samples
    # came: their evidence differs by what that drops (1e-4 nats), their posterior sits at its
    # floor either way.
    if method != "filter":
        np.testing.assert_allclose(last.log_evidence[0], batch.log_evidence[-1], rtol=1e-13)
    np.testing.assert_allclose(last.phase_posterior[0], batch.phase_posterior[-1], atol=1e-12)
    np.testing.assert_array_equal(last.phase_map, batch.phase_map[-1:])


def test_a_stream_with_the_phase_estimator_gives_the_batch_numbers(
    library: MovementLibrary, split: DemonstrationSplit, fitted_estimator
) -> None:
    """One sample at a time through estimate_latest and its window, against one call."""
    demo = split.test[10]
    y = demo.y.copy()
    y[12] = np.nan  # the windows that hold it give no estimate: the integral stands in
    batch = library.recognize(demo.t, y, "estimate", fitted_estimator)
    stream = library.stream("estimate", fitted_estimator)
    post = np.array(
        [stream.update(t, row).class_posterior for t, row in zip(demo.t, y, strict=True)]
    )
    np.testing.assert_allclose(post, batch.class_posterior, atol=1e-12)
    estimates = fitted_estimator.predict(demo.t - demo.t[0], y)
    assert np.isnan(estimates).sum() == fitted_estimator.window  # both paths were taken


@pytest.mark.parametrize("method", METHODS)
def test_refused_updates_leave_the_stream_as_it_was(
    library: MovementLibrary, split: DemonstrationSplit, method: str, phase_of
) -> None:
    demo = split.test[11]
    phase = np.clip(phase_of(demo), 0.0, 1.0)
    given = method == "estimate"
    clean = library.stream(method)
    stream = library.stream(method)
    bad = [
        ({"t": demo.t[0] - 1.0}, InvalidDemonstrationError),  # not after the previous
        ({"y": [np.inf, 0.0]}, InvalidDemonstrationError),
        ({"y": [0.0, 0.0, 0.0]}, InvalidDemonstrationError),
        ({"phase": 1.5 if given else 0.5}, InvalidParameterError),
    ]
    for i in range(30):
        args = {"t": demo.t[i], "y": demo.y[i], "phase": phase[i] if given else None}
        if i > 0:
            change, error = bad[i % len(bad)]
            with pytest.raises(error):
                stream.update(**{**args, **change})
        a, b = stream.update(**args), clean.update(**args)
        np.testing.assert_array_equal(a.class_posterior, b.class_posterior)
        assert (a.phase_mean, a.phase_std) == (b.phase_mean, b.phase_std)
    assert stream.n_samples == clean.n_samples == 30
