"""A filter over each movement's timing: recognition method "filter".

The paper's recognisers treat samples as independent given the time (Eq. 9-10), so the phase
that explains one sample knows nothing of the previous one's. Here each class's timing is a
latent variable learned from its training phase profiles ``phase_i(t) = I_{a,b}((t - delta1_i)
/ D_i)`` (docs/design.md, "Phase profile", "Phase recognition"): a hypothesis is an onset ``o``
and a rate ``r = 1 / D``, and under it the phase at time t is ``I_{a,b}(clip((t - o) r, 0,
1))``, exactly, with no grid in time. A class's phase therefore advances only at the rates its
demonstrations showed (a wrong class cannot hold its phase for a while and then catch up), and
the posterior over hypotheses is exact Bayes with no numerical diffusion: each hypothesis's
log-weight is its log prior plus the sum of its samples' log-densities.

- The prior: onset and log-rate independent, each the Student-t predictive of a normal sample
  of the training values (``n - 1`` degrees of freedom, scale ``std * sqrt(1 + 1/n)``, with a
  floor), so a handful of demonstrations gives a broad, heavy-tailed prior and many a narrow
  one. Rates sit on ``n_rates`` nodes over +-4 scales; onsets on a lattice of step
  ``onset_step`` in time (by default ``onset_resolution`` of the shortest training duration),
  unbounded towards the future.
- A hypothesis whose onset has not come is at phase 0, one whose movement is over at phase 1;
  each of these two groups shares one density from then on and is kept as a single state
  ("waiting", "done"), so a stream may rest for any time before the movement.
- Densities are the robust ones of
  :class:`~phasemp.recognition.observation_model.ObservationModel` on a grid of
  ``n_states`` normalised times ``s`` (``phase = I_{a,b}(s)``), between whose points the
  Gaussians are interpolated (second-order accurate).
- Adaptive restriction with a bound: every ``prune_every`` samples, hypotheses below
  ``exp(-prune)`` of the most likely one of their class and rate node are dropped, and so are
  the rate nodes whose best is ``out_of_race`` nats below the class's most likely state; what one
  pruning drops is less than ``n_hypotheses exp(-min(prune, out_of_race))`` of the class's mass,
  and the kept hypotheses are renormalised to the class's mass (so a class's
  log-likelihood never jumps at a pruning, and each sample's increment stays a weighted mean of
  its densities). Per rate node, because under a skewed speed profile the rate that explains a
  movement's first half best is not the one that explains all of it (the log-likelihood ratio of
  two rates swings by hundreds of nats within a movement); ``prune`` defaults to ``prune_every``
  times the most one sample can move two states' log-odds, which the samples between two
  prunings cannot overcome. A class that has fallen ``out_of_race`` nats behind the best (its
  reported posterior is then at its floor, see ``max_log_odds``) keeps only its ``beam`` most
  likely hypotheses: a far class's samples all sit at the outlier floor, where its hypotheses
  tie and would otherwise never be pruned. Its new onsets come at its most likely rate only.

The prior is :class:`~phasemp.recognition.timing_prior.TimingPrior`'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import special

from phasemp.learning.promp import ProMP
from phasemp.recognition.filter_state import FilterState, segment_logsumexp, segment_starts
from phasemp.recognition.observation_model import ObservationModel
from phasemp.recognition.phase_grid import neighbours
from phasemp.recognition.timing_prior import TimingPrior

__all__ = ["FilterOutput", "PhaseFilter"]


@dataclass(frozen=True)
class FilterOutput:
    """What :meth:`PhaseFilter.run` returns for a run of samples.

    ``increment`` (n, K): each sample's log-likelihood given the previous ones; ``moments`` (n,
    K, 2): the posterior mean and second moment of the phase; ``grid_posterior`` (n, K,
    n_phase) on the library's grid, or None when not asked for.
    """

    state: FilterState
    increment: np.ndarray
    moments: np.ndarray
    grid_posterior: np.ndarray | None


class PhaseFilter:
    """Per-class filters over onset and rate (see the module docstring).

    Args:
        models: Fitted ProMPs, one per class.
        outlier_probability: As for the observation model.
        outlier_box: As for the observation model, shape (2, n_dims).
        n_states: Number of grid points of the normalised time s (>= 2).
        n_rates: Number of rate nodes per class (>= 1).
        onset_step: Step of the onset lattice, in [s] (> 0); None: ``onset_resolution`` times
            the shortest training duration of the library.
        onset_resolution: Step of the onset lattice as a fraction of the shortest training
            duration (in normalised time: the resolution of s for the fastest movement).
        prune: Hypotheses below ``exp(-prune)`` of the most likely of their class and rate
            node are dropped (> 0); None: ``prune_every`` times the most one sample can move
            the log-odds of two states (``emission.max_sample_log_odds``).
        prune_every: Pruning happens when the number of samples seen is a multiple of this.
        out_of_race: A class whose log-likelihood is this many nats below the best class's
            (whose reported posterior is then at its floor) keeps only its ``beam`` most likely
            hypotheses.
        beam: See ``out_of_race``.
        onset_scale_floor: Least scale of the onset prior, in [s].
        log_rate_scale_floor: Least scale of the log-rate prior.

    Attributes:
        s_grid: Normalised-time grid, shape (n_states,).
        class_phases: Phase of each grid point per class, ``I_{a,b}(s_grid)``, (K, n_states).
        emission: Densities on those phases.
        timing: The prior over onsets and rates.
    """

    def __init__(
        self,
        models: Sequence[ProMP],
        *,
        outlier_probability: float,
        outlier_box: np.ndarray,
        n_states: int = 101,
        n_rates: int = 15,
        onset_step: float | None = None,
        onset_resolution: float = 0.04,
        prune: float | None = None,
        prune_every: int = 8,
        out_of_race: float = 600.0,
        beam: int = 16,
        onset_scale_floor: float = 0.05,
        log_rate_scale_floor: float = 0.05,
    ) -> None:
        self.s_grid = np.linspace(0.0, 1.0, int(n_states))
        shapes = np.array([m.shape_ for m in models], dtype=float)  # (K, 2)
        self.class_phases = special.betainc(shapes[:, :1], shapes[:, 1:], self.s_grid)
        # Per cell k (n_states - 1) + j of s: the phase at its lower point and the step to the
        # upper one, (2, K (n_states - 1)), gathered with the densities' cell and fraction.
        self._phase_cells = np.stack(
            [self.class_phases[:, :-1].reshape(-1), np.diff(self.class_phases, axis=1).reshape(-1)]
        )
        self.emission = ObservationModel(
            models, self.class_phases, outlier_probability, outlier_box
        )
        self.prune_every = int(prune_every)
        self.prune = (
            self.prune_every * self.emission.max_sample_log_odds if prune is None else float(prune)
        )
        self.out_of_race, self.beam = float(out_of_race), int(beam)
        self.timing = TimingPrior.from_models(
            models,
            n_rates,
            onset_step,
            onset_resolution,
            onset_scale_floor,
            log_rate_scale_floor,
        )
        self.onset_step = self.timing.onset_step

    @property
    def rates(self) -> np.ndarray:
        """Rate nodes, shape (n_classes, n_rates), in [1/s]."""
        return self.timing.rates

    @property
    def log_rate_prior(self) -> np.ndarray:
        """Log prior probability of each rate node, shape (n_classes, n_rates)."""
        return self.timing.log_rate_prior

    @property
    def n_classes(self) -> int:
        """Number of classes."""
        return len(self.rates)

    def initial_state(self) -> FilterState:
        """The state before any sample: every hypothesis waiting."""
        k = self.n_classes
        klass = np.repeat(np.arange(k), 2)
        log_w = np.zeros(2 * k)
        log_w[0::2] = self.timing.log_tail[:, 0]  # all onsets to come
        log_w[1::2] = -np.inf
        zero, no_node = np.zeros(2 * k), np.full(2 * k, -1)
        return FilterState(
            klass, zero, zero, no_node, log_w, np.zeros(k), self.timing.lattice_lo, 0
        )

    def run(
        self,
        state: FilterState,
        t: np.ndarray,
        y: np.ndarray,
        any_missing: bool,
        grid: np.ndarray | None = None,
    ) -> FilterOutput:
        """Take in a run of samples, in chunks that end where pruning is due.

        Args:
            state: The state before the samples.
            t: Times, shape (n,), in [s] since t0, after the state's.
            y: Samples, shape (n, n_dims); NaN entries missing.
            any_missing: Whether y may hold NaN.
            grid: The library's phase grid, shape (n_phase,), to report the per-class phase
                posteriors on; None skips them.

        Returns:
            The new state, the increments, the phase moments and the grid posteriors.
        """
        parts = []
        start = 0
        while start < len(t):
            room = 1 if state.n_seen == 0 else self.prune_every - state.n_seen % self.prune_every
            stop = min(start + room, len(t))
            state, *out = self._chunk(state, t[start:stop], y[start:stop], any_missing, grid)
            parts.append(out)
            start = stop
        inc, mom, post = (
            np.concatenate(p) if p[0] is not None else None for p in zip(*parts, strict=True)
        )
        assert inc is not None and mom is not None
        return FilterOutput(state, inc, mom, post)

    def _chunk(
        self,
        state: FilterState,
        t: np.ndarray,
        y: np.ndarray,
        any_missing: bool,
        grid: np.ndarray | None,
    ) -> tuple[FilterState, np.ndarray, np.ndarray, np.ndarray | None]:
        """Samples up to the next pruning: activation, densities, sums, moments, pruning."""
        state = self._activate(state, float(t[0]), float(t[-1]))
        starts = state.starts
        cell, frac = self._cells(state, t)
        dens = self.emission.log_density_cells(y, cell, frac, any_missing)
        lw = np.cumsum(dens, axis=0) if len(t) > 1 else dens
        lw += state.log_w
        top = np.maximum.reduceat(lw, starts, axis=1)  # (n, K)
        w = np.exp(lw - top[:, state.klass])
        total = np.add.reduceat(w, starts, axis=1)
        log_total = np.log(total) + top
        inc = log_total.copy()
        inc[0] -= state.log_total
        inc[1:] -= log_total[:-1]
        w /= total[:, state.klass]
        phase = self._phase(cell, frac)
        wp = w * phase
        moments = np.stack(
            [np.add.reduceat(wp, starts, axis=1), np.add.reduceat(wp * phase, starts, axis=1)],
            axis=2,
        )
        post = None if grid is None else self._on_grid(phase, w, state.klass, grid)
        new = replace(state, log_w=lw[-1], log_total=log_total[-1], n_seen=state.n_seen + len(t))
        if new.n_seen % self.prune_every == 0 or new.n_seen == 1:
            new = self._pruned(new, float(t[-1]))
        return new, inc, moments, post

    def _activate(self, state: FilterState, t_first: float, t_last: float) -> FilterState:
        """Hypotheses of the onsets up to ``t_last`` added (those over by ``t_first`` to done)."""
        nxt = state.next_onset
        last = min(
            int(np.floor(t_last / self.onset_step)),
            self.timing.lattice_lo + self.timing.n_lattice - 1,
        )
        if last < nxt:
            return state
        k, m = self.n_classes, self.rates.shape[1]
        idx = np.arange(nxt, last + 1) - self.timing.lattice_lo
        o = (idx + self.timing.lattice_lo) * self.onset_step  # (A,)
        starts = state.starts
        log_wait = (
            state.log_w[starts] - self.timing.log_tail[:, nxt - self.timing.lattice_lo]
        )  # (K,)
        log_w = self.timing.log_mass[:, idx, None] + self.log_rate_prior[:, None, :]
        log_w = log_w + log_wait[:, None, None]  # (K, A, M)
        # A class out of the race takes its new onsets at its most likely rate only (its
        # beam renormalises the mass at the next pruning).
        out = state.log_total < state.log_total.max() - self.out_of_race
        if np.any(out):
            central = np.arange(m) != m // 2
            log_w = np.where(out[:, None, None] & central[None, None, :], -np.inf, log_w)
        over = (t_first - o)[None, :, None] * self.rates[:, None, :] >= 1.0
        log_done = state.log_w.copy()
        tail = self.timing.log_tail[:, last + 1 - self.timing.lattice_lo]
        log_done[starts] = tail + log_wait
        done = np.where(over, log_w, -np.inf).reshape(k, -1)
        log_done[starts + 1] = np.logaddexp(log_done[starts + 1], _logsumexp_rows(done))
        keep = ~over.reshape(-1) & np.isfinite(log_w.reshape(-1))
        new_w = log_w.reshape(-1)[keep]
        new_k = np.repeat(np.arange(k), len(o) * m)[keep]
        new_o = np.tile(np.repeat(o, m), k)[keep]
        new_r = np.tile(self.rates, (1, len(o))).reshape(-1)[keep]
        new_n = np.tile(np.arange(m), k * len(o))[keep]
        at = np.searchsorted(state.klass, new_k, side="right")  # after each class's entries
        n_old = len(state.klass)
        order = np.insert(np.arange(n_old), at, np.arange(n_old, n_old + len(new_k)))
        return FilterState(  # one insertion of indices, not one per array
            np.concatenate([state.klass, new_k])[order],
            np.concatenate([state.onset, new_o])[order],
            np.concatenate([state.rate, new_r])[order],
            np.concatenate([state.node, new_n])[order],
            np.concatenate([log_done, new_w])[order],
            state.log_total,
            last + 1,
            state.n_seen,
        )

    def _pruned(self, state: FilterState, t: float) -> FilterState:
        """Finished hypotheses merged into done, unlikely ones dropped (the lumps stay)."""
        starts = state.starts
        lump = np.zeros(len(state.klass), dtype=bool)
        lump[starts], lump[starts + 1] = True, True
        over = ~lump & ((t - state.onset) * state.rate >= 1.0)
        log_w = state.log_w.copy()
        k = self.n_classes
        finished = np.full(k, -np.inf)
        if np.any(over):
            finished = segment_logsumexp(np.where(over, log_w, -np.inf), starts)
            log_w[starts + 1] = np.logaddexp(log_w[starts + 1], finished)
        keep = lump | (~over & self._kept(state, np.where(over, -np.inf, log_w)))
        out = state.log_total < state.log_total.max() - self.out_of_race
        if np.any(out):  # those keep their `beam` best
            order = np.lexsort((-log_w, state.klass))
            rank = np.empty(len(order), dtype=np.intp)
            rank[order] = np.arange(len(order)) - starts[state.klass[order]]
            keep &= lump | ~out[state.klass] | (rank < self.beam + 2)
        # The kept hypotheses carry the class's whole mass (a beam renormalises), so that the
        # log-likelihood of every class is what it was and each increment stays a weighted
        # mean of the sample's densities, whatever was dropped.
        log_w = log_w[keep]
        log_w += (state.log_total - segment_logsumexp(log_w, segment_starts(state.klass[keep])))[
            state.klass[keep]
        ]
        return state.subset(keep, log_w)

    def _kept(self, state: FilterState, log_w: np.ndarray) -> np.ndarray:
        """Whether each entry is kept by the pruning, shape (n_entries,).

        Kept: within ``prune`` of the most likely hypothesis of its class and rate node, that
        one within ``out_of_race`` of its class's most likely state.

        Pruning per rate node: under a timing the profile family only approximates (a skewed
        speed profile), the rate that explains the first half of a movement best need not be
        the one that explains it all, and the likelihood ratio of two rates swings by hundreds
        of nats within a movement; a threshold across the class's rates drops the right one.
        """
        m = self.rates.shape[1]
        group = state.klass * (m + 1) + state.node + 1  # the lumps: group 0 of their class
        best = np.full(self.n_classes * (m + 1), -np.inf)
        np.maximum.at(best, group, log_w)
        class_best = best.reshape(self.n_classes, m + 1).max(axis=1)
        node_best = best[group]
        return np.asarray(
            (log_w >= node_best - self.prune)
            & (node_best >= class_best[state.klass] - self.out_of_race)
        )

    def _cells(self, state: FilterState, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Cell of s (see ``_phase_cells``) and fraction in it of every entry at every time.

        Args:
            state: The entries.
            t: Times, shape (n,), in [s] since t0.

        Returns:
            The cells, integer shape (n, n_entries), and the fractions, shape (n, n_entries), in
            [0, 1]: the densities and the phase of an entry share them.
        """
        n_s = len(self.s_grid) - 1
        u = np.subtract.outer(t, state.onset)
        u *= state.rate
        np.maximum(u, 0.0, out=u)
        np.minimum(u, 1.0, out=u)
        u[:, state.starts + 1] = 1.0  # the "done" lumps
        u *= n_s  # s in units of the grid's step
        lo = u.astype(np.intp)
        np.minimum(lo, n_s - 1, out=lo)
        u -= lo
        lo += state.klass * n_s  # the class's first cell
        return lo, u

    def _phase(self, cell: np.ndarray, frac: np.ndarray) -> np.ndarray:
        """``I_{a,b}(s)`` of each entry's class, interpolated in its cell of s, (n, n_entries)."""
        low, step = np.take(self._phase_cells, cell, axis=1)
        step *= frac
        step += low
        return np.asarray(step)

    def _on_grid(
        self, phase: np.ndarray, w: np.ndarray, klass: np.ndarray, grid: np.ndarray
    ) -> np.ndarray:
        """Per-class posteriors on the library's grid, (n, K, n_phase), from the entries'."""
        n, j = len(phase), len(grid)
        lo, frac = neighbours(phase, grid)
        base = (np.arange(n)[:, None] * self.n_classes + klass) * j
        index = np.concatenate([base + lo, base + lo + 1], axis=1).ravel()
        weight = np.concatenate([w * (1.0 - frac), w * frac], axis=1).ravel()
        out = np.bincount(index, weight, minlength=n * self.n_classes * j)
        return out.reshape(n, self.n_classes, j)


def _logsumexp_rows(x: np.ndarray) -> np.ndarray:
    """Log-sum-exp of each row of (K, m) (-inf for an empty or all -inf row)."""
    if x.shape[1] == 0:
        return np.full(x.shape[0], -np.inf)
    top = x.max(axis=1)
    safe = np.where(np.isfinite(top), top, 0.0)
    with np.errstate(divide="ignore"):
        return np.asarray(np.log(np.exp(x - safe[:, None]).sum(axis=1)) + safe)
