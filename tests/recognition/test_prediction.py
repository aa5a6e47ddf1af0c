"""Tests of predict (phasemp/recognition/prediction.py): the rest of a movement in progress."""

import numpy as np
import pytest

from phasemp.datasets import reaching
from phasemp.demonstration import Demonstration, DemonstrationSplit
from phasemp.errors import InvalidDemonstrationError, UnknownNameError
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.prediction import predict


# A draw of its own (seed 2), in place of the conftest's seed-0 split and library.
@pytest.fixture(scope="module")
def split() -> DemonstrationSplit:
    return reaching(seed=2, n_train_per_class=10, n_test_per_class=3)


@pytest.fixture(scope="module")
def library(split: DemonstrationSplit) -> MovementLibrary:
    return MovementLibrary.fit({label: split.by_label(label) for label in split.labels})


def middle(demo: Demonstration) -> int:
    """Index of the first sample past the middle (in time) of the movement proper."""
    assert demo.phase is not None
    moving = np.flatnonzero((demo.phase > 0) & (demo.phase < 1))
    return int(np.searchsorted(demo.t, 0.5 * (demo.t[moving[0]] + demo.t[moving[-1]])))


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - b) ** 2)))


@pytest.mark.parametrize("method", ["integral", "filter"])
def test_the_prediction_after_half_a_movement_beats_the_unconditioned_mean(
    library: MovementLibrary, split: DemonstrationSplit, method: str
) -> None:
    predicted: list[float] = []
    unconditioned: list[float] = []
    for demo in split.test:
        h = middle(demo)
        pred = predict(library, demo.t[:h], demo.y[:h], t_future=demo.t[h:], method=method)
        assert pred.label == demo.label
        predicted.append(rmse(pred.mean, demo.y[h:]))
        unconditioned.append(rmse(library.model(demo.label).mean(t=demo.t[h:]), demo.y[h:]))
    assert np.mean(predicted) < 0.5 * np.mean(unconditioned)
    assert np.mean(np.array(predicted) < unconditioned) >= 0.8


def test_shapes_and_the_default_horizon(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[0]
    h = middle(demo)
    pred = predict(library, demo.t[:h], demo.y[:h], n_samples=7, rng=0)
    n_future, d = len(pred.t), library.n_dims
    assert n_future > 0
    assert pred.mean.shape == (n_future, d)
    assert pred.cov.shape == (n_future, d, d)
    assert pred.samples.shape == (7, n_future, d)
    assert pred.phase.shape == (n_future,)
    assert pred.observed_phase.shape == (h,)
    assert pred.class_posterior.shape == (library.n_classes,)
    np.testing.assert_allclose(np.diff(pred.t), 0.01, atol=1e-9)  # the observed step
    assert pred.t[0] > demo.t[h - 1] and pred.t[-1] <= pred.profile.t_end + 1e-9
    assert predict(library, demo.t[:h], demo.y[:h]).samples.shape == (0, n_future, d)


def test_predicted_covariances_are_positive_semidefinite(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[5]
    h = middle(demo)
    pred = predict(library, demo.t[:h], demo.y[:h], t_future=demo.t[h:])
    np.testing.assert_allclose(pred.cov, np.swapaxes(pred.cov, 1, 2), atol=1e-15)
    assert np.all(np.linalg.eigvalsh(pred.cov) >= -1e-12)
    assert np.all(np.linalg.eigvalsh(pred.model.cov_w_) >= -1e-12)


def test_samples_follow_the_rng_and_scatter_around_the_mean(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[2]
    h = middle(demo)
    a = predict(library, demo.t[:h], demo.y[:h], n_samples=400, rng=3)
    b = predict(library, demo.t[:h], demo.y[:h], n_samples=400, rng=3)
    np.testing.assert_array_equal(a.samples, b.samples)
    spread = np.sqrt(np.einsum("nii->ni", a.cov)).max()
    assert np.abs(a.samples.mean(axis=0) - a.mean).max() < 0.3 * spread + 1e-4


def test_a_given_label_and_a_single_promp_are_used(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.by_label("mov2", "test")[0]
    h = middle(demo)
    forced = predict(library, demo.t[:h], demo.y[:h], label="mov4")
    assert forced.label == "mov4"
    single = predict(library.model("mov2"), demo.t[:h], demo.y[:h], t_future=demo.t[h:])
    assert single.label == "model" and single.class_posterior.shape == (1,)
    uncond = library.model("mov2").mean(t=demo.t[h:])
    assert rmse(single.mean, demo.y[h:]) < rmse(uncond, demo.y[h:])


def test_missing_observations_are_marginalised(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[7]
    h = middle(demo)
    y = demo.y[:h].copy()
    y[::3] = np.nan
    y[1::3, 0] = np.nan
    pred = predict(library, demo.t[:h], y, t_future=demo.t[h:])
    assert pred.label == demo.label
    assert np.all(np.isfinite(pred.mean)) and np.all(np.isfinite(pred.cov))


def test_bad_observations_and_labels_are_refused(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[0]
    with pytest.raises(UnknownNameError, match="classes are: mov1"):
        predict(library, demo.t[:20], demo.y[:20], label="nope")
    with pytest.raises(InvalidDemonstrationError, match="n_obs >= 2"):
        predict(library, demo.t[:1], demo.y[:1])
    with pytest.raises(InvalidDemonstrationError, match="decrease"):
        predict(library, demo.t[:20][::-1], demo.y[:20])


def test_a_clock_offset_with_t0_shifts_the_prediction_and_changes_nothing_else(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[4]
    h = middle(demo)
    base = predict(library, demo.t[:h], demo.y[:h], t_future=demo.t[h:], t0=0.0)
    moved = predict(library, demo.t[:h] + 5.0, demo.y[:h], t_future=demo.t[h:] + 5.0, t0=5.0)
    np.testing.assert_allclose(moved.mean, base.mean, atol=1e-9)
    np.testing.assert_allclose(moved.phase, base.phase, atol=1e-9)
    assert moved.profile.delta1 == pytest.approx(base.profile.delta1 + 5.0)
    np.testing.assert_allclose(moved.profile.phase(demo.t[h:] + 5.0), base.phase, atol=1e-9)
