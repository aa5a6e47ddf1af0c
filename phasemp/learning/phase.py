"""Sigmoidal phase profiles (paper Eq. 5; docs/design.md, "Phase profile")."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import special

from phasemp.errors import InvalidParameterError

__all__ = ["BetaPhase", "LinearPhase", "beta_cdf", "beta_pdf", "profile_phases"]

# Inside this margin of s = 0 or 1 the beta density is evaluated at the margin: for a < 1 or b < 1
# it is infinite at the ends and the derivatives would not be finite.
_EDGE = 1e-12
_POLYNOMIAL = (1.0, 2.0, 3.0)  # integer shapes whose I_{a,b} is a short polynomial


def beta_cdf(a: ArrayLike, b: ArrayLike, s: np.ndarray) -> np.ndarray:
    """The regularised incomplete beta function ``I_{a,b}(s)`` (paper Eq. 5's profile).

    For integer shapes up to 3 (the linear, the default (2, 2), (2, 1), ...) the Bernstein sum
    ``sum_{j=a}^{a+b-1} C(a+b-1, j) s^j (1-s)^(a+b-1-j)``, several times faster than scipy's
    ``betainc`` and equal to it within rounding; otherwise ``betainc``.

    Args:
        a: First shape, scalar or broadcastable against s (one value throughout for the
            polynomial path).
        b: Second shape, likewise.
        s: Normalised times in [0, 1], any shape.

    Returns:
        The phases, the shape of ``np.broadcast(a, b, s)``.
    """
    shape = _common_integer_shape(a, b)
    if shape is None:
        return np.asarray(special.betainc(a, b, s))
    ia, ib = shape
    n = ia + ib - 1
    out = np.zeros(np.broadcast(np.asarray(a), np.asarray(b), s).shape)
    for j in range(ia, n + 1):
        out = out + special.comb(n, j) * s**j * (1.0 - s) ** (n - j)
    return out


def beta_pdf(a: ArrayLike, b: ArrayLike, s: np.ndarray) -> np.ndarray:
    """The beta density ``s^(a-1) (1-s)^(b-1) / B(a, b)`` at s inside (0, 1), any shape."""
    shape = _common_integer_shape(a, b)
    if shape is None:
        a_arr, b_arr = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        log_pdf = (a_arr - 1.0) * np.log(s) + (b_arr - 1.0) * np.log1p(-s)
        return np.asarray(np.exp(log_pdf - special.betaln(a_arr, b_arr)))
    ia, ib = shape
    norm = 1.0 / float(special.beta(ia, ib))
    out = np.asarray(norm * s ** (ia - 1) * (1.0 - s) ** (ib - 1))
    return np.broadcast_to(out, np.broadcast(np.asarray(a), np.asarray(b), s).shape)


def _common_integer_shape(a: ArrayLike, b: ArrayLike) -> tuple[int, int] | None:
    """(a, b) when every a is one of 1, 2, 3 and every b too (each one value), else None."""
    a_arr, b_arr = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a0, b0 = float(a_arr.flat[0]), float(b_arr.flat[0])
    if a0 in _POLYNOMIAL and b0 in _POLYNOMIAL and np.all(a_arr == a0) and np.all(b_arr == b0):
        return int(a0), int(b0)
    return None


@dataclass(frozen=True)
class BetaPhase:
    """Phase profile ``phase(t) = I_{a,b}(s)``, ``s = clip((t - delta1) / D, 0, 1)``.

    ``D = t_ref + delta2 - delta1`` is the movement's duration and ``I_{a,b}`` the regularised
    incomplete beta function. ``a = b = 2`` gives ``3 s^2 - 2 s^3`` (zero phase velocity at both
    ends), ``a = b = 1`` the linear profile, ``a = 2, b = 1`` a profile that ends at full speed.

    Attributes:
        a: First shape parameter (> 0).
        b: Second shape parameter (> 0).
        delta1: Shift of the movement's onset relative to the reference, in [s].
        delta2: Shift of the movement's end relative to the reference end ``t_ref``, in [s].
        t_ref: Reference duration of the demonstration set, in [s] (> 0).
    """

    a: float = 2.0
    b: float = 2.0
    delta1: float = 0.0
    delta2: float = 0.0
    t_ref: float = 1.0

    def __post_init__(self) -> None:
        for name in ("a", "b", "delta1", "delta2", "t_ref"):
            value = getattr(self, name)
            if not np.isfinite(value):
                raise InvalidParameterError(f"expected a finite {name}, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.a <= 0 or self.b <= 0:
            raise InvalidParameterError(f"expected a > 0 and b > 0, got a={self.a}, b={self.b}")
        if self.t_ref <= 0:
            raise InvalidParameterError(f"expected t_ref > 0, got {self.t_ref}")
        if self.duration <= 0:
            raise InvalidParameterError(
                "expected a positive duration t_ref + delta2 - delta1, "
                f"got {self.t_ref} + {self.delta2} - {self.delta1} = {self.duration}"
            )

    @property
    def duration(self) -> float:
        """Duration ``D = t_ref + delta2 - delta1`` of the movement, in [s]."""
        return self.t_ref + self.delta2 - self.delta1

    @property
    def t_end(self) -> float:
        """Time at which the phase reaches 1, in [s]."""
        return self.t_ref + self.delta2

    def normalized_time(self, t: ArrayLike) -> np.ndarray:
        """The clipped normalised time s.

        Args:
            t: Times, shape (n_steps,), in [s].

        Returns:
            s, shape (n_steps,), in [0, 1].
        """
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        return np.clip((t_arr - self.delta1) / self.duration, 0.0, 1.0)

    def phase(self, t: ArrayLike) -> np.ndarray:
        """Phase at times ``t``.

        Args:
            t: Times, shape (n_steps,), in [s].

        Returns:
            Phase, shape (n_steps,), in [0, 1].
        """
        return beta_cdf(self.a, self.b, self.normalized_time(t))

    def phase_velocity(self, t: ArrayLike) -> np.ndarray:
        """First time derivative of the phase, ``beta_pdf(s) / D``.

        Args:
            t: Times, shape (n_steps,), in [s].

        Returns:
            dphase/dt, shape (n_steps,), in [1/s]; zero before the onset and after the end.
        """
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        s = (t_arr - self.delta1) / self.duration
        inside = (s >= 0.0) & (s <= 1.0)
        return np.where(inside, self._density(s), 0.0) / self.duration

    def phase_acceleration(self, t: ArrayLike) -> np.ndarray:
        """Second time derivative of the phase, ``beta_pdf'(s) / D^2``.

        Args:
            t: Times, shape (n_steps,), in [s].

        Returns:
            d2phase/dt2, shape (n_steps,), in [1/s^2]; zero outside the movement.
        """
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        s = (t_arr - self.delta1) / self.duration
        inside = (s >= 0.0) & (s <= 1.0)
        sc = np.clip(s, _EDGE, 1.0 - _EDGE)
        slope = self._density(sc) * ((self.a - 1.0) / sc - (self.b - 1.0) / (1.0 - sc))
        return np.where(inside, slope, 0.0) / self.duration**2

    def phase_jerk(self, t: ArrayLike) -> np.ndarray:
        """Third time derivative of the phase, the beta density's second derivative over D^3.

        With ``f`` the beta density, ``f' = f g`` and ``f'' = f (g^2 + g')`` where
        ``g = (a - 1) / s - (b - 1) / (1 - s)``; near an end it is evaluated a hair inside.

        Args:
            t: Times, shape (n_steps,), in [s].

        Returns:
            d3phase/dt3, shape (n_steps,), in [1/s^3]; zero outside the movement.
        """
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        s = (t_arr - self.delta1) / self.duration
        inside = (s >= 0.0) & (s <= 1.0)
        sc = np.clip(s, _EDGE, 1.0 - _EDGE)
        g = (self.a - 1.0) / sc - (self.b - 1.0) / (1.0 - sc)
        dg = -(self.a - 1.0) / sc**2 - (self.b - 1.0) / (1.0 - sc) ** 2
        curvature = self._density(sc) * (g**2 + dg)
        return np.where(inside, curvature, 0.0) / self.duration**3

    def time_of_phase(self, phase: ArrayLike) -> np.ndarray:
        """Inverse of :meth:`phase` on the movement: ``t = delta1 + D * I^-1_{a,b}(phase)``.

        Args:
            phase: Phases, shape (n_phase,), in [0, 1].

        Returns:
            Times, shape (n_phase,), in [s], within [delta1, t_end].

        Raises:
            InvalidParameterError: A phase outside [0, 1].
        """
        p = np.atleast_1d(np.asarray(phase, dtype=float))
        if not np.all((p >= 0.0) & (p <= 1.0)):
            bad = p[~((p >= 0.0) & (p <= 1.0))][0]
            raise InvalidParameterError(f"expected phases in [0, 1], got {bad}")
        return self.delta1 + self.duration * np.asarray(special.betaincinv(self.a, self.b, p))

    def with_shifts(self, delta1: float, delta2: float) -> BetaPhase:
        """The same shape and reference with other shifts (a new profile)."""
        return BetaPhase(self.a, self.b, delta1, delta2, self.t_ref)

    def to_array(self) -> np.ndarray:
        """Parameters as ``[a, b, delta1, delta2, t_ref]``, shape (5,)."""
        return np.array([self.a, self.b, self.delta1, self.delta2, self.t_ref])

    @classmethod
    def from_array(cls, params: ArrayLike) -> BetaPhase:
        """Inverse of :meth:`to_array`."""
        a, b, d1, d2, t_ref = np.asarray(params, dtype=float).reshape(5)
        return cls(float(a), float(b), float(d1), float(d2), float(t_ref))

    def _density(self, s: np.ndarray) -> np.ndarray:
        return beta_pdf(self.a, self.b, np.clip(s, _EDGE, 1.0 - _EDGE))


def LinearPhase(t_start: float, t_end: float, t_ref: float | None = None) -> BetaPhase:  # noqa: N802
    """The linear profile from ``t_start`` to ``t_end`` (``a = b = 1``).

    This is the classic ProMP normalisation: each demonstration's time divided by its own
    duration.

    Args:
        t_start: Time at which the phase is 0, in [s].
        t_end: Time at which the phase is 1, in [s] (> t_start).
        t_ref: Reference duration to express the shifts against, in [s]; defaults to
            ``t_end - t_start`` (both shifts then zero when ``t_start`` is 0).

    Returns:
        A :class:`BetaPhase` with ``a = b = 1``.
    """
    ref = float(t_end - t_start) if t_ref is None else float(t_ref)
    return BetaPhase(1.0, 1.0, float(t_start), float(t_end) - ref, ref)


def profile_phases(profiles: Sequence[BetaPhase], t: ArrayLike) -> np.ndarray:
    """Every profile's :meth:`BetaPhase.phase`, all at once (the same arithmetic).

    One call per shape (a set's profiles share one), so each row is computed as its profile
    computes it.

    Args:
        profiles: k phase profiles (of any shapes).
        t: Times, shape (n_steps,) shared by all, or (k, n_steps) one row each, in [s].

    Returns:
        Phases, shape (k, n_steps), in [0, 1].
    """
    a, b, delta1, duration = (
        np.array([getattr(p, name) for p in profiles]) for name in ("a", "b", "delta1", "duration")
    )
    s = np.clip((np.asarray(t, dtype=float) - delta1[:, None]) / duration[:, None], 0.0, 1.0)
    shapes, which = np.unique(np.stack([a, b], axis=1), axis=0, return_inverse=True)
    out = np.empty(s.shape)
    for k, (a_k, b_k) in enumerate(shapes):
        rows = which.ravel() == k
        out[rows] = beta_cdf(a_k, b_k, s[rows])
    return out
