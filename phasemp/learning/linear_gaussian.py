"""Linear-Gaussian operations on a weight distribution: conditioning and marginal densities.

``w ~ N(mean, cov)`` observed through ``y = H w + noise``: conditioning on an observation (paper
Eq. 12-13, with the covariance update's sign corrected) and the log-density of observations with
the weights integrated out. Both work with Cholesky factors, never with explicit inverses of
large matrices.
"""

from __future__ import annotations

import numpy as np
from scipy import linalg
from scipy.linalg import lapack

from phasemp.errors import InvalidViaPointError

__all__ = ["condition_gaussian", "marginal_log_density"]


def condition_gaussian(
    mean: np.ndarray, cov: np.ndarray, H: np.ndarray, target: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior of ``w ~ N(mean, cov)`` given ``H w = target + N(0, R)``.

    With ``S = H cov H^T + R = L L^T`` and ``Z = L^-1 H cov``: ``K = Z^T L^-1``,
    ``mean* = mean + K (target - H mean)``, ``cov* = cov - Z^T Z`` (``cov - K H cov``). numpy
    computes ``Z^T Z`` as a symmetric rank-k update, so ``cov*`` is exactly symmetric.

    Args:
        mean: Prior mean, shape (p,).
        cov: Prior covariance, shape (p, p), symmetric positive semi-definite.
        H: Observation matrix, shape (m, p).
        target: Observed values, shape (m,).
        R: Observation covariance, shape (m, m), symmetric positive semi-definite.

    Returns:
        The posterior mean, shape (p,), and covariance, shape (p, p).

    Raises:
        InvalidViaPointError: ``S`` is singular (the same thing constrained twice, exactly).
    """
    HS = H @ cov
    S = HS @ H.T + R
    # LAPACK directly: numpy's and scipy's wrappers cost more than a small factorisation.
    L, info = lapack.dpotrf(S, lower=1, clean=1)
    if info == 0:
        L_inv, info = lapack.dtrtri(L, lower=1)
    if info != 0:
        raise InvalidViaPointError(
            "the via-points' innovation covariance is singular: they constrain the same "
            "thing twice with zero covariance"
        )
    Z = L_inv @ HS
    return mean + Z.T @ (L_inv @ (target - H @ mean)), cov - Z.T @ Z


def marginal_log_density(
    residual: np.ndarray, Psi: np.ndarray, factor: np.ndarray, cov_y: np.ndarray
) -> float:
    """Log-density of ``n`` observations with the weights integrated out.

    ``vec(y) ~ N(Psi mean, Psi F F^T Psi^T + I (x) cov_y)`` at ``residual = y - Psi mean``,
    evaluated with the matrix determinant lemma and Woodbury's identity, so the cost grows
    linearly in ``n``.

    Args:
        residual: ``y - Psi mean``, shape (n, n_dims).
        Psi: Observation matrices, shape (n, n_dims, p).
        factor: ``F`` with ``F F^T`` the weight covariance, shape (p, p).
        cov_y: Observation noise covariance, shape (n_dims, n_dims), positive definite.

    Returns:
        The log-density (natural log).
    """
    Ly = np.linalg.cholesky(cov_y)
    # Whiten by the observation noise: A^-1/2 r and A^-1/2 Psi F.
    rw = linalg.solve_triangular(Ly, residual.T, lower=True).T.ravel()
    B = np.einsum("ij,njk->nik", np.linalg.inv(Ly), Psi).reshape(-1, Psi.shape[2]) @ factor
    Lm = np.linalg.cholesky(np.eye(B.shape[1]) + B.T @ B)
    v = linalg.solve_triangular(Lm, B.T @ rw, lower=True)
    logdet = 2.0 * len(residual) * np.log(np.diag(Ly)).sum() + 2.0 * np.log(np.diag(Lm)).sum()
    return float(-0.5 * (rw @ rw - v @ v + logdet + rw.size * np.log(2.0 * np.pi)))
