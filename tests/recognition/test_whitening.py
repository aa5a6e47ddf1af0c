"""Tests of GaussianTable (phasemp/recognition/whitening.py): densities between grid points."""

import numpy as np
from scipy import stats

from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.observation_model import ObservationModel


def _interpolation_error(library: MovementLibrary, n_grid: int, phase: np.ndarray) -> np.ndarray:
    """|interpolated - exact| log-density of samples drawn at ``phase``, per class and sample."""
    grid = np.linspace(0.0, 1.0, n_grid)
    obs = ObservationModel(library.models, np.broadcast_to(grid, (library.n_classes, n_grid)), 0.0)
    rng = np.random.default_rng(3)
    errors = []
    for k, model in enumerate(library.models):
        mean, cov = model.mean(phase), model.cov(phase, observation_noise=True)
        y = np.array([rng.multivariate_normal(m, c) for m, c in zip(mean, cov, strict=True)])
        exact = [
            stats.multivariate_normal.logpdf(v, m, c) for v, m, c in zip(y, mean, cov, strict=True)
        ]
        position = (phase * (n_grid - 1))[:, None]
        got = obs.log_density(y, position, False, np.full(position.shape, k))[:, 0]
        errors.append(np.abs(got - exact))
    return np.array(errors)


def test_between_grid_points_the_log_density_is_second_order_accurate(
    library: MovementLibrary,
) -> None:
    phase = np.random.default_rng(0).uniform(0.0, 1.0, 300)
    coarse = _interpolation_error(library, 101, phase)
    fine = _interpolation_error(library, 201, phase)
    assert coarse.mean() < 0.01
    # Halving the step divides the error by four (a first-order scheme: by two).
    assert coarse.mean() / fine.mean() > 3.0
    on_grid = _interpolation_error(library, 101, np.linspace(0.0, 1.0, 101))
    assert on_grid.max() < 1e-9
