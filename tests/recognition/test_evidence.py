"""Tests of Evidence (phasemp/recognition/evidence.py): each sample's terms, Eq. 9 and Eq. 11."""

import numpy as np
from scipy.special import logsumexp

from phasemp.demonstration import DemonstrationSplit
from phasemp.recognition.library import MovementLibrary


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
