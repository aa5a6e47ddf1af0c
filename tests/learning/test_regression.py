"""Tests of the padded batch and its features (regression.py)."""

import numpy as np
import pytest

from phasemp.learning import GaussianBasis
from phasemp.learning.regression import PaddedDemonstrations, batch_features


@pytest.fixture
def batch(reaching_like):
    """Demonstrations of different lengths (padding) with rests (phases saturated at 0 and 1)."""
    demos = reaching_like(np.random.default_rng(3), 6, rests=(0.1, 0.6))
    return PaddedDemonstrations.from_arrays([d.t for d in demos], [d.y for d in demos])


@pytest.mark.parametrize("max_derivative", [0, 1, 2])
def test_batch_features_are_the_features_of_every_real_sample_and_zero_at_padding(
    batch, max_derivative
):
    basis = GaussianBasis(11, 0.1)
    rng = np.random.default_rng(max_derivative)
    phase = np.clip(rng.uniform(-0.4, 1.4, batch.t.shape), 0.0, 1.0)  # many exactly 0 or 1
    got = batch_features(basis, phase, batch.mask, max_derivative)
    expected = basis.features_and_derivatives(phase.ravel(), max_derivative)
    assert len(got) == max_derivative + 1
    for g, e in zip(got, expected, strict=True):
        e = e.reshape(g.shape)
        np.testing.assert_array_equal(g[batch.mask], e[batch.mask])
        assert not g[~batch.mask].any()


def test_resampling_at_the_sample_times_returns_the_samples_and_their_gradient(batch):
    values, velocities = batch.resample(batch.t)
    m = batch.mask
    np.testing.assert_allclose(values[m], batch.y[m], rtol=0, atol=1e-15)
    np.testing.assert_allclose(velocities[m], batch.ydot[m], rtol=0, atol=1e-12)


def test_resampling_is_linear_between_samples_and_the_velocity_vanishes_outside(batch):
    i = 2
    n = batch.counts[i]
    t = batch.t[i, :n]
    tq = np.full((len(batch.counts), 3), batch.t_first[:, None] + 0.0)
    tq[i] = [0.5 * (t[4] + t[5]), t[0] - 1.0, t[n - 1] + 1.0]
    values, velocities = batch.resample(tq)
    np.testing.assert_allclose(values[i, 0], 0.5 * (batch.y[i, 4] + batch.y[i, 5]), atol=1e-15)
    np.testing.assert_array_equal(values[i, 1], batch.y[i, 0])  # clamped to the recording
    np.testing.assert_array_equal(values[i, 2], batch.y[i, n - 1])
    assert not velocities[i, 1:].any()
