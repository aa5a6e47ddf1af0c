"""Covariance estimation with shrinkage, and the factor that samples and whitens with it.

The weight covariance of a ProMP is ``cov(alpha) = (1 - alpha) S + (alpha + eps) T``: the
unbiased empirical covariance S shrunk towards a target T by an intensity alpha in [0, 1]
(docs/design.md, "Fit"). The intensity is chosen by the held-out likelihood
(:mod:`phasemp.learning.held_out`), which weighs many intensities on many subsets of the
demonstrations: :class:`ShrinkagePath` gives every intensity's covariance from one
eigendecomposition.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import PhasempError
from phasemp.learning.basis import GaussianBasis

__all__ = [
    "PHASE_GRID",
    "ShrinkagePath",
    "checked_covariance",
    "covariance_factor",
    "identity_target",
    "ledoit_wolf_intensity",
    "shrinkage_path",
    "trajectory_target",
]

PHASE_GRID = np.linspace(0.0, 1.0, 101)
"""Phases on which :func:`trajectory_target` reads the spread of the trajectories."""

_PINV_RIDGE = 1e-9  # ridge of the fit of the target's deviations, relative to the mean eigenvalue
_WHITE = 1e-4  # part of white deviations in the target, relative to the mean spread
_EPS = 1e-10  # the part of the target always added: positive definite even when S is zero


@dataclass(frozen=True)
class ShrinkagePath:
    """The covariances ``(1 - alpha) S + (alpha + eps) T`` of every intensity alpha at once.

    With ``T = L L^T`` (Cholesky) and ``L^-1 S L^-T = V diag(rho) V^T``:
    ``cov(alpha) = U diag(lam) U^T`` with ``U = L V`` and ``lam = (1 - alpha) rho + alpha + eps``,
    so ``U diag(sqrt(lam))`` is a factor of every ``cov(alpha)``. Works on a batch of
    covariances (leading axes).

    Attributes:
        U: Shape (..., p, p).
        rho: Eigenvalues of the scaled covariance, shape (..., p), >= 0.
    """

    U: np.ndarray
    rho: np.ndarray

    @classmethod
    def from_target(cls, S: np.ndarray, T: np.ndarray) -> ShrinkagePath:
        """The path from covariances S towards targets T, both shape (..., p, p).

        Args:
            S: Symmetric positive semi-definite matrices.
            T: Symmetric positive definite matrices.

        Returns:
            The path.
        """
        L = np.linalg.cholesky(T)
        Linv = np.linalg.inv(L)
        scaled = Linv @ S @ np.swapaxes(Linv, -1, -2)
        rho, V = np.linalg.eigh(0.5 * (scaled + np.swapaxes(scaled, -1, -2)))
        return cls(L @ V, np.maximum(rho, 0.0))

    def scales(self, alpha: ArrayLike) -> np.ndarray:
        """``sqrt(lam(alpha))``: with U, a factor of ``cov(alpha)``.

        Args:
            alpha: Intensities in [0, 1], broadcastable against ``rho[..., 0]``.

        Returns:
            Shape ``(*broadcast(alpha, rho[..., 0]).shape, p)``.
        """
        a = np.asarray(alpha, dtype=float)[..., None]
        return np.sqrt((1.0 - a) * self.rho + a + _EPS)

    def covariance(self, alpha: float) -> np.ndarray:
        """``cov(alpha)``, symmetric positive definite, shape (..., p, p)."""
        F = self.U * self.scales(alpha)[..., None, :]
        cov = F @ np.swapaxes(F, -1, -2)
        return 0.5 * (cov + np.swapaxes(cov, -1, -2))


def shrinkage_path(
    S: np.ndarray,
    n_samples: ArrayLike,
    target: str,
    basis: GaussianBasis,
    n_dims: int,
    min_variance: float,
) -> ShrinkagePath:
    """The shrinkage path of covariances S, shape (..., p, p), towards a target.

    Args:
        S: Weight covariances (dimension-major), shape (..., p, p).
        n_samples: Number of samples each S was estimated from, broadcastable to S's leading
            axes.
        target: "trajectory" (:func:`trajectory_target`, what a fit uses) or "identity"
            (:func:`identity_target`, the Ledoit-Wolf target).
        basis: The features of the weights (for "trajectory", read on :data:`PHASE_GRID`
            with the features' width as correlation length).
        n_dims: Number of dimensions.
        min_variance: Floor on the target's variances, in the units of S (> 0).

    Returns:
        The path.
    """
    if target == "identity":
        return ShrinkagePath.from_target(S, identity_target(S, min_variance))
    features = basis.features(PHASE_GRID)
    T = trajectory_target(S, n_samples, features, PHASE_GRID, basis.width, n_dims, min_variance)
    return ShrinkagePath.from_target(S, T)


def identity_target(S: np.ndarray, min_variance: float) -> np.ndarray:
    """The Ledoit-Wolf target ``tr(S) / p I`` (floored at ``min_variance``), shape (..., p, p)."""
    p = S.shape[-1]
    mean_var = np.trace(S, axis1=-2, axis2=-1) / p
    return np.maximum(mean_var, min_variance)[..., None, None] * np.eye(p)


def trajectory_target(
    S: np.ndarray, n_samples: ArrayLike, features: np.ndarray, grid: np.ndarray, length: float,
    n_dims: int, min_variance: float,
) -> np.ndarray:  # fmt: skip
    """The weight covariance of smooth deviations along the trajectory, as wide as S's.

    With ``Phi`` the features on a phase grid, ``C_j = Phi_j S Phi_j^T`` (n_dims x n_dims) is the
    covariance S gives the dimensions at phase j. From n samples it determines at most n - 1
    directions of the n_dims: its off-diagonal part is kept in proportion,
    ``c = min(1, (n - 1) / n_dims)``, ``C'_j = c C_j + (1 - c) diag(C_j) = A_j A_j^T``. The
    target is the weight covariance (through the ridge fit ``Phi^+``) of deviations
    ``A_j xi_j`` whose standard normal ``xi`` are correlated along the phase by a Gaussian
    kernel of ``length``: every phase keeps the spread (and, as far as the samples determine it,
    the coupling of the dimensions) the demonstrations show there, up to the smoothing of the
    features, and what is given up is the correlation along the movement, the part few
    demonstrations cannot determine. (Shrinking towards the identity, or the
    diagonal, of the weights instead spreads the narrow start of a movement as wide as its
    middle: the features overlap, and neighbouring weights vary in opposite directions that
    cancel on the trajectory: on the strokes data set, 4 demonstrations per class, that cut the
    recognition accuracy after 20 % of a movement from about 0.75 to about 0.5.)

    Args:
        S: Weight covariances, shape (..., p, p), p = n_dims * n_basis (dimension-major).
        n_samples: Number of samples each S was estimated from, broadcastable to S's leading
            axes.
        features: ``Phi`` on the phase grid, shape (g, n_basis), g >= n_basis.
        grid: The grid's phases, shape (g,).
        length: Correlation length of the kernel, in units of phase (> 0): the features' width.
        n_dims: Number of dimensions.
        min_variance: Floor on the variances of every ``C_j``, in the units of S (> 0); at
            least 1e-12 of the mean spread of all dimensions.

    Returns:
        T, shape (..., p, p), symmetric positive definite.
    """
    g, nb = features.shape
    lead = S.shape[:-2]
    d = n_dims
    C = _per_phase(np.moveaxis(S.reshape(*lead, d, nb, d, nb), -3, -2), features)
    C = 0.5 * (C + np.swapaxes(C, -1, -2))
    # A dimension that never moves gets 1e-12 of the others' spread (T stays definite).
    mean_spread = np.einsum("...jdd->...", C)[..., None, None, None] / (g * d)
    C = C + np.maximum(min_variance, 1e-12 * mean_spread) * np.eye(d)
    coupling = np.clip((np.asarray(n_samples, dtype=float) - 1.0) / d, 0.0, 1.0)
    coupling = np.broadcast_to(coupling, lead)[..., None, None, None]
    C = coupling * C + (1.0 - coupling) * (np.einsum("...jdd->...jd", C)[..., None] * np.eye(d))
    vals, vecs = np.linalg.eigh(C)
    A = vecs * np.sqrt(np.maximum(vals, 0.0))[..., None, :]  # (..., g, d, d)
    gram = features.T @ features
    pinv = np.linalg.solve(gram + _PINV_RIDGE * np.trace(gram) / nb * np.eye(nb), features.T)
    Q = _kernel_factor(grid.tobytes(), float(length))  # (g, r), the kernel is Q Q^T
    # The factor B[(d, k), (f, r)] = sum_j pinv[k, j] A_j[d, f] Q[j, r], then T = B B^T.
    M = A[..., None] * Q[:, None, None, :]  # (..., g, d, f, r)
    B = np.moveaxis(pinv @ M.reshape(*lead, g, -1), -2, -1)  # (..., d f r, nb)
    B = np.swapaxes(B.reshape(*lead, d, -1, nb), -1, -2).reshape(*lead, d * nb, -1)
    T = B @ np.swapaxes(B, -1, -2)
    # White deviations of each dimension's mean spread, fitted: variance mostly in the weight
    # directions the trajectory hardly sees, which the smooth part lacks (conditioning).
    spread = np.einsum("...jdd->...d", C) / g  # (..., d)
    white = np.linalg.inv(gram / g + _PINV_RIDGE * np.trace(gram) / (g * nb) * np.eye(nb))
    T = T + _WHITE * np.einsum("...d,de,kl->...dkel", spread, np.eye(d), white).reshape(T.shape)
    T = 0.5 * (T + np.swapaxes(T, -1, -2))
    # Rounding can leave a product B B^T of rank-deficient factors -1e-31 indefinite.
    mean_var = np.trace(T, axis1=-2, axis2=-1)[..., None, None] / T.shape[-1]
    return T + _EPS * mean_var * np.eye(T.shape[-1])


def _per_phase(blocks: np.ndarray, features: np.ndarray) -> np.ndarray:
    """``Phi_j X_de Phi_j^T`` for blocks X (..., d, d, nb, nb): shape (..., g, d, d)."""
    left = features @ blocks  # (..., d, d, g, nb)
    values = np.einsum("...gk,gk->...g", left, features)
    return np.moveaxis(values, -1, -3)


@functools.lru_cache(maxsize=16)
def _kernel_factor(grid_bytes: bytes, length: float) -> np.ndarray:
    """Q with ``Q Q^T`` the Gaussian kernel of ``length`` on the grid (eigenvalues > 1e-10).

    The grid comes as its bytes: the factor depends on the grid and the length alone, and one
    fit asks for it once per held-out option (its eigendecomposition was a third of the
    target's time). Read-only, since it is shared.
    """
    grid = np.frombuffer(grid_bytes)
    values, vectors = np.linalg.eigh(np.exp(-0.5 * ((grid[:, None] - grid[None, :]) / length) ** 2))
    keep = values > 1e-10 * values.max()
    Q = vectors[:, keep] * np.sqrt(values[keep])
    Q.flags.writeable = False
    return Q


def ledoit_wolf_intensity(samples: np.ndarray) -> float:
    """Ledoit-Wolf estimate of the best shrinkage towards a scaled identity, in [0, 1].

    Args:
        samples: Samples, shape (n_samples, p), n_samples >= 2.

    Returns:
        The intensity.
    """
    n, p = samples.shape
    X = samples - samples.mean(axis=0)
    Sn = X.T @ X / n
    mu = np.trace(Sn) / p
    delta = np.sum((Sn - mu * np.eye(p)) ** 2)
    beta = (np.sum(np.sum(X**2, axis=1) ** 2) - n * np.sum(Sn**2)) / n**2
    return 1.0 if not delta > 0 else float(np.clip(beta / delta, 0.0, 1.0))


def covariance_factor(cov: ArrayLike) -> np.ndarray:
    """A factor L with ``L L^T = cov``, shape (p, p): for sampling and whitening.

    The Cholesky factor (lower triangular), or the eigen-factor (negative eigenvalues clipped to
    zero) when ``cov`` is only positive semi-definite.

    Args:
        cov: A symmetric positive semi-definite matrix, shape (p, p).

    Returns:
        L, shape (p, p).
    """
    c = np.asarray(cov, dtype=float)
    try:
        return np.linalg.cholesky(c)
    except np.linalg.LinAlgError:
        vals, vecs = np.linalg.eigh(0.5 * (c + c.T))
        return np.asarray(vecs * np.sqrt(np.clip(vals, 0.0, None)))


def checked_covariance(
    cov: ArrayLike, shape: tuple[int, int], what: str, error: type[PhasempError]
) -> np.ndarray:
    """A covariance matrix checked: finite, of the given shape, symmetric, positive semi-definite.

    Args:
        cov: The matrix.
        shape: Its expected shape (p, p).
        what: Its name, for the message.
        error: The error to raise (a :class:`~phasemp.errors.PhasempError` subclass).

    Returns:
        The matrix, as floats, shape (p, p).

    Raises:
        PhasempError: Of class ``error``, saying what was expected and what came.
    """
    c = np.array(cov, dtype=float)
    if c.shape != shape:
        raise error(f"expected {what} of shape {shape}, got shape {c.shape}")
    if not np.all(np.isfinite(c)):
        raise error(f"expected a finite {what}, got NaN or inf")
    scale = float(np.abs(c).max(initial=0.0))
    asym = float(np.abs(c - c.T).max(initial=0.0))
    if asym > 1e-10 * scale:
        raise error(f"expected a symmetric {what}, got an asymmetry of {asym:.3g}")
    low = float(np.linalg.eigvalsh(0.5 * (c + c.T))[0]) if c.size else 0.0
    if low < -1e-10 * scale:
        raise error(f"expected a positive semi-definite {what}, got eigenvalue {low:.3g}")
    return c
