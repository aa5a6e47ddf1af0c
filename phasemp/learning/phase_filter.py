"""A forward filter (hidden Markov model) of the phase: recognition method "filter".

The paper's recognisers treat samples as independent given the time (Eq. 9-10): the phase
estimate of one sample knows nothing of the previous one and may run backwards. Here the phase of
each class is a hidden Markov chain learned from the class's training phase profiles
``phase_i(t) = I_{a,b}((t - delta1_i) / D_i)`` (DESIGN.md point 2):

- The chain lives on a grid of normalised time ``s`` in [0, 1] (``phase = I_{a,b}(s)``), where
  every training movement advances at a constant rate ``1 / D_i``: over a step ``dt`` the chain
  moves from ``s`` to ``s + dt / D_i`` for a training profile drawn at random, spread onto the
  two neighbouring grid points by linear interpolation. On the phase grid itself the same
  dynamics would be poorly resolved where the phase barely moves (a = b = 2 starts at zero
  velocity); in ``s`` every increment is about one grid cell. Increments are nonnegative: the
  phase never runs backwards; ``s = 1`` is absorbing.
- One more state, "waiting", holds the time before the onset (the reaction time of the reaching
  set): it is left with the hazard of the training onsets ``delta1_i`` (a Gaussian kernel density
  with Silverman's bandwidth), landing at ``s = dt / (2 D_i)``. Training profiles of another
  shape than the class's (kept classic by the alignment) enter as the profile of the class's
  shape that passes phases 0.1 and 0.9 at the same times.
- The first sample's prior is the training profiles at its time (a departure from "p(phase |
  t_0)": the same profiles, but split into waiting and moving), and each update multiplies by
  the sample's density ``N(y; Psi(I(s_j)) mean_w, ... + cov_y)`` (waiting: that of phase 0).

The per-class normaliser of each update is the sample's log-likelihood given the past samples,
which replaces the paper's independence assumption. Posteriors are reported on the library's
phase grid (each state's mass split between the grid neighbours of its phase).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy import special

from phasemp.learning.observation_model import ObservationModel
from phasemp.learning.promp import ProMP

__all__ = ["PhaseFilter"]

_TINY = 1e-300  # probability of a state the chain cannot reach
_LOW, _HIGH = 0.1, 0.9  # phases at which profiles of another shape are matched


def _spread(values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Unit masses at ``values`` (any shape) split onto an increasing grid: (*shape, n_grid)."""
    n = len(grid)
    lo = np.clip(np.searchsorted(grid, values, side="right") - 1, 0, n - 2)
    frac = np.clip((values - grid[lo]) / (grid[lo + 1] - grid[lo]), 0.0, 1.0)
    out = np.zeros((*np.shape(values), n))
    np.put_along_axis(out, lo[..., None], (1.0 - frac)[..., None], axis=-1)
    np.put_along_axis(out, lo[..., None] + 1, frac[..., None], axis=-1)
    return out


class PhaseFilter:
    """Per-class hidden Markov models of the phase (see the module docstring).

    Args:
        models: Fitted ProMPs, one per class.
        phase_grid: The library's phase grid, shape (n_phase,), in [0, 1]: posteriors are
            reported on it.
        n_states: Number of grid points of the normalised time s (>= 2).
        resolution: Time steps are rounded to a multiple of this, in [s], so a stream with
            jittered sampling times reuses a few transition matrices.

    Attributes:
        s_grid: Normalised-time grid, shape (n_states,).
        class_phases: Phase of each state per class, ``I_{a,b}(s_grid)``, (n_classes, n_states).
        emission: Densities on those phases.
    """

    def __init__(
        self,
        models: Sequence[ProMP],
        phase_grid: np.ndarray,
        n_states: int = 101,
        resolution: float = 1e-4,
    ) -> None:
        self.s_grid = np.linspace(0.0, 1.0, int(n_states))
        self.resolution = float(resolution)
        shapes = np.array([m.shape_ for m in models], dtype=float)  # (K, 2)
        self.class_phases = special.betainc(shapes[:, :1], shapes[:, 1:], self.s_grid)
        self.emission = ObservationModel(models, phase_grid, class_grids=self.class_phases)
        pairs = [_onsets_and_rates(m) for m in models]
        self._onsets = [onsets for onsets, _ in pairs]
        self._rates = [rates for _, rates in pairs]
        self._bandwidth = [
            max(1.06 * float(np.std(o)) * len(o) ** -0.2, 0.01) for o in self._onsets
        ]
        # Onsets padded to one array (K, P) for the survival function; padding has weight 0.
        width = max(len(o) for o in self._onsets)
        self._onset_table = np.stack([np.pad(o, (0, width - len(o))) for o in self._onsets])
        self._log_weight = np.stack(
            [np.where(np.arange(width) < len(o), -np.log(len(o)), -np.inf) for o in self._onsets]
        )
        self._scale = 1.0 / np.array(self._bandwidth)[:, None]
        self._survival: dict[float, np.ndarray] = {}  # by time: streams repeat their times
        # Mass of each state on the library's phase grid; the waiting state is at phase 0.
        phases = np.concatenate([np.zeros((len(models), 1)), self.class_phases], axis=1)
        grid = np.asarray(phase_grid, dtype=float)
        self._n_phase = len(grid)
        self._grid_lo = np.clip(np.searchsorted(grid, phases, side="right") - 1, 0, len(grid) - 2)
        lo_phase, hi_phase = grid[self._grid_lo], grid[self._grid_lo + 1]
        self._grid_frac = np.clip((phases - lo_phase) / (hi_phase - lo_phase), 0.0, 1.0)
        self._moves: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._priors: dict[float, np.ndarray] = {}

    @property
    def n_classes(self) -> int:
        """Number of classes."""
        return len(self._onsets)

    def _log_survival(self, t: float) -> np.ndarray:
        """Log-probability that the onset is after t, per class, shape (n_classes,)."""
        out = self._survival.get(t)
        if out is None:
            x = special.log_ndtr((self._onset_table - t) * self._scale) + self._log_weight
            top = x.max(axis=1)
            out = np.log(np.exp(x - top[:, None]).sum(axis=1)) + top
            if len(self._survival) > 100_000:
                self._survival.clear()
            self._survival[t] = out
        return out

    def moves(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Transitions of the moving states and the landing of a start, for a step ``dt``.

        Args:
            dt: Time step, in [s] (> 0).

        Returns:
            ``T`` of shape (n_classes, n_states, n_states), ``T[k, j, l] = p(s_l | s_j)``, rows
            summing to 1 and zero below the diagonal; and the landing distribution of a movement
            that starts during the step, shape (n_classes, n_states).
        """
        return self._moves_and_band(dt)[:2]

    def _moves_and_band(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`moves` and the band of T: ``band[k, j, b] = T[k, j, j + b]``, (K, S, B)."""
        key = max(int(round(dt / self.resolution)), 0)
        if key not in self._moves:
            step = key * self.resolution
            s = self.s_grid
            trans = np.stack([_spread(s[:, None] + step * r, s).mean(axis=1) for r in self._rates])
            land = np.stack([_spread(0.5 * step * r, s).mean(axis=0) for r in self._rates])
            n = len(s)
            offsets = np.arange(n)[None, :] - np.arange(n)[:, None]  # l - j
            width = int(offsets[np.any(trans > 0, axis=0)].max()) + 1
            band = np.zeros((len(trans), n, width))
            for b in range(width):
                band[:, : n - b, b] = np.diagonal(trans, offset=b, axis1=1, axis2=2)
            self._moves[key] = (trans, land, band)
        return self._moves[key]

    def log_prior(self, t: float) -> np.ndarray:
        """Log-probability of each state at a first sample's time ``t`` in [s], (n_classes, S)."""
        if t not in self._priors:
            if len(self._priors) > 64:
                self._priors.clear()
            self._priors[t] = self._log_prior(t)
        return self._priors[t]

    def _log_prior(self, t: float) -> np.ndarray:
        out = np.empty((self.n_classes, len(self.s_grid) + 1))
        for k, (o, r, bw) in enumerate(
            zip(self._onsets, self._rates, self._bandwidth, strict=True)
        ):
            waiting = special.ndtr((o - t) / bw)  # per profile
            moving = _spread(np.clip((t - o) * r, 0.0, 1.0), self.s_grid)  # (n_p, n_s)
            out[k, 0] = waiting.mean()
            out[k, 1:] = ((1.0 - waiting)[:, None] * moving).mean(axis=0)
        return np.log(np.maximum(out, _TINY))

    def log_density(self, y: np.ndarray, any_missing: bool) -> np.ndarray:
        """Log-density of each sample in each state, shape (n_steps, n_classes, S)."""
        ld = self.emission.log_density_grid(y, any_missing).transpose(1, 2, 0)
        return np.concatenate([ld[:, :, :1], ld], axis=2)

    def step(
        self,
        log_alpha: np.ndarray | None,
        t_prev: float | None,
        t: float,
        log_density: np.ndarray,
        missing: bool,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One prediction and update of the per-class filters.

        Args:
            log_alpha: Previous log-posterior over the states, shape (n_classes, S) (rows
                log-sum to 0), or ``None`` at the first sample.
            t_prev: Time of the previous sample, in [s] (``None`` at the first).
            t: Time of this sample, in [s].
            log_density: The sample's log-density per class and state, (n_classes, S).
            missing: Nothing of the sample was observed: its log-likelihood is exactly 0.

        Returns:
            The new log-posterior, shape (n_classes, S), and the sample's log-likelihood given
            the previous samples per class, shape (n_classes,).
        """
        if log_alpha is None or t_prev is None:
            log_pred = self.log_prior(t)
        else:
            _, land, band = self._moves_and_band(t - t_prev)
            before = self._log_survival(t_prev)
            hazard = -np.expm1(self._log_survival(t) - before)
            hazard = np.clip(hazard, 0.0, 1.0)[:, None]
            top = log_alpha.max(axis=1, keepdims=True)
            a = np.exp(log_alpha - top)
            pred = np.empty_like(a)
            pred[:, :1] = a[:, :1] * (1.0 - hazard)
            # The banded product a[:, 1:] @ T, elementwise (no BLAS: threaded BLAS crawls on a
            # loaded machine, and elementwise sums give the same bits for any batch size).
            moving = a[:, 1:]
            moved = moving * band[:, :, 0]
            for b in range(1, band.shape[2]):
                moved[:, b:] += moving[:, :-b] * band[:, :-b, b]
            pred[:, 1:] = moved + a[:, :1] * hazard * land
            log_pred = np.log(np.maximum(pred, _TINY)) + top
        joint = log_pred + log_density
        top = joint.max(axis=1, keepdims=True)
        increment = np.log(np.exp(joint - top).sum(axis=1)) + top[:, 0]
        posterior = joint - increment[:, None]
        if missing:
            increment = np.zeros_like(increment)
        return posterior, increment

    def on_phase_grid(self, log_alpha: np.ndarray) -> np.ndarray:
        """Posteriors over the states as posteriors over the library's phase grid.

        Args:
            log_alpha: Log-posteriors over the states, shape (n_steps, n_classes, S).

        Returns:
            Posteriors on the phase grid, shape (n_phase, n_steps, n_classes).
        """
        alpha = np.exp(log_alpha)  # (n, K, S)
        n, k, _ = alpha.shape
        j = self._n_phase
        base = (np.arange(n * k) * j).reshape(n, k, 1)
        index = np.concatenate([base + self._grid_lo, base + self._grid_lo + 1], axis=2)
        weight = np.concatenate([alpha * (1.0 - self._grid_frac), alpha * self._grid_frac], 2)
        out = np.bincount(index.ravel(), weight.ravel(), minlength=n * k * j)
        return np.asarray(out.reshape(n, k, j).transpose(2, 0, 1))


def _onsets_and_rates(model: ProMP) -> tuple[np.ndarray, np.ndarray]:
    """Onset (in [s]) and rate ``1 / D`` (in [1/s]) of every training profile, (n_profiles,).

    A profile of another shape than the model's (a demonstration the alignment kept classic)
    is replaced by the profile of the model's shape that reaches phases 0.1 and 0.9 at the same
    times.
    """
    a, b = model.shape_
    s_lo, s_hi = special.betaincinv(a, b, [_LOW, _HIGH])
    onsets, rates = [], []
    for p in model.profiles_:
        if (p.a, p.b) == (a, b):
            onsets.append(p.delta1)
            rates.append(1.0 / p.duration)
        else:
            t_lo, t_hi = p.time_of_phase([_LOW, _HIGH])
            duration = (t_hi - t_lo) / (s_hi - s_lo)
            onsets.append(t_lo - s_lo * duration)
            rates.append(1.0 / duration)
    return np.array(onsets), np.array(rates)
