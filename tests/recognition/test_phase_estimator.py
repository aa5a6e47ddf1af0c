"""Tests of PhaseEstimator (phasemp/recognition/phase_estimator.py), the paper's perception."""

import copy
from types import SimpleNamespace

import numpy as np
import pytest

from phasemp.demonstration import Demonstration
from phasemp.errors import InvalidParameterError, NotFittedError
from phasemp.learning import ProMP
from phasemp.recognition.phase_estimator import PhaseEstimator, _windows


# ---------------------------------------------------------------- training
def test_training_keeps_the_weights_of_lowest_validation_error(fitted_estimator):
    hist = fitted_estimator.history_
    assert np.all(np.diff(hist.loss) < 0)
    assert len(hist.val_loss) == len(hist.loss)
    assert hist.val_loss[hist.best] == min(hist.val_loss)


def test_the_same_seed_gives_the_same_estimator(estimator_data, small_settings):
    train, profiles, _, _ = estimator_data
    source = SimpleNamespace(profiles_=profiles)
    first, again, other = (
        PhaseEstimator(**{**small_settings, "max_iter": 3}, seed=seed).fit(train, source)
        for seed in (4, 4, 5)
    )
    np.testing.assert_array_equal(again.weights_, first.weights_)
    assert not np.array_equal(other.weights_, first.weights_)


# ---------------------------------------------------------------- accuracy and causality
def test_recovers_a_known_phase_profile_on_held_out_demonstrations(
    estimator_data, fitted_estimator
):
    _, _, test, test_profiles = estimator_data
    errors = [
        np.mean(np.abs(fitted_estimator.predict(d.t, d.y) - p.phase(d.t)))
        for d, p in zip(test, test_profiles, strict=True)
    ]
    assert np.mean(errors) < 0.05


def test_estimates_are_causal_and_in_the_unit_interval(estimator_data, fitted_estimator):
    demo = estimator_data[2][0]
    phase = fitted_estimator.predict(demo.t, demo.y)
    assert phase.shape == (demo.n_steps,)
    assert np.all((phase > 0) & (phase < 1))
    changed = demo.y.copy()
    changed[40:] += 0.1
    np.testing.assert_array_equal(fitted_estimator.predict(demo.t, changed)[:40], phase[:40])
    np.testing.assert_array_equal(fitted_estimator(demo.t[:40], demo.y[:40]), phase[:40])


def test_estimate_on_growing_prefixes_matches_predict_on_the_whole(
    estimator_data, fitted_estimator
):
    demo, other = estimator_data[2][0], estimator_data[2][1]
    whole = fitted_estimator.predict(demo.t, demo.y)
    for n in (1, 2, 7, 7, 30, demo.n_steps, demo.n_steps):
        np.testing.assert_allclose(
            fitted_estimator.estimate(demo.t[:n], demo.y[:n]), whole[:n], atol=1e-12
        )
    np.testing.assert_allclose(
        fitted_estimator(other.t, other.y), fitted_estimator.predict(other.t, other.y), atol=1e-12
    )
    changed = demo.y.copy()
    changed[3] += 0.05
    np.testing.assert_allclose(
        fitted_estimator.estimate(demo.t, changed),
        fitted_estimator.predict(demo.t, changed),
        atol=1e-12,
    )


def test_weights_set_anew_are_used_at_once(estimator_data, fitted_estimator):
    """The estimator splits its weights by layer once; new weights are split anew."""
    demo = estimator_data[2][0]
    est = copy.deepcopy(fitted_estimator)
    before = est.estimate_latest(demo.t, demo.y)
    est.weights_ = 0.5 * fitted_estimator.weights_
    inputs = est._normalise(_windows(demo.t, demo.y, est.window))
    expected = est.network.forward(est.weights_, inputs)
    np.testing.assert_array_equal(est.predict(demo.t, demo.y), expected)
    assert est.estimate_latest(demo.t, demo.y) != before


def test_a_window_longer_than_the_demonstration_is_edge_padded(fitted_estimator):
    t, y = np.array([0.0, 0.01, 0.02]), np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])
    rows = _windows(t, y, 5)
    assert rows.shape == (3, 11)
    np.testing.assert_array_equal(rows[0], [0.0] + [0.0, 1.0] * 5)
    np.testing.assert_array_equal(rows[2], [0.02] + [0.0, 1.0] * 3 + [2.0, 3.0, 4.0, 5.0])
    assert np.all(np.isfinite(fitted_estimator.estimate(t, y)))
    assert fitted_estimator.predict(t[:1], y[:1]).shape == (1,)


def test_the_last_window_alone_is_the_last_row_of_all_windows():
    """A stream's update asks for the last row only (its own path): the same row, padded too."""
    rng = np.random.default_rng(2)
    for n in (1, 4, 19, 20, 21, 60):
        t, y = np.sort(rng.random(n)), rng.normal(size=(n, 3))
        np.testing.assert_array_equal(_windows(t, y, 20, n - 1), _windows(t, y, 20)[-1:])


def test_missing_samples_give_nan_for_the_windows_that_hold_them(estimator_data, fitted_estimator):
    demo = estimator_data[2][0]
    y = demo.y.copy()
    y[30, 1] = np.nan
    phase = fitted_estimator.predict(demo.t, y)
    assert np.all(np.isnan(phase[30:35])) and np.all(np.isfinite(np.delete(phase, range(30, 35))))


# ---------------------------------------------------------------- files
def test_a_loaded_estimator_gives_identical_outputs(estimator_data, fitted_estimator, tmp_path):
    path = tmp_path / "estimator.npz"
    fitted_estimator.save(path)
    loaded = PhaseEstimator.load(path)
    for demo in estimator_data[2]:
        np.testing.assert_array_equal(
            loaded.predict(demo.t, demo.y), fitted_estimator.predict(demo.t, demo.y)
        )
    for name in ("loss", "val_loss", "mu", "best", "stop", "rejected"):
        np.testing.assert_array_equal(
            getattr(loaded.history_, name), getattr(fitted_estimator.history_, name)
        )
    np.testing.assert_array_equal(loaded.validation_demos_, fitted_estimator.validation_demos_)


def test_a_loaded_estimator_keeps_its_training_settings(estimator_data, small_settings, tmp_path):
    train, profiles, _, _ = estimator_data
    settings = {**small_settings, "max_iter": 2, "augment": 1, "weight_decay": 0.25}
    PhaseEstimator(**settings).fit(train, SimpleNamespace(profiles_=profiles)).save(
        tmp_path / "a.npz"
    )
    loaded = PhaseEstimator.load(tmp_path / "a.npz")
    assert (loaded.augment, loaded.weight_decay) == (1, 0.25)
    # A file written before these were saved was trained without either (the defaults then).
    with np.load(tmp_path / "a.npz", allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files if k not in ("augment", "weight_decay")}
    np.savez(tmp_path / "old.npz", **arrays)
    old = PhaseEstimator.load(tmp_path / "old.npz")
    assert (old.augment, old.weight_decay) == (0, 0.0)
    np.testing.assert_array_equal(old.weights_, loaded.weights_)


# ---------------------------------------------------------------- errors
def test_wrong_n_dims_is_refused_with_expected_and_got(fitted_estimator):
    with pytest.raises(
        InvalidParameterError, match=r"expected y of shape \(n_steps, 2\).*got shape \(10, 3\)"
    ):
        fitted_estimator.predict(np.arange(10) * 0.01, np.zeros((10, 3)))
    with pytest.raises(InvalidParameterError, match="10 times and 9 samples"):
        fitted_estimator.predict(np.arange(10) * 0.01, np.zeros((9, 2)))


def test_an_untrained_estimator_raises_not_fitted(tmp_path):
    estimator = PhaseEstimator()
    with pytest.raises(NotFittedError, match="expected a fitted PhaseEstimator"):
        estimator.predict(np.arange(5) * 0.01, np.zeros((5, 2)))
    with pytest.raises(NotFittedError):
        estimator.save(tmp_path / "x.npz")


def test_a_promp_gives_the_ith_demonstration_its_ith_profile(estimator_data):
    from phasemp.recognition.phase_estimator import _target_phases

    train = estimator_data[0][:8]
    promp = ProMP().fit(train)
    for demo, phase, profile in zip(
        train, _target_phases(train, promp), promp.profiles_, strict=True
    ):
        np.testing.assert_array_equal(phase, profile.phase(demo.t))


def test_training_sources_that_do_not_match_are_refused(estimator_data, small_settings):
    train, profiles, _, _ = estimator_data
    with pytest.raises(NotFittedError, match="expected the ProMP fitted"):
        PhaseEstimator(**small_settings).fit(train, ProMP())
    with pytest.raises(
        InvalidParameterError, match="expected the ProMP's 21 training demo.*got 22"
    ):
        PhaseEstimator(**small_settings).fit(train, SimpleNamespace(profiles_=profiles[:-1]))
    with pytest.raises(InvalidParameterError, match="expected window an integer >= 1, got 0"):
        PhaseEstimator(window=0)
    with pytest.raises(InvalidParameterError, match="expected activation one of tanh, logistic"):
        PhaseEstimator(activation="relu")


# ---------------------------------------------------------------- recognition
@pytest.fixture(scope="module")
def two_classes(known_profiles):
    from phasemp.recognition.library import MovementLibrary

    a, _ = known_profiles(2, 10, "a")
    b, _ = known_profiles(3, 10, "b")
    b = [Demonstration(d.t, d.y[:, ::-1], "b") for d in b]
    return MovementLibrary.fit({"a": a, "b": b}), a + b


def test_a_library_gives_each_demonstration_its_class_profile(two_classes, small_settings):
    lib, demos = two_classes
    estimator = PhaseEstimator(**{**small_settings, "max_iter": 3}).fit(demos, lib)
    assert estimator.n_dims_ == 2
    from phasemp.recognition.phase_estimator import _target_phases

    phases = _target_phases(demos, lib)
    np.testing.assert_array_equal(phases[12], lib.model("b").profiles_[2].phase(demos[12].t))
    with pytest.raises(InvalidParameterError, match="at most 10 demonstrations labelled 'a'"):
        estimator.fit(demos + demos[:1], lib)


def test_recognition_accepts_the_estimator_as_phase_estimate(two_classes, small_settings):
    lib, demos = two_classes
    estimator = PhaseEstimator(**{**small_settings, "max_iter": 60}).fit(demos, lib)
    result = lib.recognize(demos[13].t, demos[13].y, method="estimate", phase_estimate=estimator)
    assert result.class_posterior.shape == (demos[13].n_steps, 2)
    assert result.label == "b"
    stream = lib.stream("estimate", estimator)
    for t, y in zip(demos[13].t, demos[13].y, strict=True):
        posterior = stream.update(t, y).class_posterior
    np.testing.assert_allclose(posterior, result.class_posterior[-1], rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------- augmentation
def test_time_warped_copies_keep_the_phase_of_what_they_show(estimator_data):
    from phasemp.learning import GaussianBasis
    from phasemp.recognition.phase_estimator import _time_warped

    train, profiles, _, _ = estimator_data
    demo, profile = train[0], profiles[0]
    copies = _time_warped(demo, profile.phase(demo.t), np.random.default_rng(0), 4)
    assert len(copies) == 4
    # The demonstrations are y = Phi(phase(t)) W: a copy's samples are the movement at the
    # copy's phases, whatever the warp.
    W = np.linalg.lstsq(GaussianBasis().features(profile.phase(demo.t)), demo.y, rcond=None)[0]
    speeds = []
    for t, y, phase in copies:
        np.testing.assert_array_equal(t, demo.t)
        np.testing.assert_allclose(y, GaussianBasis().features(phase) @ W, atol=2e-3)
        assert np.all(np.diff(phase) >= 0) and np.all((phase >= 0) & (phase <= 1))
        speeds.append(np.argmax(phase > 0.5))
    assert len(set(speeds)) > 1  # the copies differ in timing


def test_augmented_training_is_seeded_and_checked(estimator_data, small_settings):
    train, profiles, _, _ = estimator_data
    source = SimpleNamespace(profiles_=profiles)
    settings = {**small_settings, "max_iter": 3, "augment": 2}
    a = PhaseEstimator(**settings, seed=3).fit(train, source)
    b = PhaseEstimator(**settings, seed=3).fit(train, source)
    np.testing.assert_array_equal(a.weights_, b.weights_)
    for bad in (-1, 1.5, True):
        with pytest.raises(InvalidParameterError, match="expected augment an integer >= 0"):
            PhaseEstimator(augment=bad)
    with pytest.raises(InvalidParameterError, match="expected weight_decay >= 0"):
        PhaseEstimator(weight_decay=-1.0)


# ---------------------------------------------------------------- many classes
def test_validation_demonstrations_are_spread_over_the_classes():
    from phasemp.recognition.phase_estimator import _validation_split

    demos = [
        Demonstration(np.arange(5) * 0.01, np.zeros((5, 1)), f"c{k}")
        for k in range(12)
        for _ in range(4)
    ]
    labels = np.array([d.label for d in demos])
    for fraction, per_class in ((0.2, {0, 1}), (0.5, {2}), (0.7, {2, 3})):
        val, train = _validation_split(demos, fraction, np.random.default_rng(0))
        assert len(val) == round(fraction * 48)
        np.testing.assert_array_equal(np.sort(np.concatenate([val, train])), np.arange(48))
        counts = [np.sum(labels[val] == f"c{k}") for k in range(12)]
        assert set(counts) <= per_class and max(counts) - min(counts) <= 1
    single = _validation_split(demos[:4], 0.99, np.random.default_rng(1))
    assert len(single[0]) == 3 and len(single[1]) == 1


@pytest.fixture(scope="module")
def many_classes():
    """12 classes of strokes, 4 training and 2 test recordings each, and their library."""
    from phasemp.datasets import strokes
    from phasemp.learning.phase_fit import profile_from_samples
    from phasemp.recognition.library import MovementLibrary

    split = strokes(1, n_classes=12, n_train_per_class=4, n_test_per_class=2)
    lib = MovementLibrary.fit(
        {lb: split.by_label(lb) for lb in split.labels}, n_basis=15, width=1.2 / 14, shrinkage=0.0
    )
    refs = [profile_from_samples(lib.model(d.label), d.t, d.y).phase(d.t) for d in split.test]
    return split, lib, refs


def test_time_warped_copies_lower_the_held_out_phase_error_of_many_classes(many_classes):
    # Four demonstrations of each of 12 classes: without copies the network learns each
    # demonstration's own timing. The reference is each test movement's class-model phase.
    split, lib, refs = many_classes
    settings = {"hidden": (20, 10), "window": 10, "max_iter": 60, "max_rows": 1000, "patience": 8}
    error = {}
    for augment in (0, PhaseEstimator().augment):
        error[augment] = np.mean(
            [
                np.mean(np.abs(est.predict(d.t, d.y) - r))
                for seed in (0, 1)
                for est in [
                    PhaseEstimator(**settings, seed=seed, augment=augment).fit(split.train, lib)
                ]
                for d, r in zip(split.test, refs, strict=True)
            ]
        )
    assert PhaseEstimator().augment > 0
    assert error[PhaseEstimator().augment] < 0.85 * error[0]
