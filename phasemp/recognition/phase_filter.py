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

The prior is :class:`~phasemp.recognition.timing_prior.TimingPrior`'s. The loops over the
hypotheses (one sample's update, activation, pruning) are compiled:
:mod:`~phasemp.recognition.cell_kernels`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import special

from phasemp.learning.promp import ProMP
from phasemp.recognition.cell_kernels import activated, filter_samples, pruned
from phasemp.recognition.filter_state import FilterState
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
        # upper one, (K (n_states - 1), 2), read with the densities' cell and fraction.
        steps = np.stack([self.class_phases[:, :-1], np.diff(self.class_phases, axis=1)], axis=2)
        self._phase_rows = np.ascontiguousarray(steps.reshape(-1, 2))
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
        log_w = np.zeros(2 * k)
        log_w[0::2] = self.timing.log_tail[:, 0]  # all onsets to come
        log_w[1::2] = -np.inf
        zero, no_node, bounds = np.zeros(2 * k), np.full(2 * k, -1), np.arange(0, 2 * k + 1, 2)
        return FilterState(
            bounds, zero, zero, no_node, log_w, np.zeros(k), self.timing.lattice_lo, 0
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
        if len(parts) == 1:  # a stream's update
            inc, mom, post = parts[0]
        else:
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
        """Samples up to the next pruning: activation, Bayes' rule per sample, pruning."""
        state = self._activate(state, float(t[0]), float(t[-1]))
        n, k, n_entries = len(t), self.n_classes, len(state.log_w)
        log_w, log_total = state.log_w.copy(), state.log_total.copy()
        inc, moments = np.empty((n, k)), np.empty((n, k, 2))
        shape = (n, n_entries) if grid is not None else (0, n_entries)
        w, phase = np.empty(shape), np.empty(shape)
        for rows, obs in _runs(y, any_missing):
            seen = bool(obs.any())  # nothing observed: any table, whose densities are skipped
            table = self.emission.table(obs if seen else ~obs)
            part = rows if grid is not None else slice(0, 0)
            filter_samples(
                t[rows],
                np.ascontiguousarray(y[rows][:, table.dims]),
                seen,
                self.emission.log_outlier(y[rows], any_missing),
                table.cell_rows,
                self._phase_rows,
                state.bounds,
                state.onset,
                state.rate,
                log_w,
                log_total,
                inc[rows],
                moments[rows],
                w[part],
                phase[part],
            )
        post = None if grid is None else self._on_grid(phase, w, state.bounds, grid)
        new = FilterState(  # not dataclasses.replace: 7 us of a 90 us stream update
            *(state.bounds, state.onset, state.rate, state.node),
            *(log_w, log_total, state.next_onset, state.n_seen + n),
        )
        if new.n_seen % self.prune_every == 0 or new.n_seen == 1:
            new = self._pruned(new, float(t[-1]))
        return new, inc, moments, post

    def _activate(self, state: FilterState, t_first: float, t_last: float) -> FilterState:
        """Hypotheses of the onsets up to ``t_last`` added (those over by ``t_first`` to done)."""
        nxt = state.next_onset
        last = min(
            math.floor(t_last / self.onset_step),
            self.timing.lattice_lo + self.timing.n_lattice - 1,
        )
        if last < nxt:
            return state
        lo = self.timing.lattice_lo
        idx = np.arange(nxt, last + 1) - lo
        tail = self.timing.log_tail[:, [nxt - lo, last + 1 - lo]]
        # A class out of the race takes its new onsets at its most likely rate only (its
        # beam renormalises the mass at the next pruning).
        out = state.log_total < state.log_total.max() - self.out_of_race
        onset, rate, node, log_w, bounds = activated(
            state.bounds,
            state.onset,
            state.rate,
            state.node,
            state.log_w,
            out,
            t_first,
            (idx + lo) * self.onset_step,
            np.ascontiguousarray(self.timing.log_mass[:, idx]),
            np.ascontiguousarray(tail),
            self.rates,
            self.log_rate_prior,
        )
        return FilterState(
            bounds, onset, rate, node, log_w, state.log_total, last + 1, state.n_seen
        )

    def _pruned(self, state: FilterState, t: float) -> FilterState:
        """Finished hypotheses merged into done, unlikely ones dropped (the lumps stay).

        Kept: within ``prune`` of the most likely hypothesis of its class and rate node, that
        one within ``out_of_race`` of its class's most likely state (:func:`pruned_weights`).
        Per rate node, because under a timing the profile family only approximates (a skewed
        speed profile), the rate that explains the first half of a movement best need not be
        the one that explains it all, and the likelihood ratio of two rates swings by hundreds
        of nats within a movement; a threshold across the class's rates drops the right one.
        The kept hypotheses carry the class's whole mass (a beam renormalises), so that the
        log-likelihood of every class is what it was and each increment stays a weighted mean
        of the sample's densities, whatever was dropped.
        """
        onset, rate, node, log_w, bounds = pruned(
            t,
            state.bounds,
            state.onset,
            state.rate,
            state.node,
            state.log_w,
            state.log_total,
            self.rates.shape[1],
            self.prune,
            self.out_of_race,
            self.beam,
        )
        return FilterState(
            bounds, onset, rate, node, log_w, state.log_total, state.next_onset, state.n_seen
        )

    def _on_grid(
        self, phase: np.ndarray, w: np.ndarray, bounds: np.ndarray, grid: np.ndarray
    ) -> np.ndarray:
        """Per-class posteriors on the library's grid, (n, K, n_phase), from the entries'."""
        n, j = len(phase), len(grid)
        lo, frac = neighbours(phase, grid)
        klass = np.repeat(np.arange(self.n_classes), np.diff(bounds))
        base = (np.arange(n)[:, None] * self.n_classes + klass) * j
        index = np.concatenate([base + lo, base + lo + 1], axis=1).ravel()
        weight = np.concatenate([w * (1.0 - frac), w * frac], axis=1).ravel()
        out = np.bincount(index, weight, minlength=n * self.n_classes * j)
        return out.reshape(n, self.n_classes, j)


def _runs(y: np.ndarray, any_missing: bool) -> list[tuple[slice, np.ndarray]]:
    """Runs of consecutive samples with one pattern of observed dimensions, with the pattern."""
    if not any_missing or len(y) == 1:
        obs = ~np.isnan(y[0]) if any_missing else np.ones(y.shape[1], dtype=bool)
        return [(slice(0, len(y)), obs)]
    obs = ~np.isnan(y)
    change = np.flatnonzero(np.any(obs[1:] != obs[:-1], axis=1)) + 1
    edges = [0, *change.tolist(), len(y)]
    return [(slice(a, b), obs[a]) for a, b in zip(edges[:-1], edges[1:], strict=True)]
