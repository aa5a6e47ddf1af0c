"""Tests of conditioning and marginal densities (phasemp/learning/linear_gaussian.py)."""

import numpy as np
import pytest
from scipy import stats

from phasemp.learning.linear_gaussian import ObservedTrajectories, condition_gaussian


@pytest.fixture(scope="module")
def problem():
    """Three trajectories of 2 dims, 4 features each, of lengths 9, 6 and 9 (one padded)."""
    rng = np.random.default_rng(11)
    nb, d, n = 4, 2, 9
    features = rng.uniform(0.0, 1.0, (3, n, nb))
    features /= features.sum(axis=2, keepdims=True)
    features[1, 6:] = 0.0  # padding of the short one
    residual = rng.normal(size=(3, n, d)) * (features.any(axis=2)[..., None])
    A = rng.normal(size=(d * nb, d * nb))
    cov_w = A @ A.T / 10
    cov_y = np.array([[0.5, 0.1], [0.1, 0.3]])
    return features, residual, cov_w, cov_y


def _dense(features, residual, cov_w, cov_y):
    """The same densities with the full covariance of each trajectory, by scipy."""
    out = []
    for Phi, r in zip(features, residual, strict=True):
        rows = Phi.any(axis=1)
        Psi = np.einsum("de,nk->ndek", np.eye(r.shape[1]), Phi[rows]).reshape(-1, cov_w.shape[0])
        cov = Psi @ cov_w @ Psi.T + np.kron(np.eye(rows.sum()), cov_y)
        out.append(stats.multivariate_normal(np.zeros(len(cov)), cov).logpdf(r[rows].ravel()))
    return np.array(out)


def test_the_woodbury_density_is_the_dense_gaussian_density(problem):
    features, residual, cov_w, cov_y = problem
    obs = ObservedTrajectories.from_features(features, residual, cov_y)
    np.testing.assert_allclose(
        obs.log_density(np.linalg.cholesky(cov_w)), _dense(*problem), rtol=1e-10
    )
    assert list(obs.size) == [18, 12, 18]


def test_a_diagonal_factor_in_rotated_coordinates_gives_the_same_density(problem):
    features, residual, cov_w, cov_y = problem
    vals, vecs = np.linalg.eigh(cov_w)
    obs = ObservedTrajectories.from_features(features, residual, cov_y)
    rotated = obs.rotated(np.broadcast_to(vecs, (3, *vecs.shape)))
    np.testing.assert_allclose(
        rotated.log_density(np.sqrt(vals)[None].repeat(3, 0), diagonal=True),
        _dense(*problem),
        rtol=1e-10,
    )


@pytest.mark.parametrize("order", ["C", "F"])  # the diagonal is clipped in place either way
def test_conditioning_on_an_exact_observation_leaves_no_negative_variance(order):
    rng = np.random.default_rng(2)
    A = rng.normal(size=(12, 12))
    cov = np.asarray(A @ A.T, order=order)
    H = rng.normal(size=(5, 12))
    mean, post = condition_gaussian(np.zeros(12), cov, H, np.ones(5), np.zeros((5, 5)))
    assert np.all(np.diag(post) >= 0.0)
    np.testing.assert_allclose(H @ mean, np.ones(5), atol=1e-9)
    np.testing.assert_array_equal(post, post.T)
    # Weights observed exactly: rounding leaves their variances at +-1e-15 (seed 2: -1.8e-15)
    # before the clip.
    _, post = condition_gaussian(np.zeros(12), cov, np.eye(12)[:5], np.ones(5), np.zeros((5, 5)))
    assert np.all(np.diag(post) >= 0.0) and np.abs(np.diag(post)[:5]).max() < 1e-12
