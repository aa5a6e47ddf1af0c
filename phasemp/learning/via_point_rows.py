"""Joint via-points as one linear observation of the weights, ``H w = target + noise(R)``.

Internal to :mod:`phasemp.learning`: :meth:`ProMP.condition
<phasemp.learning.promp.ProMP.condition>` conditions on the observation built here (paper Eq.
12-13; docs/design.md, "Conditioning").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy import linalg

from phasemp.learning.basis import GaussianBasis
from phasemp.via_points import JointViaPoint

__all__ = ["via_point_observation"]


def via_point_observation(
    via_points: Sequence[JointViaPoint],
    basis: GaussianBasis,
    n_dims: int,
    phase_velocity: Callable[[float], float],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows, targets and noise of via-points on dimension-major weights.

    Args:
        via_points: Checked via-points (positions or velocities, all or some dimensions).
        basis: The model's features.
        n_dims: The model's number of dimensions.
        phase_velocity: dphase/dt at a phase, in [1/s], for velocity via-points that give none.

    Returns:
        H, shape (m, n_dims * n_basis); the targets, shape (m,); their covariance R, shape
        (m, m), block-diagonal by via-point.

    Raises:
        InvalidViaPointError: A via-point on dimensions the model does not have.
    """
    nb = basis.n_basis
    blocks = []
    for vp in via_points:
        dims = vp.dimensions(n_dims)
        if vp.derivative == 0:
            feats = basis.features_at(vp.phase)
        else:
            pd = phase_velocity(vp.phase) if vp.phase_velocity is None else vp.phase_velocity
            feats = basis.features(vp.phase, derivative=1)[0] * pd
        H = np.zeros((len(dims), n_dims * nb))
        for row, d in enumerate(dims):  # slices: cheaper than fancy indexing for a few rows
            H[row, d * nb : (d + 1) * nb] = feats
        blocks.append((H, vp.value, np.asarray(vp.cov)))
    if len(blocks) == 1:
        return blocks[0]
    return (
        np.vstack([b[0] for b in blocks]),
        np.concatenate([b[1] for b in blocks]),
        linalg.block_diag(*[b[2] for b in blocks]),
    )
