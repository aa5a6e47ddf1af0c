"""Normalised Gaussian features over phase (paper Eq. 2, with its missing minus sign restored)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import InvalidParameterError

__all__ = ["GaussianBasis"]


class GaussianBasis:
    """Normalised radial basis functions on the phase interval [0, 1].

    ``b_k(phase) = exp(-(phase - c_k)^2 / (2 h^2))`` with centres ``c_k = (k - 1) / (N - 1)``, and
    ``Phi_k = b_k / sum_j b_j`` (Eq. 2). ``h`` is the width (standard deviation) of each bell; the
    paper's ``h_k = 0.15`` read as a variance makes the nine normalised features numerically
    collinear, read as a width they are well conditioned.

    Args:
        n_basis: Number of features N (at least 2).
        width: Standard deviation h of each bell, in units of phase (> 0).
    """

    def __init__(self, n_basis: int = 9, width: float = 0.15) -> None:
        if int(n_basis) != n_basis or n_basis < 2:
            raise InvalidParameterError(f"expected n_basis an integer >= 2, got {n_basis!r}")
        if not np.isfinite(width) or width <= 0:
            raise InvalidParameterError(f"expected width > 0, got {width!r}")
        self.n_basis = int(n_basis)
        self.width = float(width)
        self.centers = np.linspace(0.0, 1.0, self.n_basis)
        self._scale = -0.5 / self.width**2

    def __repr__(self) -> str:
        return f"GaussianBasis(n_basis={self.n_basis}, width={self.width})"

    def features(self, phase: ArrayLike, derivative: int = 0) -> np.ndarray:
        """Features or their derivatives with respect to phase.

        Args:
            phase: Phases, shape (n_phase,) (or a scalar), in [0, 1]. Values outside are
                evaluated as they are (the features extend smoothly).
            derivative: 0 for Phi, 1 for dPhi/dphase, 2 for d2Phi/dphase2, 3 for d3Phi/dphase3.

        Returns:
            Array of shape (n_phase, n_basis).
        """
        return self.features_and_derivatives(phase, max_derivative=derivative)[derivative]

    def features_at(self, phase: float | np.ndarray) -> np.ndarray:
        """Features at phases in [0, 1]: the fast path of conditioning and recognition.

        Elementwise per phase (no BLAS), so a batch and its phases one at a time give the same
        bits; each row's largest exponent is shifted to 0.

        Args:
            phase: A phase, or phases of shape (n,), in [0, 1] (not checked: callers validate).

        Returns:
            Phi, shape (n_basis,) for one phase, (n, n_basis) for several.
        """
        e = self.centers - np.asarray(phase, dtype=float)[..., None]
        e *= e  # in place: conditioning on one via-point spends a fifth of its time here
        e *= self._scale
        e -= np.maximum.reduce(e, axis=-1, keepdims=True)
        np.exp(e, out=e)
        e /= np.add.reduce(e, axis=-1, keepdims=True)
        return e

    def design_matrix(self, features: np.ndarray, n_dims: int) -> np.ndarray:
        """``Psi = kron(I_n_dims, Phi)`` at each phase: weights are dimension-major.

        The one place that lays features out as the observation matrix of ``y = Psi w``.

        Args:
            features: Phi (or a derivative) at n phases, shape (n, n_basis).
            n_dims: Number of dimensions.

        Returns:
            Psi, shape (n, n_dims, n_dims * n_basis).
        """
        n = features.shape[0]
        out = np.zeros((n, n_dims, n_dims, self.n_basis))
        for d in range(n_dims):
            out[:, d, d, :] = features
        return out.reshape(n, n_dims, n_dims * self.n_basis)

    def features_and_derivatives(
        self, phase: ArrayLike, max_derivative: int = 2
    ) -> tuple[np.ndarray, ...]:
        """Features and their phase derivatives up to ``max_derivative`` in one pass.

        Args:
            phase: Phases, shape (n_phase,) (or a scalar).
            max_derivative: Highest derivative wanted, 0, 1, 2 or 3.

        Returns:
            Tuple of ``max_derivative + 1`` arrays of shape (n_phase, n_basis): Phi, dPhi/dphase,
            d2Phi/dphase2, d3Phi/dphase3.
        """
        if max_derivative not in (0, 1, 2, 3):
            raise InvalidParameterError(f"expected derivative 0, 1, 2 or 3, got {max_derivative!r}")
        x = np.atleast_1d(np.asarray(phase, dtype=float))
        h2 = self.width**2
        d = x[:, None] - self.centers
        # Shift each row's exponent by that of its nearest centre (its largest): the ratios are
        # unchanged and nothing underflows, however far outside [0, 1] the phase lies.
        nearest = np.rint(np.clip(x, 0.0, 1.0) * (self.n_basis - 1)) / (self.n_basis - 1)
        # In place, the same operations in the same order as the formulas in the comments: no
        # temporaries of (n_phase, n_basis) (the alignment calls this on 10^5 phases and more).
        b = d * d
        np.subtract(((x - nearest) ** 2)[:, None], b, out=b)
        b *= 0.5 / h2
        np.exp(b, out=b)  # b = exp(((x - nearest)^2 - d^2) / (2 h^2))
        # Row sums as products with ones: a matrix product sums a short axis faster.
        ones = np.ones(self.n_basis)
        inv = 1.0 / (b @ ones)
        phi = b * inv[:, None]
        if max_derivative == 0:
            return (phi,)
        # b' = -b d / h^2, b'' = b (d^2 / h^4 - 1 / h^2); with the sums S0, S1, S2 of b, b', b'':
        # phi' = (b' - phi S1) / S0 and phi'' = (b'' - 2 phi' S1 - phi S2) / S0.
        db = b * d
        db *= -1.0 / h2
        s1 = (db @ ones)[:, None]
        dphi = phi * s1
        np.subtract(db, dphi, out=dphi)
        dphi *= inv[:, None]
        if max_derivative == 1:
            return phi, dphi
        ddb = b * (d * d / h2**2 - 1.0 / h2)
        s2 = (ddb @ ones)[:, None]
        ddphi = (ddb - 2.0 * dphi * s1 - phi * s2) * inv[:, None]
        if max_derivative == 2:
            return phi, dphi, ddphi
        # b''' = b (3 d / h^4 - d^3 / h^6); phi''' = (b''' - 3 phi'' S1 - 3 phi' S2 - phi S3) / S0.
        dddb = b * (3.0 * d / h2**2 - d**3 / h2**3)
        s3 = (dddb @ ones)[:, None]
        dddphi = (dddb - 3.0 * ddphi * s1 - 3.0 * dphi * s2 - phi * s3) * inv[:, None]
        return phi, dphi, ddphi, dddphi
