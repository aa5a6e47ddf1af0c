import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import norm

from phasemp.datasets import Demonstration, DemonstrationSplit, reaching
from phasemp.errors import (
    InvalidDemonstrationError,
    InvalidParameterError,
    NotFittedError,
    PhasempError,
    UnknownNameError,
)
from phasemp.learning.promp import ProMP
from phasemp.learning.recognition import MovementLibrary
from phasemp.learning.recognition_result import RecognitionResult

METHODS = ("integral", "estimate", "filter")
T = np.arange(0.0, 1.6, 0.01)  # [s]


@pytest.fixture(scope="module")
def split() -> DemonstrationSplit:
    return reaching(seed=0, n_train_per_class=10, n_test_per_class=3)


@pytest.fixture(scope="module")
def library(split: DemonstrationSplit) -> MovementLibrary:
    return MovementLibrary.fit({label: split.by_label(label) for label in split.labels})


def pairs(library: MovementLibrary) -> list[tuple[str, ProMP]]:
    return list(zip(library.labels, library.models, strict=True))


def phase_of(demo: Demonstration) -> np.ndarray:
    assert demo.phase is not None
    return demo.phase


def sampled(
    model: ProMP, rng: np.random.Generator, n: int = 3
) -> list[tuple[np.ndarray, np.ndarray]]:
    """(y, phase) drawn from a model with a timing drawn from its training profiles."""
    out = []
    for profile in model.sample_timing(n, rng):
        phase = profile.phase(T)
        y = model.sample(1, phase, observation_noise=True, rng=rng)[0]
        out.append((y, phase))
    return out


def run(
    library: MovementLibrary,
    method: str,
    t: np.ndarray,
    y: np.ndarray,
    phase: np.ndarray | None = None,
) -> RecognitionResult:
    return library.recognize(t, y, method, phase if method == "estimate" else None)


def stream_outputs(
    library: MovementLibrary, method: str, t: np.ndarray, y: np.ndarray, phase: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    stream = library.stream(method)
    outs = [
        stream.update(t[i], y[i], None if method != "estimate" else phase[i]) for i in range(len(t))
    ]
    return (
        np.array([o.class_posterior for o in outs]),
        np.array([o.phase_map for o in outs]),
        np.array([o.phase_mean for o in outs]),
    )


# ---------------------------------------------------------------- recognition itself
@pytest.mark.parametrize("method", METHODS)
def test_the_generating_class_wins_on_samples_of_the_library_models(
    library: MovementLibrary, method: str
) -> None:
    rng = np.random.default_rng(0)
    for k, model in enumerate(library.models):
        # ProMP.sample with sample_timing, as a user would draw test movements
        for y in model.sample(2, t=T, sample_timing=True, observation_noise=True, rng=rng):
            phase = library.recognize(T, y, "filter").phase_mean
            assert run(library, method, T, y, phase).label == library.labels[k]
        for y, phase in sampled(model, rng, 2):
            assert run(library, method, T, y, phase).label == library.labels[k]


def test_the_recognised_phase_follows_the_generating_phase(library: MovementLibrary) -> None:
    rng = np.random.default_rng(1)
    errors: dict[str, list[float]] = {"integral": [], "filter": []}
    for model in library.models:
        for y, phase in sampled(model, rng, 2):
            for method, errs in errors.items():
                errs.append(np.mean(np.abs(run(library, method, T, y).phase_mean - phase)))
    for method, errs in errors.items():
        assert np.mean(errs) < 0.05 and np.max(errs) < 0.12, (method, errs)


def test_shapes_are_as_documented(library: MovementLibrary) -> None:
    y = library.models[0].sample(1, t=T, rng=0)[0]
    n, k, j = len(T), library.n_classes, len(library.phase_grid)
    for method in METHODS:
        res = run(library, method, T, y, np.linspace(0, 1, n))
        assert res.class_posterior.shape == (n, k)
        assert res.log_evidence.shape == (n, k)
        assert res.class_phase_posterior.shape == (n, k, j)
        assert res.phase_posterior.shape == (n, j)
        assert res.phase_map.shape == res.phase_mean.shape == (n,)
        assert res.class_phase_mean().shape == res.class_phase_std().shape == (n, k)
        assert len(res.predicted_labels) == n
        np.testing.assert_allclose(res.class_posterior.sum(axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(res.phase_posterior.sum(axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(res.class_phase_posterior.sum(axis=2), 1.0, atol=1e-12)
    assert library.means.shape == (k, j, library.n_dims)
    assert library.chol.shape == (k, j, library.n_dims, library.n_dims)


def test_the_integral_matches_a_plain_loop_over_classes_and_phases(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[0]
    lib = MovementLibrary(pairs(library), sample_log_floor=1e300)
    res = lib.recognize(demo.t, demo.y)
    grid = lib.phase_grid
    expected = np.empty((len(demo.t), lib.n_classes))
    for n in range(len(demo.t)):
        for k, model in enumerate(lib.models):
            mean, cov = model.mean(grid), model.cov(grid, observation_noise=True)
            log_n = [
                -0.5 * (r @ np.linalg.solve(c, r) + np.linalg.slogdet(2 * np.pi * c)[1])
                for r, c in zip(demo.y[n] - mean, cov, strict=True)
            ]
            w = model.phase_distribution_.weights(demo.t[n : n + 1], grid)[0]
            with np.errstate(divide="ignore"):
                expected[n, k] = logsumexp(np.array(log_n) + np.log(w))
    cum = np.cumsum(expected, axis=0) + lib.log_prior
    np.testing.assert_allclose(res.log_evidence, cum, rtol=1e-9, atol=1e-6)


def test_the_phase_prior_equals_the_phase_distribution_weights(library: MovementLibrary) -> None:
    t = np.array([0.0, 0.2, 0.5, 0.9, 3.0])
    log_w = library.observation_model.log_phase_prior(t)  # (n_phase, n_steps, n_classes)
    for k, model in enumerate(library.models):
        w = model.phase_distribution_.weights(t, library.phase_grid)
        np.testing.assert_allclose(np.exp(log_w[:, :, k]).T, w, atol=1e-12)


def test_priors_are_normalised_and_shift_the_posterior(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    named = pairs(library)
    lib = MovementLibrary(named, priors=[1.0, 1.0, 1.0, 7.0])
    np.testing.assert_allclose(lib.priors, [0.1, 0.1, 0.1, 0.7])
    demo = split.test[0]
    flat = library.recognize(demo.t[:1], demo.y[:1]).class_posterior[0]
    biased = lib.recognize(demo.t[:1], demo.y[:1]).class_posterior[0]
    assert biased[3] > flat[3]
    by_name = MovementLibrary(named, priors=dict(zip(library.labels, [1, 1, 1, 7], strict=True)))
    np.testing.assert_allclose(by_name.priors, lib.priors)


# ---------------------------------------------------------------- streaming
@pytest.mark.parametrize("method", METHODS)
def test_streaming_gives_the_batch_numbers(
    library: MovementLibrary, split: DemonstrationSplit, method: str
) -> None:
    demo = split.test[4]
    y = demo.y.copy()
    y[10] = [3.0, -2.0]  # a far outlier
    y[20, 1] = np.nan  # partly missing
    y[30] = np.nan  # missing
    phase = np.clip(phase_of(demo) + 0.02, 0.0, 1.0)
    batch = run(library, method, demo.t, y, phase)
    post, pmap, pmean = stream_outputs(library, method, demo.t, y, phase)
    np.testing.assert_allclose(post, batch.class_posterior, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pmap, batch.phase_map, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pmean, batch.phase_mean, rtol=0, atol=1e-12)


def test_a_stream_fed_in_chunks_gives_the_batch_numbers(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[2]
    for method in ("integral", "filter"):
        batch = library.recognize(demo.t, demo.y, method)
        stream = library.stream(method)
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
    library: MovementLibrary, method: str
) -> None:
    y = library.models[0].sample(1, t=T, rng=3)[0]
    y[40:120] = [1e6, -1e6]
    res = run(library, method, T, y, np.linspace(0, 1, len(T)))
    for arr in (res.class_posterior, res.phase_posterior, res.phase_mean, res.log_evidence):
        assert np.all(np.isfinite(arr))
    assert np.all(res.class_posterior > 0.0)
    np.testing.assert_allclose(res.class_posterior.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(res.phase_posterior.sum(axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("method", ["integral", "estimate"])
def test_missing_samples_are_skipped(
    library: MovementLibrary, split: DemonstrationSplit, method: str
) -> None:
    demo = split.test[5]
    phase = np.clip(phase_of(demo), 0.0, 1.0)
    gone = np.zeros(len(demo.t), dtype=bool)
    gone[[0, 5, 6, 7, 50, len(demo.t) - 1]] = True
    y = demo.y.copy()
    y[gone] = np.nan
    full = run(library, method, demo.t, y, phase)
    kept = run(library, method, demo.t[~gone], demo.y[~gone], phase[~gone])
    np.testing.assert_allclose(full.class_posterior[~gone], kept.class_posterior, atol=1e-12)
    np.testing.assert_allclose(full.phase_mean[~gone], kept.phase_mean, atol=1e-12)
    # a missing sample leaves the class posterior where it was
    np.testing.assert_allclose(full.class_posterior[6], full.class_posterior[5], atol=1e-15)


def test_the_filter_keeps_its_class_posterior_over_missing_samples(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[5]
    y = demo.y.copy()
    y[30:40] = np.nan
    res = library.recognize(demo.t, y, "filter")
    assert np.all(np.isfinite(res.phase_posterior))
    np.testing.assert_allclose(res.class_posterior[30:40], res.class_posterior[[29] * 10])
    assert np.all(np.diff(res.phase_mean[29:41]) >= 0)  # the phase keeps moving on


def test_partly_missing_samples_use_the_marginal_of_the_observed_dimensions(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[3]
    t, y = demo.t[:6], demo.y[:6].copy()
    y[:, 1] = np.nan
    lib = MovementLibrary(pairs(library), sample_log_floor=1e300)
    res = lib.recognize(t, y)
    grid = lib.phase_grid
    expected = np.empty((len(t), lib.n_classes))
    for k, model in enumerate(lib.models):
        mean = model.mean(grid)[:, 0]
        std = np.sqrt(model.cov(grid, observation_noise=True)[:, 0, 0])
        w = model.phase_distribution_.weights(t, grid)
        with np.errstate(divide="ignore"):
            expected[:, k] = logsumexp(norm.logpdf(y[:, :1], mean, std) + np.log(w), axis=1)
    np.testing.assert_allclose(res.log_evidence, np.cumsum(expected, 0) + lib.log_prior)


def test_the_filter_phase_never_runs_backwards(library: MovementLibrary) -> None:
    rng = np.random.default_rng(5)
    for model in library.models:
        for y, _ in sampled(model, rng, 2):
            res = library.recognize(T, y, "filter")
            assert np.all(np.diff(res.phase_mean) >= 0)
            assert np.all(np.diff(res.phase_map) >= 0)
    transitions, landing = library.phase_filter.moves(0.01)
    np.testing.assert_allclose(landing.sum(axis=1), 1.0)
    for trans in transitions:
        np.testing.assert_allclose(trans.sum(axis=1), 1.0)
        assert np.all(np.tril(trans, -1) == 0)  # no mass below the diagonal


# ---------------------------------------------------------------- bad input
def test_models_of_different_dimensions_are_refused(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    flat = ProMP().fit([(d.t, d.y[:, :1]) for d in split.by_label("mov1")])
    with pytest.raises(InvalidParameterError, match="expected every model to have 2 dim.*got 1"):
        MovementLibrary({"a": library.models[0], "b": flat})


def test_an_empty_library_is_refused() -> None:
    with pytest.raises(InvalidParameterError, match="at least one model.*got none"):
        MovementLibrary({})


def test_unfitted_models_and_bad_settings_are_refused(library: MovementLibrary) -> None:
    with pytest.raises(NotFittedError):
        MovementLibrary({"a": ProMP()})
    named = pairs(library)
    for kwargs in (
        {"priors": [1, 1, 1]},
        {"priors": [1, 0, 1, 1]},
        {"phase_grid": 1},
        {"phase_grid": [0.5, 0.2]},
        {"sample_log_floor": 0.0},
        {"max_log_odds": 800},
    ):
        with pytest.raises(InvalidParameterError):
            MovementLibrary(named, **kwargs)
    with pytest.raises(InvalidParameterError, match="distinct labels"):
        MovementLibrary([("a", library.models[0]), ("a", library.models[1])])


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


def test_an_unknown_method_or_label_lists_the_valid_ones(library: MovementLibrary) -> None:
    with pytest.raises(
        UnknownNameError,
        match="unknown recognition method 'viterbi'; methods are: estimate, filter, integral",
    ):
        library.recognize(T[:2], np.zeros((2, 2)), "viterbi")
    with pytest.raises(UnknownNameError, match="classes are: mov1, mov2, mov3, mov4"):
        library.model("mov9")


def test_estimates_are_required_for_the_estimate_method_only(library: MovementLibrary) -> None:
    with pytest.raises(InvalidParameterError, match="needs phase estimates"):
        library.recognize(T[:2], np.zeros((2, 2)), "estimate")
    with pytest.raises(InvalidParameterError, match=r"shape \(2,\), got shape \(3,\)"):
        library.recognize(T[:2], np.zeros((2, 2)), "estimate", [0.1, 0.2, 0.3])
    with pytest.raises(InvalidParameterError, match="method 'estimate' only"):
        library.recognize(T[:2], np.zeros((2, 2)), "integral", [0.1, 0.2])
    with pytest.raises(PhasempError):
        library.recognize(T[:2], np.array([[0.0, np.inf], [0.0, 0.0]]))


def test_samples_without_an_estimate_fall_back_to_the_integral(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[8]
    est = np.clip(phase_of(demo), 0.0, 1.0)
    est[:20] = np.nan
    mixed = library.recognize(demo.t, demo.y, "estimate", est)
    integral = library.recognize(demo.t[:20], demo.y[:20], "integral")
    np.testing.assert_allclose(mixed.class_posterior[:20], integral.class_posterior, atol=1e-12)
    np.testing.assert_allclose(mixed.phase_mean[20:], est[20:], atol=1e-12)
