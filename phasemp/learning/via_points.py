"""Joint-space via-points: what a conditioned ProMP must pass through (DESIGN.md point 9)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import InvalidViaPointError

__all__ = ["DEFAULT_VIA_POINT_VARIANCE", "JointViaPoint"]

#: Variance of a via-point given without a covariance, in squared units of y (about 1e-3 std).
DEFAULT_VIA_POINT_VARIANCE = 1e-6


@dataclass(frozen=True)
class JointViaPoint:
    """A value the movement should have at a phase.

    Attributes:
        phase: Where along the movement, in [0, 1].
        value: Target values, shape (n_constrained,), in the units of y (positions) or units per
            [s] (velocities).
        dims: Indices of the constrained dimensions, shape (n_constrained,); ``None`` means all,
            in order.
        derivative: 0 constrains positions, 1 velocities (time derivatives).
        cov: Covariance of the target, shape (n_constrained, n_constrained), symmetric positive
            semi-definite (zero pins the value exactly); a scalar is a variance on every
            constrained dimension; ``None`` uses :data:`DEFAULT_VIA_POINT_VARIANCE`.
        phase_velocity: dphase/dt used to turn a velocity target into a phase derivative, in
            [1/s]; ``None`` takes the model's reference timing at ``phase``.
    """

    phase: float
    value: np.ndarray
    dims: tuple[int, ...] | None = None
    derivative: int = 0
    cov: np.ndarray | float | None = None
    phase_velocity: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.phase) and 0.0 <= self.phase <= 1.0):
            raise InvalidViaPointError(f"expected a via-point phase in [0, 1], got {self.phase!r}")
        value = np.atleast_1d(np.array(self.value, dtype=float))
        if value.ndim != 1 or not np.all(np.isfinite(value)):
            raise InvalidViaPointError(
                f"expected a finite value of shape (n_constrained,), got {np.asarray(self.value)!r}"
            )
        object.__setattr__(self, "value", value)
        if self.dims is not None:
            dims = tuple(int(d) for d in np.atleast_1d(self.dims))
            if len(dims) != value.size or len(set(dims)) != len(dims):
                raise InvalidViaPointError(
                    f"expected {value.size} distinct dims for a value of {value.size} entries, "
                    f"got dims {dims}"
                )
            object.__setattr__(self, "dims", dims)
        if self.derivative not in (0, 1):
            raise InvalidViaPointError(
                f"expected derivative 0 (position) or 1 (velocity), got {self.derivative!r}"
            )
        object.__setattr__(self, "cov", _checked_cov(self.cov, value.size))
        if self.phase_velocity is not None and not np.isfinite(self.phase_velocity):
            raise InvalidViaPointError(
                f"expected a finite phase_velocity, got {self.phase_velocity!r}"
            )

    def dimensions(self, n_dims: int) -> tuple[int, ...]:
        """The constrained dimensions, checked against a model with ``n_dims`` dimensions."""
        dims = tuple(range(n_dims)) if self.dims is None else self.dims
        if len(dims) != self.value.size or any(d < 0 or d >= n_dims for d in dims):
            raise InvalidViaPointError(
                f"expected a via-point on dimensions within 0..{n_dims - 1} with one value each, "
                f"got dims {dims} and {self.value.size} values"
            )
        return dims


def _checked_cov(cov: ArrayLike | None, k: int) -> np.ndarray:
    if cov is None:
        return np.eye(k) * DEFAULT_VIA_POINT_VARIANCE
    c = np.array(cov, dtype=float)
    if c.ndim == 0:
        c = np.eye(k) * float(c)
    if c.shape != (k, k) or not np.all(np.isfinite(c)):
        raise InvalidViaPointError(f"expected a finite covariance of shape ({k}, {k}), got {c!r}")
    scale = float(np.abs(c).max()) if k else 0.0
    if k and float(np.abs(c - c.T).max()) > 1e-10 * scale:
        raise InvalidViaPointError(f"expected a symmetric covariance, got {c.tolist()}")
    if k and not np.all(np.diag(c) >= 0.0):
        raise InvalidViaPointError(f"expected non-negative variances, got {np.diag(c).tolist()}")
    if k > 1 and np.count_nonzero(c - np.diag(np.diag(c))):
        low = float(np.linalg.eigvalsh(c)[0])
        if low < -1e-12 * scale:
            raise InvalidViaPointError(
                f"expected a positive semi-definite covariance, got eigenvalue {low:.3g}"
            )
    return c


def stack_via_points(via_points: JointViaPoint | Sequence[JointViaPoint]) -> list[JointViaPoint]:
    """Accept one via-point or a sequence of them; return a list (validated types)."""
    items: list[JointViaPoint] = (
        [via_points] if isinstance(via_points, JointViaPoint) else list(via_points)
    )
    for vp in items:
        if not isinstance(vp, JointViaPoint):
            raise InvalidViaPointError(f"expected JointViaPoint, got {type(vp).__name__}")
    if not items:
        raise InvalidViaPointError("expected at least one via-point, got none")
    return items
