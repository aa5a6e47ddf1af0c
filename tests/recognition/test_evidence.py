"""Tests of Evidence (phasemp/recognition/evidence.py): each sample's terms, Eq. 9 and Eq. 11."""

import numpy as np
import pytest
from scipy.special import logsumexp

from phasemp.demonstration import DemonstrationSplit
from phasemp.recognition.evidence import Terms
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.phase_grid import spread


def test_the_integral_matches_a_plain_loop_over_classes_and_phases(
    library: MovementLibrary, split: DemonstrationSplit, pairs
) -> None:
    demo = split.test[0]
    lib = MovementLibrary(pairs(library), outlier_probability=0.0)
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


def test_samples_without_an_estimate_fall_back_to_the_integral(
    library: MovementLibrary, split: DemonstrationSplit, phase_of
) -> None:
    demo = split.test[8]
    est = np.clip(phase_of(demo), 0.0, 1.0)
    est[:20] = np.nan
    mixed = library.recognize(demo.t, demo.y, "estimate", est)
    integral = library.recognize(demo.t[:20], demo.y[:20], "integral")
    np.testing.assert_allclose(mixed.class_posterior[:20], integral.class_posterior, atol=1e-12)
    np.testing.assert_allclose(mixed.phase_mean[20:], est[20:], atol=1e-12)


def test_the_bound_on_the_points_needed_is_never_below_the_points_counted(
    library: MovementLibrary,
) -> None:
    prior = library.evidence.phase_prior
    rng = np.random.default_rng(3)
    for grid in (prior.phase_grid, np.sort(rng.uniform(0.0, 1.0, 57))):  # uniform, uneven
        p = type(prior)([m.phase_distribution_ for m in library.models], grid, prior.half_width)
        mean = rng.uniform(-0.2, 1.2, (400, library.n_classes))
        std = np.exp(rng.uniform(np.log(1e-4), np.log(0.5), mean.shape))
        _, width = p.widths(mean, std)
        assert np.all(p.most_points(std) >= width.max(axis=1))
    # On the library's uniform grid, away from its ends, the bound is within two points.
    mean = np.full((200, library.n_classes), 0.5)
    std = np.exp(rng.uniform(np.log(1e-4), np.log(0.05), mean.shape))
    _, width = prior.widths(mean, std)
    excess = prior.most_points(std) - width.max(axis=1)
    assert np.all((excess >= 0.0) & (excess <= 2.0))


def test_the_floored_integral_matches_a_plain_loop_with_glitches(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    """With the outlier floor the exponents are shifted by a bound, not their maximum."""
    demo = split.test[3]
    y = demo.y[::6].copy()
    t = demo.t[::6]
    y[2] = [1e8, -1e8]  # a glitch: every density at the floor
    y[5] += 0.05  # off every class: some densities at the floor
    res = library.recognize(t, y)
    obs = library.evidence.observation
    floor = np.log(obs.outlier_probability) - np.log(np.diff(obs.outlier_box, axis=0)).sum()
    grid = library.phase_grid
    expected = np.empty((len(t), library.n_classes))
    for k, model in enumerate(library.models):
        mean, cov = model.mean(grid), model.cov(grid, observation_noise=True)
        w = model.phase_distribution_.weights(t - t[0], grid)
        for n in range(len(t)):
            log_n = [
                -0.5 * (r @ np.linalg.solve(c, r) + np.linalg.slogdet(2 * np.pi * c)[1])
                for r, c in zip(y[n] - mean, cov, strict=True)
            ]
            with np.errstate(divide="ignore"):
                expected[n, k] = logsumexp(np.maximum(log_n, floor) + np.log(w[n]))
    cum = np.cumsum(expected, axis=0) + library.log_prior
    np.testing.assert_allclose(res.log_evidence, cum, rtol=1e-9, atol=1e-6)


@pytest.fixture(scope="module")
def narrow_library(split: DemonstrationSplit) -> MovementLibrary:
    """Reaching with p(phase | t) allowed as narrow as 0.002: samples on windows of the grid."""
    demos = {label: split.by_label(label) for label in split.labels}
    return MovementLibrary.fit(demos, min_phase_std=0.002)


@pytest.mark.parametrize("which", ["library", "narrow_library"])
def test_the_terms_of_one_sample_are_its_row_of_a_batch(
    which: str, split: DemonstrationSplit, phase_of, request
) -> None:
    lib: MovementLibrary = request.getfixturevalue(which)
    ev, prior = lib.evidence, lib.evidence.phase_prior
    demo = split.test[7]
    t, y = demo.t - demo.t[0], demo.y.copy()
    y[[4, 40]] = [1e8, -1e8]
    y[[9, 30, 31], 0] = np.nan
    y[50] = np.nan
    est = np.clip(phase_of(demo), 0.0, 1.0)
    est[[3, 9, 60]] = np.nan
    windowed = np.mean(prior.most_points(prior.moments(t)[1]) <= ev._largest_window)
    if which == "library":
        assert windowed == 0.0  # every sample on the whole grid
    else:
        assert 0.1 < windowed < 1.0  # on windows and on the whole grid
    for grid in (False, True):
        for at in (None, est):

            def terms(rows: slice, at: np.ndarray | None = at, grid: bool = grid) -> Terms:
                if at is None:
                    return ev.integral(t[rows], y[rows], True, grid)
                return ev.at_estimates(t[rows], y[rows], at[rows], True, grid)

            batch = terms(slice(None))
            for i in range(len(t)):
                row = terms(slice(i, i + 1))
                np.testing.assert_allclose(row.increment, batch.increment[i : i + 1], atol=1e-12)
                np.testing.assert_allclose(row.moments, batch.moments[i : i + 1], atol=1e-14)
                if grid:
                    np.testing.assert_allclose(
                        row.grid_posterior, batch.grid_posterior[i : i + 1], atol=1e-14
                    )


def test_p_phase_given_t_of_one_time_is_its_row_of_a_batch_to_the_bit(
    library: MovementLibrary,
) -> None:
    prior = library.evidence.phase_prior
    rng = np.random.default_rng(5)
    times = prior._times
    t = np.concatenate([rng.uniform(times[0] - 1, times[-1] + 1, 300), times, [-1e9, 1e9]])
    mean, std = prior.moments(t)
    for i in range(len(t)):
        one_mean, one_std = prior.moments(t[i : i + 1])
        np.testing.assert_array_equal(one_mean, mean[i : i + 1])
        np.testing.assert_array_equal(one_std, std[i : i + 1])
        assert prior.most_points_one(std[i]) == prior.most_points(std[i : i + 1])[0]


def test_the_phase_moments_at_an_estimate_are_those_of_its_mass_on_the_grid(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[2]
    est = np.concatenate([[0.0, 1.0, 0.5, 0.013], np.linspace(0.0, 1.0, 37)])
    t, y = demo.t[: len(est)] - demo.t[0], demo.y[: len(est)]
    terms = library.evidence.at_estimates(t, y, est, False, True)
    mass = spread(est, library.phase_grid)  # (n, n_phase), rows summing to 1
    grid, k = library.phase_grid, library.n_classes
    moments = np.stack([mass @ grid, mass @ grid**2], axis=-1)  # (n, 2)
    np.testing.assert_allclose(terms.moments, np.repeat(moments[:, None], k, 1), atol=1e-15)
    np.testing.assert_array_equal(terms.grid_posterior, np.repeat(mass[:, None], k, axis=1))
