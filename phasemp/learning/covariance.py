"""Covariance estimation with shrinkage, so few demonstrations still give a usable model."""

from __future__ import annotations

import numpy as np

__all__ = ["shrunk_covariance"]


def shrunk_covariance(samples: np.ndarray) -> tuple[np.ndarray, float]:
    """Empirical covariance shrunk towards a scaled identity (Ledoit-Wolf intensity).

    ``cov = (1 - alpha) S + alpha (tr(S) / p) I + eps I``, with S the unbiased empirical
    covariance and alpha the Ledoit-Wolf estimate of the optimal intensity. The target has the
    same trace as S, so the trace (the total variance) is kept; ``eps`` is a tiny floor that
    keeps the result positive definite when every sample is identical.

    Args:
        samples: Samples, shape (n_samples, p), n_samples >= 2.

    Returns:
        The covariance, shape (p, p), symmetric positive definite, and alpha in [0, 1].
    """
    n, p = samples.shape
    X = samples - samples.mean(axis=0)
    S = X.T @ X / (n - 1)
    Sn = X.T @ X / n
    mu = np.trace(Sn) / p
    delta = np.sum((Sn - mu * np.eye(p)) ** 2)
    beta = (np.sum(np.sum(X**2, axis=1) ** 2) - n * np.sum(Sn**2)) / n**2
    alpha = 1.0 if delta <= 0 else float(np.clip(beta / delta, 0.0, 1.0))
    scale = np.trace(S) / p
    eps = 1e-12 * max(scale, float(np.mean(samples**2)), 1e-300)
    cov = (1.0 - alpha) * S + (alpha * scale + eps) * np.eye(p)
    return 0.5 * (cov + cov.T), alpha
