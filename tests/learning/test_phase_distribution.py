"""Tests of PhaseQuadrature (phasemp/learning/phase_distribution.py): weights over phase."""

import numpy as np

from phasemp.learning.phase_distribution import PhaseQuadrature


def test_log_weights_are_the_trapezoid_gaussian_grid_last_for_any_batch_shape():
    grid = np.linspace(0.0, 1.0, 101)
    quadrature = PhaseQuadrature(grid)
    rng = np.random.default_rng(4)
    mean = rng.uniform(-0.2, 1.2, (5, 3))
    std = np.exp(rng.uniform(np.log(0.02), np.log(0.5), mean.shape))
    log_w, log_norm = quadrature.log_weights(mean, std)
    assert log_w.shape == (5, 3, 101) and log_norm.shape == (5, 3)
    cell = np.full(101, 0.01)
    cell[[0, -1]] = 0.005
    direct = np.log(cell) - 0.5 * ((grid - mean[..., None]) / std[..., None]) ** 2
    # The quadratic expanded in the grid's phase rounds to about 1e-16 (1 + m^2) / (2 std^2).
    np.testing.assert_allclose(log_w, direct, rtol=0, atol=1e-11)
    np.testing.assert_allclose(np.exp(log_w - log_norm[..., None]).sum(axis=-1), 1.0, rtol=1e-12)
    assert quadrature.powers.shape == (3, 101)
    np.testing.assert_array_equal(quadrature.powers, [np.ones(101), grid, grid * grid])
