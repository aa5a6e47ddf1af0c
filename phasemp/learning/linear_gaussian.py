"""Linear-Gaussian operations on a weight distribution: conditioning and marginal densities.

``w ~ N(mean, cov)`` observed through ``y = H w + noise``: conditioning on an observation (paper
Eq. 12-13, with the covariance update's sign corrected) and the log-density of observations with
the weights integrated out. Both work with Cholesky factors, never with explicit inverses of
large matrices.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from phasemp.errors import InvalidViaPointError

__all__ = ["ObservedTrajectories", "condition_gaussian"]


def condition_gaussian(
    mean: np.ndarray, cov: np.ndarray, H: np.ndarray, target: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Posterior of ``w ~ N(mean, cov)`` given ``H w = target + N(0, R)``.

    With ``S = H cov H^T + R = L L^T`` and ``Z = L^-1 H cov``: ``K = Z^T L^-1``,
    ``mean* = mean + K (target - H mean)``, ``cov* = cov - Z^T Z`` (``cov - K H cov``). numpy
    computes ``Z^T Z`` as a symmetric rank-k update, so ``cov*`` is exactly symmetric; its
    diagonal is clipped at zero, where rounding can leave a variance of -1e-20 once a via-point
    without noise has removed it.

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
    post = np.ascontiguousarray(cov - Z.T @ Z)  # C order, so that reshape gives a view
    diag = post.reshape(-1)[:: len(post) + 1]  # the diagonal, as a writable view
    np.maximum(diag, 0.0, out=diag)
    return mean + Z.T @ (L_inv @ (target - H @ mean)), post


@dataclass(frozen=True)
class ObservedTrajectories:
    """What the marginal density of trajectories needs of them, for a batch of k trajectories.

    Trajectory i is ``y_i = Psi_i w + noise``, ``Psi_i = kron(I_n_dims, Phi_i)`` (dimension-
    major weights), noise ``N(0, I (x) cov_y_i)`` per sample. With the residual ``r_i = y_i -
    Psi_i mean``, the density with ``w ~ N(mean, F F^T)`` integrated out needs only

    - ``information = Psi^T C^-1 Psi = kron(cov_y^-1, Phi^T Phi)``, shape (k, p, p),
    - ``projection = Psi^T C^-1 r``, shape (k, p),
    - ``quadratic = r^T C^-1 r`` and ``log_det_noise = log det C``, shape (k,),
    - ``size``, the number of observed scalars n_steps * n_dims, shape (k,),

    by the matrix determinant lemma and Woodbury's identity (:meth:`log_density`). Building
    them costs O(n_steps n_basis^2) per trajectory, so long trajectories cost little more than
    short ones.
    """

    information: np.ndarray
    projection: np.ndarray
    quadratic: np.ndarray
    log_det_noise: np.ndarray
    size: np.ndarray

    @classmethod
    def from_features(
        cls, features: np.ndarray, residual: np.ndarray, cov_y: np.ndarray
    ) -> ObservedTrajectories:
        """The statistics of k trajectories.

        Args:
            features: ``Phi`` at each sample's phase, shape (k, n_steps, n_basis); rows of
                zeros stand for padding (no sample).
            residual: ``y - Psi mean``, shape (k, n_steps, n_dims), zero at padding.
            cov_y: Observation noise covariance of each trajectory, shape (k, n_dims, n_dims)
                or (n_dims, n_dims), symmetric positive definite.

        Returns:
            The statistics.
        """
        k, _, n_basis = features.shape
        n_dims = residual.shape[2]
        Ly = np.broadcast_to(np.linalg.cholesky(cov_y), (k, n_dims, n_dims))
        Ly_inv = np.linalg.inv(Ly)
        cy_inv = np.swapaxes(Ly_inv, 1, 2) @ Ly_inv
        white = residual @ np.swapaxes(Ly_inv, 1, 2)  # L^-1 r per sample, (k, n, d)
        gram = np.swapaxes(features, 1, 2) @ features  # (k, n_basis, n_basis)
        p = n_dims * n_basis
        info = np.einsum("kde,kab->kdaeb", cy_inv, gram).reshape(k, p, p)
        proj = np.swapaxes(np.swapaxes(features, 1, 2) @ (residual @ cy_inv), 1, 2)
        n_obs = np.count_nonzero(features.any(axis=2), axis=1)
        log_det = 2.0 * np.log(np.diagonal(Ly, axis1=1, axis2=2)).sum(axis=1) * n_obs
        return cls(info, proj.reshape(k, p), (white**2).sum(axis=(1, 2)), log_det, n_obs * n_dims)

    def rotated(self, U: np.ndarray) -> ObservedTrajectories:
        """The statistics in other weight coordinates ``w = U v``, U of shape (k, p, p)."""
        Ut = np.swapaxes(U, 1, 2)
        info = Ut @ self.information @ U
        proj = (Ut @ self.projection[..., None])[..., 0]
        return ObservedTrajectories(info, proj, self.quadratic, self.log_det_noise, self.size)

    def log_density(self, factor: np.ndarray, diagonal: bool = False) -> np.ndarray:
        """Log-densities with the weights ``w ~ N(mean, F F^T)`` integrated out.

        ``log N(r; 0, Psi F F^T Psi^T + C)`` by the determinant lemma and Woodbury: with
        ``A = I + F^T info F = L L^T`` and ``u = L^-1 F^T proj``, the quadratic form is
        ``r^T C^-1 r - |u|^2`` and the log-determinant ``log det C + 2 sum log diag L``
        (L and u from one Cholesky factorisation, :func:`_bordered_cholesky`).

        Args:
            factor: ``F``, shape (..., k, p, p) or (p, p); with ``diagonal``, the diagonal of
                a diagonal F, shape (..., k, p).
            diagonal: Whether ``factor`` is the diagonal of F.

        Returns:
            The log-densities (natural log), shape (..., k).
        """
        if diagonal:
            A = self.information * factor[..., None, :]
            A *= factor[..., :, None]
            b = factor * self.projection
        else:
            Ft = np.swapaxes(factor, -1, -2)
            A = Ft @ self.information @ factor
            b = (Ft @ self.projection[..., None])[..., 0]
        try:
            u2, log_det_a = _bordered_cholesky(A, b)
        except np.linalg.LinAlgError:
            # A = I + (positive semi-definite) has every eigenvalue >= 1; when the noise is
            # 1e30 times smaller than the weights' spread, rounding can hide that from Cholesky.
            A = 0.5 * (A + np.swapaxes(A, -1, -2)) + np.eye(A.shape[-1])
            vals, vecs = np.linalg.eigh(A)
            vals = np.maximum(vals, 1.0)
            u2 = ((np.swapaxes(vecs, -1, -2) @ b[..., None])[..., 0] ** 2 / vals).sum(axis=-1)
            log_det_a = np.log(vals).sum(axis=-1)
        quad = self.quadratic - u2
        log_det = self.log_det_noise + log_det_a
        return np.asarray(-0.5 * (quad + log_det + self.size * np.log(2.0 * np.pi)))


def _bordered_cholesky(G: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``|L^-1 b|^2`` and ``log det(I + G)`` with ``I + G = L L^T``, by one factorisation.

    The Cholesky factor of the bordered matrix ``[[I + G, b], [b^T, |b|^2 + 1]]`` is
    ``[[L, 0], [u^T, l]]`` with ``u = L^-1 b``: its last row is the forward substitution, so
    no triangular solve follows (a batched ``solve`` with L cost more than the factorisation
    itself in the held-out criterion). ``l^2 = |b|^2 + 1 - |u|^2 >= 1`` since ``I + G >= I``.
    Only the lower triangle is read, so G need not be symmetrised.

    Args:
        G: Positive semi-definite matrices, shape (..., p, p).
        b: Vectors, shape (..., p).

    Returns:
        ``|u|^2`` and ``log det(I + G)``, each shape (...,).

    Raises:
        numpy.linalg.LinAlgError: Rounding hid the definiteness from the factorisation.
    """
    p = G.shape[-1]
    M = np.empty((*G.shape[:-2], p + 1, p + 1))
    M[..., :p, :p] = G
    M[..., p, :p] = b
    M[..., :p, p] = b
    M[..., p, p] = (b**2).sum(axis=-1) + 1.0
    diagonal = np.arange(p)
    M[..., diagonal, diagonal] += 1.0
    L = np.linalg.cholesky(M)
    u2 = (L[..., p, :p] ** 2).sum(axis=-1)
    return u2, 2.0 * np.log(L[..., diagonal, diagonal]).sum(axis=-1)
