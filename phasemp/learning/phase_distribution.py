"""p(phase | t): the distribution of phase over time learned from aligned demonstrations.

Used by movement and phase recognition (paper Eq. 9 and 10; docs/design.md, "p(phase | t)").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import InvalidParameterError
from phasemp.learning.phase import BetaPhase, profile_phases

__all__ = ["PhaseDistribution", "PhaseQuadrature"]

# In a sum of exp(x - max x), terms below exp(-700) ~ 1e-304 vanish beside the largest, exp(0) =
# 1: raising them to it leaves the sum's bits as they are, and spares exp its slow path (an
# argument below about -708, whose result is subnormal or zero, costs 10 to 100 times more).
_EXP_FLOOR = -700.0


class PhaseDistribution:
    """A Gaussian over phase whose mean and standard deviation are functions of time.

    Estimated on a time grid from a set of phase profiles: at each grid time the mean and the
    standard deviation of the profiles' phases, with a floor on the deviation. Before the grid the
    values of its first point hold, after it those of its last point (every profile has then
    saturated at 1), so the distribution is defined for any time.

    Args:
        t_grid: Grid times, shape (n_grid,), in [s], strictly increasing.
        mean: Mean phase at the grid times, shape (n_grid,).
        std: Standard deviation of the phase at the grid times, shape (n_grid,) (> 0).
    """

    def __init__(self, t_grid: ArrayLike, mean: ArrayLike, std: ArrayLike) -> None:
        self.t_grid = np.array(t_grid, dtype=float)
        self.mean_grid = np.array(mean, dtype=float)
        self.std_grid = np.array(std, dtype=float)
        n = self.t_grid.shape
        if self.t_grid.ndim != 1 or self.mean_grid.shape != n or self.std_grid.shape != n:
            raise InvalidParameterError(
                f"expected t_grid, mean and std of one shape (n_grid,), got {self.t_grid.shape}, "
                f"{self.mean_grid.shape} and {self.std_grid.shape}"
            )
        if np.any(np.diff(self.t_grid) <= 0) or np.any(self.std_grid <= 0):
            raise InvalidParameterError("expected increasing grid times and positive deviations")

    @classmethod
    def from_profiles(
        cls,
        profiles: Sequence[BetaPhase],
        *,
        t_max: float | None = None,
        n_grid: int = 200,
        min_std: float = 0.02,
    ) -> PhaseDistribution:
        """Estimate the distribution from phase profiles.

        Args:
            profiles: The demonstrations' phase profiles.
            t_max: End of the time grid, in [s]; defaults to 1.25 times the latest end.
            n_grid: Number of grid times.
            min_std: Floor on the standard deviation, in units of phase (> 0).

        Returns:
            The distribution.
        """
        if len(profiles) == 0:
            raise InvalidParameterError("expected at least one phase profile, got none")
        if not min_std > 0:
            raise InvalidParameterError(f"expected min_std > 0, got {min_std!r}")
        latest = max(p.t_end for p in profiles)
        t_hi = 1.25 * latest if t_max is None else float(t_max)
        t_lo = min(0.0, min(p.delta1 for p in profiles))
        t_grid = np.linspace(t_lo, t_hi, n_grid)
        phases = profile_phases(profiles, t_grid)  # (n_profiles, n_grid)
        std = phases.std(axis=0, ddof=1) if len(profiles) > 1 else np.zeros(n_grid)
        return cls(t_grid, phases.mean(axis=0), np.maximum(std, min_std))

    def mean(self, t: ArrayLike) -> np.ndarray:
        """Mean phase at times ``t`` (shape (n_steps,), in [s]); returns shape (n_steps,)."""
        return np.interp(np.atleast_1d(np.asarray(t, dtype=float)), self.t_grid, self.mean_grid)

    def std(self, t: ArrayLike) -> np.ndarray:
        """Phase deviation at times ``t`` (shape (n_steps,), in [s]); returns shape (n_steps,)."""
        return np.interp(np.atleast_1d(np.asarray(t, dtype=float)), self.t_grid, self.std_grid)

    def weights(self, t: ArrayLike, phase_grid: ArrayLike) -> np.ndarray:
        """Quadrature weights of p(phase | t) on a bounded phase grid.

        The Gaussian density is integrated over the cells of the grid (trapezoid rule) and
        renormalised, so each row sums to 1 however much of the Gaussian lies outside [0, 1].

        Args:
            t: Times, shape (n_steps,), in [s].
            phase_grid: Increasing phases, shape (n_phase,), in [0, 1].

        Returns:
            Weights, shape (n_steps, n_phase); rows sum to 1.
        """
        log_w, log_norm = PhaseQuadrature(phase_grid).log_weights(self.mean(t), self.std(t))
        return np.asarray(np.exp(log_w - log_norm[:, None]))

    def to_arrays(self) -> dict[str, np.ndarray]:
        """The arrays that define the distribution, for saving."""
        return {"t_grid": self.t_grid, "mean": self.mean_grid, "std": self.std_grid}


class PhaseQuadrature:
    """Trapezoid-rule weights of Gaussians over phase on a bounded, increasing phase grid.

    The one implementation of "a Gaussian over phase, integrated over the grid's cells and
    renormalised" (paper Eq. 9-10 integrate p(phase | t) this way): the grid's cells are computed
    once, and :meth:`log_weights` works in log space for any batch of means and deviations, so no
    weight underflows to zero.

    Args:
        phase_grid: Increasing phases, shape (n_phase,), n_phase >= 2, in [0, 1].

    Attributes:
        phase_grid: shape (n_phase,).
        powers: The rows 1, phase and phase^2 of the grid, shape (3, n_phase): sums over the
            grid of a weight and its first two moments are one product with them.
    """

    def __init__(self, phase_grid: ArrayLike) -> None:
        grid = np.asarray(phase_grid, dtype=float)
        if grid.ndim != 1 or grid.size < 2 or np.any(np.diff(grid) <= 0):
            raise InvalidParameterError(
                f"expected an increasing phase grid of shape (n_phase,), n_phase >= 2, "
                f"got shape {grid.shape}"
            )
        cell = np.gradient(grid)  # trapezoid weights up to the end halves
        cell[0], cell[-1] = 0.5 * (grid[1] - grid[0]), 0.5 * (grid[-1] - grid[-2])
        self.phase_grid = grid
        self._log_cell = np.log(cell)
        self.powers = np.stack([np.ones_like(grid), grid, grid * grid])

    def log_weights(self, mean: np.ndarray, std: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Unnormalised log-weights of ``N(mean, std^2)`` on the grid, and their log-sum.

        Args:
            mean: Means, any shape (e.g. (n_steps,) or (n_steps, n_classes)), in units of
                phase.
            std: Standard deviations (> 0), the shape of ``mean``.

        Returns:
            The log-weights, shape (*mean.shape, n_phase) (grid last, so that every reduction
            runs along contiguous memory), and their log-sum over the grid, shape
            ``mean.shape``.
        """
        m = np.asarray(mean, dtype=float)
        c = 0.5 / np.square(np.asarray(std, dtype=float))
        # -c (g - m)^2 as a quadratic in the grid's phase g, all batch rows in one matrix
        # product, where the broadcast difference (grid - mean) ran along short rows: 8 samples
        # of 30 classes took 0.77 of the time (one row: the same; medians of 3000 alternated
        # runs). The expansion rounds to about 1e-16 (1 + m^2) c in absolute terms: 7e-13 nats
        # measured at the deviation floor of 0.02 that p(phase | t) keeps by default.
        coef = np.empty((*m.shape, 3))  # filled in place (np.stack: 2 us more of 24, one row)
        neg = np.negative(c, out=coef[..., 2])
        np.multiply(neg * m, m, out=coef[..., 0])
        np.multiply(2.0 * c, m, out=coef[..., 1])
        lp = (coef.reshape(-1, 3) @ self.powers).reshape(*m.shape, len(self.phase_grid))
        lp += self._log_cell
        top = np.maximum.reduce(lp, axis=-1, keepdims=True)
        terms = np.subtract(lp, top)
        np.maximum(terms, _EXP_FLOOR, out=terms)
        log_norm = np.log(np.add.reduce(np.exp(terms, out=terms), axis=-1)) + top[..., 0]
        return lp, log_norm
