"""Tests of the held-out criterion (phasemp/learning/held_out.py): downdates against refits."""

import numpy as np
import pytest
from scipy import stats

from phasemp.learning import GaussianBasis
from phasemp.learning.alignment_state import classic_state
from phasemp.learning.covariance import shrinkage_path
from phasemp.learning.held_out import HeldOutCriterion, fold_of
from phasemp.learning.regression import PaddedDemonstrations, fit_weights
from phasemp.learning.window_fit import window_phase


def test_small_sets_are_left_out_one_by_one_and_large_ones_in_ten_folds():
    np.testing.assert_array_equal(fold_of(20), np.arange(20))
    np.testing.assert_array_equal(fold_of(23), np.arange(23) % 10)


def _brute_force(batch, basis, state, alpha, own_timing):
    """Each demonstration's log-density under a model refitted from scratch without its fold."""
    phase, _, _ = window_phase(batch.t, state.a, state.b, state.onset, state.end - state.onset)
    wf = fit_weights(batch, phase, basis, 1e-6)
    W = wf.flat_weights()
    folds = fold_of(len(W))
    floor = batch.noise_floor()
    out = []
    for j in range(len(W)):
        train = folds != folds[j]
        mean = W[train].mean(axis=0)
        S = np.cov(W[train].T)
        path = shrinkage_path(S, train.sum(), "trajectory", basis, 2, float(floor.min()))
        cov_w = path.covariance(alpha)
        resid = wf.residual[train][batch.mask[train]]
        noise = np.maximum((resid**2).sum(axis=0) / batch.counts[train].sum(), floor)
        n = batch.counts[j]
        t = batch.t[j, :n]
        if own_timing:
            onset, duration = state.onset[j], state.end[j] - state.onset[j]
        else:
            onset, duration = t[0], t[-1] - t[0]
        ph, _, _ = window_phase(t[None], state.a[j : j + 1], state.b[j : j + 1],
                                np.array([onset]), np.array([duration]))  # fmt: skip
        Phi = basis.features(ph[0])
        Psi = np.einsum("de,nk->ndek", np.eye(2), Phi).reshape(-1, len(mean))
        cov = Psi @ cov_w @ Psi.T + np.kron(np.eye(n), np.diag(noise))
        out.append(stats.multivariate_normal(Psi @ mean, cov).logpdf(batch.y[j, :n].ravel()))
    return np.array(out)


@pytest.mark.parametrize("n_demos", [5, 23])
def test_the_downdated_models_are_the_models_refitted_without_each_fold(reaching_like, n_demos):
    rng = np.random.default_rng(n_demos)
    demos = reaching_like(rng, n_demos)
    batch = PaddedDemonstrations.from_arrays([d.t for d in demos], [d.y for d in demos])
    basis = GaussianBasis()
    state = classic_state(batch)
    state.a[:], state.b[:] = 2.0, 2.0
    state.onset[:] += rng.uniform(0.0, 0.3, n_demos)  # some profiles not over the recording
    criterion = HeldOutCriterion(batch, basis, 1e-6, batch.noise_floor())
    alphas = np.array([0.05, 0.5])
    score = criterion.score(state, alphas)
    for k, alpha in enumerate(alphas):
        np.testing.assert_allclose(
            score.fitted[k], _brute_force(batch, basis, state, alpha, True), rtol=1e-7
        )
        np.testing.assert_allclose(
            score.window[k], _brute_force(batch, basis, state, alpha, False), rtol=1e-7
        )
    assert score.best in (0, 1) and score.value == score.totals.max()


def test_a_given_weight_fit_and_a_second_option_of_one_shape_score_as_computed_afresh(
    reaching_like,
):
    rng = np.random.default_rng(4)
    demos = reaching_like(rng, 8, rests=(0.1, 0.5))
    batch = PaddedDemonstrations.from_arrays([d.t for d in demos], [d.y for d in demos])
    basis = GaussianBasis()
    states = []
    for shift in (0.1, 0.2):
        state = classic_state(batch)
        state.a[:], state.b[:] = 2.0, 2.0
        state.onset[:] += shift  # the recordings' windows with this shape are shared
        states.append(state)
    alphas = np.array([0.01, 0.3])
    criterion = HeldOutCriterion(batch, basis, 1e-6, batch.noise_floor())
    for state in states:
        phase, _, _ = window_phase(batch.t, state.a, state.b, state.onset, state.end - state.onset)
        given = criterion.score(state, alphas, fit_weights(batch, phase, basis, 1e-6))
        fresh = HeldOutCriterion(batch, basis, 1e-6, batch.noise_floor()).score(state, alphas)
        np.testing.assert_array_equal(given.fitted, fresh.fitted)
        np.testing.assert_array_equal(given.window, fresh.window)
