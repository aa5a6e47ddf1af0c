"""Cartesian via-points: what a goal is in task space.

A :class:`CartesianViaPoint` asks a frame of the robot to be at a position, with an orientation,
or both, at a phase of the movement; it may constrain only some axes. Each part has its own
covariance: the position's in [m^2] on the world-frame position error, the orientation's in
[rad^2] on the world-frame SO(3) error ``log3(R_target R^T)``. It is conditioned on by
:func:`phasemp.kinematics.task_space.condition_on_cartesian` (DESIGN.md point 10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import InvalidViaPointError

__all__ = [
    "DEFAULT_ORIENTATION_VARIANCE",
    "DEFAULT_POSITION_VARIANCE",
    "CartesianViaPoint",
]

#: Variance of a position target given without a covariance, in [m^2] (a 1 um deviation).
DEFAULT_POSITION_VARIANCE = 1e-12
#: Variance of an orientation target given without a covariance, in [rad^2] (1e-5 rad).
DEFAULT_ORIENTATION_VARIANCE = 1e-10

_ALL_AXES = (0, 1, 2)
_ROTATION_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class CartesianViaPoint:
    """A pose (or part of one) a robot frame should have at a phase of the movement.

    The defaults make a hard constraint: with :data:`DEFAULT_POSITION_VARIANCE` and
    :data:`DEFAULT_ORIENTATION_VARIANCE` a conditioned mean reaches the target to about 1e-6 m and
    1e-5 rad. Larger covariances make soft goals (the posterior mean then stays between the
    prior and the target).

    Attributes:
        phase: Where along the movement, in [0, 1].
        frame: Name of the robot frame; ``None`` is the robot's end effector.
        position: Target position of the frame's origin, shape (3,), in [m], world frame; ``None``
            leaves the position free.
        rotation: Target orientation ``R_world_frame``, shape (3, 3), a rotation matrix (checked
            to 1e-6 and re-orthonormalised); ``None`` leaves the orientation free.
        position_axes: The world axes (0 = x, 1 = y, 2 = z) of the position to constrain, sorted.
        orientation_axes: The components (world x, y, z) of the orientation error
            ``log3(R_target R^T)`` to constrain, sorted.
        position_cov: Covariance of the position target, in [m^2]: a scalar variance per axis, a
            (3, 3) matrix (its block of ``position_axes`` is used) or a (k, k) matrix for the k
            constrained axes; stored as (k, k). Symmetric positive definite.
        orientation_cov: Covariance of the orientation error, in [rad^2], given as
            ``position_cov``; stored as (k, k) for the k constrained orientation axes.

    Raises:
        InvalidViaPointError: A phase outside [0, 1], neither position nor rotation, a malformed
            target, axes that are not distinct indices 0-2, or a covariance that is not finite,
            symmetric and positive definite.
    """

    phase: float
    frame: str | None = None
    position: np.ndarray | None = None
    rotation: np.ndarray | None = None
    position_axes: tuple[int, ...] = _ALL_AXES
    orientation_axes: tuple[int, ...] = _ALL_AXES
    position_cov: np.ndarray | float | None = None
    orientation_cov: np.ndarray | float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.phase) and 0.0 <= self.phase <= 1.0):
            raise InvalidViaPointError(f"expected a via-point phase in [0, 1], got {self.phase!r}")
        object.__setattr__(self, "phase", float(self.phase))
        if self.frame is not None and not isinstance(self.frame, str):
            raise InvalidViaPointError(f"expected a frame name or None, got {self.frame!r}")
        if self.position is None and self.rotation is None:
            raise InvalidViaPointError("expected a position, a rotation or both, got neither")
        pos_axes = _checked_axes(self.position_axes, "position_axes")
        rot_axes = _checked_axes(self.orientation_axes, "orientation_axes")
        object.__setattr__(self, "position_axes", pos_axes)
        object.__setattr__(self, "orientation_axes", rot_axes)
        if self.position is not None:
            object.__setattr__(self, "position", _checked_position(self.position))
            cov = _checked_cov(self.position_cov, pos_axes, DEFAULT_POSITION_VARIANCE, "position")
            object.__setattr__(self, "position_cov", cov)
        if self.rotation is not None:
            object.__setattr__(self, "rotation", _checked_rotation(self.rotation))
            cov = _checked_cov(
                self.orientation_cov, rot_axes, DEFAULT_ORIENTATION_VARIANCE, "orientation"
            )
            object.__setattr__(self, "orientation_cov", cov)

    @property
    def n_rows(self) -> int:
        """Number of scalar constraints: constrained position axes plus orientation axes."""
        n_pos = len(self.position_axes) if self.position is not None else 0
        n_rot = len(self.orientation_axes) if self.rotation is not None else 0
        return n_pos + n_rot

    def covariance(self) -> np.ndarray:
        """Covariance of all constraints, position rows first, shape (n_rows, n_rows).

        Position entries in [m^2], orientation entries in [rad^2]; no cross terms.
        """
        out = np.zeros((self.n_rows, self.n_rows))
        k = 0
        for cov in (self.position_cov, self.orientation_cov):
            if isinstance(cov, np.ndarray):
                n = cov.shape[0]
                out[k : k + n, k : k + n] = cov
                k += n
        return out


def _frozen(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _checked_axes(axes: object, name: str) -> tuple[int, ...]:
    try:
        values = tuple(sorted(int(a) for a in np.atleast_1d(np.asarray(axes))))
    except (TypeError, ValueError):
        values = ()
    if not values or len(set(values)) != len(values) or not set(values) <= set(_ALL_AXES):
        raise InvalidViaPointError(
            f"expected {name} as distinct axes among 0, 1, 2 (x, y, z), at least one, got {axes!r}"
        )
    return values


def _checked_position(position: ArrayLike) -> np.ndarray:
    p = np.array(position, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InvalidViaPointError(
            f"expected a finite position of shape (3,) in [m], got {np.asarray(position)!r}"
        )
    return _frozen(p)


def _checked_rotation(rotation: ArrayLike) -> np.ndarray:
    R = np.array(rotation, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidViaPointError(
            f"expected a finite rotation matrix of shape (3, 3), got shape {R.shape}"
        )
    orth_error = float(np.abs(R.T @ R - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if orth_error > _ROTATION_TOL or abs(det - 1.0) > _ROTATION_TOL:
        raise InvalidViaPointError(
            "expected a rotation matrix (R^T R = I, det R = +1, to 1e-6), got "
            f"max |R^T R - I| = {orth_error:.3g} and det R = {det:.6g}"
        )
    u, _, vt = np.linalg.svd(R)
    return _frozen(u @ vt)


def _checked_cov(
    cov: ArrayLike | None, axes: tuple[int, ...], default: float, name: str
) -> np.ndarray:
    k = len(axes)
    if cov is None:
        return _frozen(np.eye(k) * default)
    c = np.array(cov, dtype=float)
    if c.ndim == 0:
        c = np.eye(k) * float(c)
    elif c.shape == (3, 3) and k < 3:
        c = c[np.ix_(axes, axes)]
    unit = "m^2" if name == "position" else "rad^2"
    if c.shape != (k, k) or not np.all(np.isfinite(c)):
        raise InvalidViaPointError(
            f"expected a finite {name}_cov in [{unit}]: a scalar, (3, 3) or ({k}, {k}) for the "
            f"{k} constrained axes, got {np.asarray(cov).tolist()!r}"
        )
    if not np.allclose(c, c.T, rtol=1e-10, atol=0.0):
        raise InvalidViaPointError(f"expected a symmetric {name}_cov, got {c.tolist()}")
    smallest = float(np.linalg.eigvalsh(c).min())
    if smallest <= 0.0:
        raise InvalidViaPointError(
            f"expected a positive definite {name}_cov in [{unit}] (use a small variance such as "
            f"{default:g} for a hard constraint), got smallest eigenvalue {smallest:.3g}"
        )
    return _frozen(0.5 * (c + c.T))
