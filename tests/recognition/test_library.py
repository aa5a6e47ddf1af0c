"""Tests of MovementLibrary (phasemp/recognition/library.py): building it, recognising with it."""

import numpy as np
import pytest

from phasemp.demonstration import DemonstrationSplit
from phasemp.errors import InvalidParameterError, NotFittedError, UnknownNameError
from phasemp.learning.phase_fit import profile_from_samples
from phasemp.learning.promp import ProMP
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.result import METHODS

T = np.arange(0.0, 1.6, 0.01)  # [s]


# ---------------------------------------------------------------- recognition itself
@pytest.mark.parametrize("method", METHODS)
def test_the_generating_class_wins_on_samples_of_the_library_models(
    library: MovementLibrary, method: str, sampled, run
) -> None:
    rng = np.random.default_rng(0)
    for k, model in enumerate(library.models):
        # ProMP.sample with sample_timing, as a user would draw test movements; "estimate" gets
        # the phases of the movement's own profile, fitted to it independently of recognition
        for y in model.sample(2, t=T, sample_timing=True, observation_noise=True, rng=rng):
            phase = profile_from_samples(model, T, y).phase(T)
            assert run(library, method, T, y, phase).label == library.labels[k]
        for y, phase in sampled(model, rng, 2, T):
            assert run(library, method, T, y, phase).label == library.labels[k]


@pytest.mark.parametrize("method", METHODS)
def test_the_generating_class_wins_on_held_out_demonstrations(
    library: MovementLibrary, split: DemonstrationSplit, method: str, phase_of, run
) -> None:
    for demo in split.test:
        phase = phase_of(demo)  # the phase that generated the demonstration
        res = run(library, method, demo.t, demo.y, phase)
        assert res.label == demo.label
        if method == "estimate":  # the phase reported is the estimate given
            np.testing.assert_allclose(res.phase_mean, phase, atol=1e-12)


def test_the_recognised_phase_follows_the_generating_phase(
    library: MovementLibrary, sampled, run
) -> None:
    rng = np.random.default_rng(1)
    errors: dict[str, list[float]] = {"integral": [], "filter": []}
    for model in library.models:
        for y, phase in sampled(model, rng, 2, T):
            for method, errs in errors.items():
                errs.append(np.mean(np.abs(run(library, method, T, y).phase_mean - phase)))
    for method, errs in errors.items():
        assert np.mean(errs) < 0.05 and np.max(errs) < 0.12, (method, errs)


def test_shapes_are_as_documented(library: MovementLibrary, run) -> None:
    y = library.models[0].sample(1, t=T, rng=0)[0]
    n, k, j = len(T), library.n_classes, len(library.phase_grid)
    for method in METHODS:
        res = library.recognize(
            T, y, method, np.linspace(0, 1, n) if method == "estimate" else None,
            phase_posteriors=True,
        )  # fmt: skip
        assert res.class_posterior.shape == (n, k)
        assert res.log_evidence.shape == (n, k)
        assert res.class_phase_posterior.shape == (n, k, j)
        assert res.phase_posterior.shape == (n, j)
        assert res.phase_map is not None and res.phase_posterior is not None
        assert res.class_phase_posterior is not None
        assert res.phase_map.shape == res.phase_mean.shape == res.phase_std.shape == (n,)
        assert res.class_phase_moments.shape == (n, k, 2)
        assert res.class_phase_mean().shape == res.class_phase_std().shape == (n, k)
        assert len(res.predicted_labels) == n
        np.testing.assert_allclose(res.class_posterior.sum(axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(res.phase_posterior.sum(axis=1), 1.0, atol=1e-12)
        np.testing.assert_allclose(res.class_phase_posterior.sum(axis=2), 1.0, atol=1e-12)
        lean = run(library, method, T, y, np.linspace(0, 1, n))  # only asked-for posteriors
        assert lean.class_phase_posterior is None and lean.phase_map is None
        np.testing.assert_allclose(lean.phase_mean, res.phase_mean, atol=1e-12)
        np.testing.assert_allclose(lean.class_posterior, res.class_posterior, atol=1e-12)
        np.testing.assert_allclose(
            lean.class_phase_mean(), res.class_phase_posterior @ library.phase_grid, atol=1e-9
        )
    assert library.means.shape == (k, j, library.n_dims)
    assert library.chol.shape == (k, j, library.n_dims, library.n_dims)


def test_priors_are_normalised_and_shift_the_posterior(
    library: MovementLibrary, split: DemonstrationSplit, pairs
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


def test_unfitted_models_and_bad_settings_are_refused(library: MovementLibrary, pairs) -> None:
    with pytest.raises(NotFittedError):
        MovementLibrary({"a": ProMP()})
    named = pairs(library)
    for kwargs in (
        {"priors": [1, 1, 1]},
        {"priors": [1, 0, 1, 1]},
        {"phase_grid": 1},
        {"phase_grid": [0.5, 0.2]},
        {"outlier_probability": 1.0},
        {"outlier_probability": -0.1},
        {"max_log_odds": 800},
    ):
        with pytest.raises(InvalidParameterError):
            MovementLibrary(named, **kwargs)
    with pytest.raises(InvalidParameterError, match="distinct labels"):
        MovementLibrary([("a", library.models[0]), ("a", library.models[1])])


def test_an_unknown_label_lists_the_classes(library: MovementLibrary) -> None:
    with pytest.raises(UnknownNameError, match="classes are: mov1, mov2, mov3, mov4"):
        library.model("mov9")
