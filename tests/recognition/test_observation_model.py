"""Tests of ObservationModel (phasemp/recognition/observation_model.py): per-sample densities."""

import numpy as np
from scipy.special import logsumexp
from scipy.stats import norm

from phasemp.demonstration import DemonstrationSplit
from phasemp.recognition.library import MovementLibrary


def test_the_phase_prior_equals_the_phase_distribution_weights(library: MovementLibrary) -> None:
    t = np.array([0.0, 0.2, 0.5, 0.9, 3.0])
    log_w = library.evidence.phase_prior.log_phase_prior(t)  # (n_steps, n_classes, n_phase)
    for k, model in enumerate(library.models):
        w = model.phase_distribution_.weights(t, library.phase_grid)
        np.testing.assert_allclose(np.exp(log_w[:, k]), w, atol=1e-12)


def test_partly_missing_samples_use_the_marginal_of_the_observed_dimensions(
    library: MovementLibrary, split: DemonstrationSplit, pairs
) -> None:
    demo = split.test[3]
    t, y = demo.t[:6], demo.y[:6].copy()
    y[:, 1] = np.nan
    lib = MovementLibrary(pairs(library), outlier_probability=0.0)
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
