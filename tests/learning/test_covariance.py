"""Tests of covariance estimation and shrinkage (phasemp/learning/covariance.py)."""

import numpy as np
import pytest

from phasemp.errors import InvalidParameterError
from phasemp.learning import GaussianBasis
from phasemp.learning.covariance import (
    PHASE_GRID,
    ShrinkagePath,
    checked_covariance,
    covariance_factor,
    identity_target,
    shrinkage_path,
    trajectory_target,
)


@pytest.fixture(scope="module")
def weights():
    """Weights of smooth 2-D trajectories that all start at one point: S is singular there."""
    rng = np.random.default_rng(5)
    basis = GaussianBasis()
    phase = np.linspace(0.0, 1.0, 60)
    Phi = basis.features(phase)
    trajectories = [
        np.c_[a * phase**2, b * np.sin(np.pi * phase)] for a, b in rng.uniform(0.5, 1.5, (6, 2))
    ]
    W = np.array([np.linalg.lstsq(Phi, y, rcond=None)[0].T.ravel() for y in trajectories])
    X = W - W.mean(axis=0)
    return basis, X.T @ X / (len(W) - 1), len(W)


@pytest.mark.parametrize("alpha", [0.0, 0.1, 0.7, 1.0])
def test_the_path_is_the_convex_combination_of_s_and_its_target(weights, alpha):
    basis, S, n = weights
    T = trajectory_target(S, n, basis.features(PHASE_GRID), PHASE_GRID, basis.width, 2, 1e-18)
    path = ShrinkagePath.from_target(S, T)
    expected = (1 - alpha) * S + alpha * T
    np.testing.assert_allclose(path.covariance(alpha), expected, atol=1e-8 * np.abs(T).max())
    F = path.U * path.scales(alpha)[None, :]
    np.testing.assert_allclose(F @ F.T, path.covariance(alpha), atol=1e-12 * np.abs(T).max())


def test_every_intensity_above_zero_is_positive_definite_though_s_is_singular(weights):
    basis, S, n = weights
    assert np.linalg.matrix_rank(S) < len(S)
    path = shrinkage_path(S, n, "trajectory", basis, 2, 1e-18)
    for alpha in (1e-3, 0.1, 1.0):
        assert np.linalg.eigvalsh(path.covariance(alpha)).min() > 0


def test_the_trajectory_target_keeps_the_spread_of_each_phase(weights):
    # Where the trajectories spread, the target spreads as much (up to the features'
    # smoothing); at the shared start, where they do not, it adds almost nothing.
    basis, S, n = weights
    T = trajectory_target(S, n, basis.features(PHASE_GRID), PHASE_GRID, basis.width, 2, 1e-18)
    Phi = basis.features(PHASE_GRID)
    for d in range(2):
        block = slice(9 * d, 9 * d + 9)
        v_s = np.einsum("jk,kl,jl->j", Phi, S[block, block], Phi)
        v_t = np.einsum("jk,kl,jl->j", Phi, T[block, block], Phi)
        moving = v_s > 0.1 * v_s.max()
        np.testing.assert_allclose(v_t[moving], v_s[moving], rtol=0.5)
        assert v_t[0] < 0.02 * v_s.max()


def test_the_identity_target_has_the_trace_of_s(weights):
    _, S, _ = weights
    T = identity_target(S, 0.0)
    assert np.trace(T) == pytest.approx(np.trace(S))
    np.testing.assert_allclose(T, np.trace(S) / len(S) * np.eye(len(S)))


def test_a_zero_covariance_has_a_definite_target_from_the_floor():
    basis = GaussianBasis(5, 0.25)
    path = shrinkage_path(np.zeros((10, 10)), 4, "trajectory", basis, 2, 1e-12)
    assert np.linalg.eigvalsh(path.covariance(0.5)).min() > 0


@pytest.mark.parametrize(
    ("cov", "message"),
    [
        (np.array([[1.0, np.nan], [np.nan, 1.0]]), "finite"),
        (np.array([[1.0, 0.5], [0.0, 1.0]]), "symmetric"),
        (np.array([[1.0, 2.0], [2.0, 1.0]]), "positive semi-definite"),
        (np.eye(3), r"shape \(2, 2\)"),
    ],
)
def test_checked_covariance_says_what_is_wrong(cov, message):
    with pytest.raises(InvalidParameterError, match=message):
        checked_covariance(cov, (2, 2), "cov", InvalidParameterError)


def test_the_factor_of_a_singular_covariance_reproduces_it():
    v = np.array([[1.0, 2.0, 0.5]])
    cov = v.T @ v
    L = covariance_factor(cov)
    np.testing.assert_allclose(L @ L.T, cov, atol=1e-12)


@pytest.mark.xfail(
    strict=True,
    reason="open defect, reported with issue 12's speed work: trajectory_target factors each "
    "phase's covariance by its eigenvectors, whose sign and order are arbitrary where its "
    "eigenvalues are (nearly) equal, and correlates those columns along the movement; the "
    "symmetric square root would be unique, but it changes fitted choices (on bench_alignment's "
    "7-DoF set with shape='auto' the classic ProMP then wins), so the fix awaits a decision",
)
def test_the_trajectory_target_does_not_depend_on_rounding_where_dimensions_spread_alike():
    rng = np.random.default_rng(9)
    basis = GaussianBasis()
    # Every (u, v) with its quarter turns (-v, u), (-u, -v), (v, -u): at every phase the two
    # dimensions spread alike and are uncorrelated, so each phase's covariance is c I.
    pairs = rng.normal(size=(3, 2, basis.n_basis))
    W = np.array([np.r_[x, y] for u, v in pairs for x, y in ((u, v), (-v, u), (-u, -v), (v, -u))])
    S = W.T @ W / (len(W) - 1)
    E = rng.normal(size=S.shape)
    S_rounded = S + 1e-14 * np.abs(S).max() * (E + E.T)  # a change at the level of rounding
    T = trajectory_target(S, len(W), basis.features(PHASE_GRID), PHASE_GRID, 0.15, 2, 1e-12)
    T_rounded = trajectory_target(
        S_rounded, len(W), basis.features(PHASE_GRID), PHASE_GRID, 0.15, 2, 1e-12
    )
    np.testing.assert_allclose(T_rounded, T, rtol=0, atol=1e-9 * np.abs(T).max())


@pytest.fixture(scope="module")
def stroke_covariances():
    """Weight covariance S, target T and noise of 12 strokes classes (4 demonstrations each)."""
    import warnings

    from phasemp.datasets import strokes
    from phasemp.learning import ProMP

    data = strokes(seed=0)
    out = []
    for label in data.labels[:12]:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = ProMP(shrinkage=0.0).fit(data.by_label(label))
        X = model.weights_ - model.weights_.mean(axis=0)
        S = X.T @ X / (len(X) - 1)
        basis = model.basis
        T = trajectory_target(
            S, len(X), basis.features(PHASE_GRID), PHASE_GRID, basis.width, 2, 1e-12
        )
        out.append((basis, S, T, model.cov_y_))
    return out


@pytest.mark.xfail(
    strict=True,
    reason="open defect (issue 13): the target does not keep each phase's covariance where "
    "recognition reads it first. Over the first tenth of strokes(0), its density (noise "
    "included) is up to 9 times as wide as S's in some direction and down to 0.14 times "
    "(27 of 30 classes outside [0.5, 2]; with onsets kept inside recordings that rest first, "
    "27 times at phase 0 on s21): the kernel-correlated field it projects onto the features "
    "cannot follow a spread that grows from the rest within a feature's width, nor a "
    "principal direction that turns along the path. A target that keeps it (S tapered by the "
    "kernel, projected with weights 1/spread: at most 3 times) was tried: the held-out "
    "criterion prefers today's target by a median 339 nats a class, so the fix is open",
)
def test_the_trajectory_target_keeps_each_phase_s_density_at_the_start(stroke_covariances):
    # What recognition reads of cov_w is, sample by sample, Psi_j cov_w Psi_j^T + cov_y: the
    # target is to keep it (docs/design.md, "Fit"); with 4 demonstrations in 2-D the coupling
    # of the dimensions is kept whole.
    phases = PHASE_GRID[:11]  # the first tenth of the movement
    worst = []
    for basis, S, T, cov_y in stroke_covariances:
        nb = basis.n_basis
        Phi = basis.features(phases)
        per_phase = [
            np.einsum("nk,dkel,nl->nde", Phi, C.reshape(2, nb, 2, nb), Phi) + cov_y for C in (S, T)
        ]
        for a, b in zip(*per_phase, strict=True):
            L_inv = np.linalg.inv(np.linalg.cholesky(a))
            worst.append(np.linalg.eigvalsh(L_inv @ b @ L_inv.T)[[0, -1]])
    worst = np.array(worst)
    assert worst.min() > 0.5 and worst.max() < 2.0, (worst.min(), worst.max())
