"""Compiled loops over positions inside grid cells: their densities, and the timing filter's.

A position inside a cell of a class's grid is a cell and a fraction; its Gaussian's mean,
whitening factor and normaliser are interpolated linearly between the cell's two grid points
(:class:`~phasemp.recognition.whitening.GaussianTable`, which lays them out one row per cell).
:func:`cell_log_density` is the one implementation of that density, for any batch of positions
(:func:`cells_log_density`) and inside the timing filter's loops.

Method "filter" (:mod:`phasemp.recognition.phase_filter`, docs/design.md, "Phase recognition")
spends its time in thousands of live hypotheses per sample, each needing its cell of normalised
time, one density, its weight and its phase. In numpy those had been some 40 elementwise passes
over (samples, hypotheses) arrays and two gathers, about 90 ns per hypothesis and sample on 30
classes of 2-D, with activation and pruning as many passes again; here one sample's update is
one loop per class (:func:`filter_samples`), and activation (:func:`activated`) and pruning
(:func:`pruned`) each build the new entries in one pass. The arrays are laid out as in
:class:`~phasemp.recognition.filter_state.FilterState`: entries grouped by class, each group
opening with its two lumps ("waiting", then "done"). numba compiles each loop at its first call
and caches it beside this file; ``nogil`` lets threads run them side by side.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["activated", "cell_log_density", "cells_log_density", "filter_samples", "pruned"]

# Weights below exp(-700) of a class's best are 0: observation_model.EXP_FLOOR, for its reason;
# it cannot be imported here (observation_model imports this module through whitening).
_EXP_FLOOR = -700.0


@numba.njit(cache=True, nogil=True, inline="always")
def cell_log_density(rows: np.ndarray, cell: int, frac: float, y: np.ndarray, i: int) -> float:
    """``log N`` of sample ``y[i]`` at ``frac`` inside a grid cell (no floor).

    Args:
        rows: :attr:`GaussianTable.cell_rows`, shape (n_cells, 2 n_params).
        cell: Row of the cell.
        frac: Where in the cell, in [0, 1].
        y: The observed dimensions of the samples, shape (n, m).
        i: Which sample.

    Every parameter is ``step * frac + low``; the whitened residual is built row after row as
    in :mod:`~phasemp.recognition.whitening`. A far sample gives -inf (floored by the caller).
    Timed on the timing filter's loop (30 classes of 2-D, 1840 hypotheses a sample, CPU time,
    minima of 9 runs): residuals kept in a scratch array, 90 us a sample; recomputed in each
    row as here, 42 us; two dimensions written out, 31 us.
    """
    p = rows.shape[1] // 2
    if y.shape[1] == 2:
        r0 = y[i, 0] - (rows[cell, p] * frac + rows[cell, 0])
        r1 = y[i, 1] - (rows[cell, p + 1] * frac + rows[cell, 1])
        out = rows[cell, 2 * p - 1] * frac + rows[cell, p - 1]
        z = (rows[cell, p + 2] * frac + rows[cell, 2]) * r0
        out -= z * z
        z = (rows[cell, p + 3] * frac + rows[cell, 3]) * r0
        z += (rows[cell, p + 4] * frac + rows[cell, 4]) * r1
        return out - z * z
    out = rows[cell, 2 * p - 1] * frac + rows[cell, p - 1]
    w = y.shape[1]
    for a in range(y.shape[1]):
        z = 0.0
        for b in range(a + 1):
            r = y[i, b] - (rows[cell, p + b] * frac + rows[cell, b])
            z += (rows[cell, p + w + b] * frac + rows[cell, w + b]) * r
        out -= z * z
        w += a + 1
    return out


@numba.njit(cache=True, nogil=True)
def cells_log_density(
    rows: np.ndarray, cell: np.ndarray, frac: np.ndarray, y: np.ndarray
) -> np.ndarray:
    """:func:`cell_log_density` of every sample (row) at its positions, shape (n, n_pos)."""
    n, n_pos = cell.shape
    out = np.empty((n, n_pos))
    for i in range(n):
        for j in range(n_pos):
            out[i, j] = cell_log_density(rows, cell[i, j], frac[i, j], y, i)
    return out


@numba.njit(cache=True, nogil=True)
def filter_samples(
    t: np.ndarray,
    y: np.ndarray,
    seen: bool,
    floor: np.ndarray,
    rows: np.ndarray,
    phase_rows: np.ndarray,
    bounds: np.ndarray,
    onset: np.ndarray,
    rate: np.ndarray,
    log_w: np.ndarray,
    log_total: np.ndarray,
    increment: np.ndarray,
    moments: np.ndarray,
    weights: np.ndarray,
    phases: np.ndarray,
) -> None:
    """Take in samples of one pattern of observed dimensions: Bayes' rule per hypothesis.

    Args:
        t: Times, shape (n,), in [s] since t0.
        y: The observed dimensions of the samples, shape (n, m).
        seen: False if nothing of the samples is observed (every density is then 1).
        floor: Each sample's outlier floor ``log(eps U)``, shape (n,).
        rows: The cells' parameters (:attr:`GaussianTable.cell_rows`), (K n_cells, 2 n_par).
        phase_rows: Each cell's phase at its lower point and its step, (K n_cells, 2).
        bounds: Each class's first entry, then the number of entries, shape (K + 1,).
        onset: Onset of each entry, shape (n_entries,), in [s] (0 for the lumps).
        rate: Its rate, shape (n_entries,), in [1/s] (0 for the lumps).
        log_w: Log-weights, (n_entries,), updated in place to those after the samples.
        log_total: Log-likelihood per class, (K,), updated in place.
        increment: Out: each sample's log-likelihood given the previous ones, (n, K).
        moments: Out: the posterior mean and second moment of the phase, (n, K, 2).
        weights: Out, unless it has no rows: the normalised weights, (n, n_entries).
        phases: Out with ``weights``: the entries' phases, (n, n_entries).
    """
    n_classes = len(bounds) - 1
    n_cells = len(rows) // n_classes
    phase = np.empty(len(onset))
    keep = len(weights) > 0
    for i in range(len(t)):
        for k in range(n_classes):
            a, b = bounds[k], bounds[k + 1]
            top = -np.inf
            for e in range(a, b):
                u = 1.0 if e == a + 1 else min(max((t[i] - onset[e]) * rate[e], 0.0), 1.0)
                u *= n_cells
                lo = min(int(u), n_cells - 1)
                frac = u - lo
                cell = lo + k * n_cells
                if seen:
                    dens = cell_log_density(rows, cell, frac, y, i)
                    log_w[e] += dens if dens >= floor[i] else floor[i]  # NaN: the floor
                phase[e] = phase_rows[cell, 1] * frac + phase_rows[cell, 0]
                top = max(top, log_w[e])
            total, first, second = 0.0, 0.0, 0.0
            for e in range(a, b):
                x = log_w[e] - top
                w = math.exp(x) if x > _EXP_FLOOR else 0.0
                total += w
                first += w * phase[e]
                second += w * phase[e] * phase[e]
                if keep:
                    weights[i, e], phases[i, e] = w, phase[e]
            new = math.log(total) + top
            increment[i, k] = new - log_total[k]
            log_total[k] = new
            moments[i, k, 0], moments[i, k, 1] = first / total, second / total
            if keep:
                weights[i, a:b] /= total


@numba.njit(cache=True, nogil=True)
def pruned(
    t: float,
    bounds: np.ndarray,
    onset: np.ndarray,
    rate: np.ndarray,
    node: np.ndarray,
    log_w: np.ndarray,
    log_total: np.ndarray,
    n_nodes: int,
    prune: float,
    out_of_race: float,
    beam: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One pruning (see :meth:`PhaseFilter._pruned`): the entries that stay.

    Finished hypotheses (``(t - onset) rate >= 1``) go into their class's "done" lump. Kept:
    the lumps, and each hypothesis within ``prune`` of the best of its class and rate node,
    that best within ``out_of_race`` of the class's best state; a class ``out_of_race`` behind
    the best class keeps at most its ``beam + 2`` most likely entries, the lumps always. The
    kept entries are then scaled to the class's whole mass ``log_total``.

    Args:
        t: Time of the last sample, in [s] since t0.
        bounds: Each class's first entry, then the number of entries, shape (K + 1,).
        onset: Onset of each entry, (n_entries,), in [s].
        rate: Its rate, (n_entries,), in [1/s].
        node: Index of its rate node, (n_entries,) (-1 for the lumps).
        log_w: Log-weights, (n_entries,).
        log_total: Log-likelihood per class, (K,).
        n_nodes: Number of rate nodes per class.
        prune: Hypotheses below ``exp(-prune)`` of their node's best go, in nats.
        out_of_race: A node or class this many nats behind the best goes out of the race.
        beam: Entries besides the lumps that a class out of the race keeps.

    Returns:
        The kept entries' onset, rate, node and log-weight, and their bounds.
    """
    log_w = log_w.copy()
    keep = np.zeros(len(onset), dtype=np.bool_)
    over = np.zeros(len(onset), dtype=np.bool_)
    best_class = log_total.max()
    best = np.empty(n_nodes + 1)
    for k in range(len(bounds) - 1):
        a, b = bounds[k], bounds[k + 1]
        for e in range(a + 2, b):
            over[e] = (t - onset[e]) * rate[e] >= 1.0
        log_w[a + 1] = _log_add(log_w[a + 1], _log_sum(log_w[a:b], over[a:b]))
        best[:] = -np.inf
        best[0] = max(log_w[a], log_w[a + 1])
        for e in range(a + 2, b):
            if not over[e]:
                best[node[e] + 1] = max(best[node[e] + 1], log_w[e])
        class_best = best.max()
        keep[a], keep[a + 1] = True, True
        for e in range(a + 2, b):
            g = best[node[e] + 1]
            keep[e] = not over[e] and log_w[e] >= g - prune and g >= class_best - out_of_race
        if log_total[k] < best_class - out_of_race and b - a > beam + 2:
            order = np.argsort(-log_w[a:b], kind="mergesort")  # stable: ties keep their order
            keep[a + order[beam + 2 :]] = False
            keep[a], keep[a + 1] = True, True
        log_w[a:b] += log_total[k] - _log_sum(log_w[a:b], keep[a:b])
    return _compacted(bounds, keep, onset, rate, node, log_w)


@numba.njit(cache=True, nogil=True)
def _compacted(
    bounds: np.ndarray,
    keep: np.ndarray,
    onset: np.ndarray,
    rate: np.ndarray,
    node: np.ndarray,
    log_w: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The entries ``keep`` (every class keeps one at least), with their new bounds."""
    n = int(keep.sum())
    onset_, rate_, node_, log_w_ = np.empty(n), np.empty(n), np.empty(n, np.intp), np.empty(n)
    new_bounds = np.empty(len(bounds), np.intp)
    j = 0
    for k in range(len(bounds) - 1):
        new_bounds[k] = j
        for e in range(bounds[k], bounds[k + 1]):
            if keep[e]:
                onset_[j], rate_[j], node_[j], log_w_[j] = onset[e], rate[e], node[e], log_w[e]
                j += 1
    new_bounds[-1] = j
    return onset_, rate_, node_, log_w_, new_bounds


@numba.njit(cache=True, nogil=True)
def _log_sum(x: np.ndarray, where: np.ndarray) -> float:
    """Log-sum-exp of the entries of x where ``where`` (-inf if none or all -inf)."""
    top = -np.inf
    for j in range(len(x)):
        if where[j]:
            top = max(top, x[j])
    if top == -np.inf:
        return top
    total = 0.0
    for j in range(len(x)):
        if where[j]:
            total += math.exp(x[j] - top)
    return math.log(total) + top


@numba.njit(cache=True, nogil=True)
def _log_add(x: float, y: float) -> float:
    """``log(exp(x) + exp(y))`` (either may be -inf)."""
    top = max(x, y)
    if top == -np.inf:
        return top
    return top + math.log(math.exp(x - top) + math.exp(y - top))


@numba.njit(cache=True, nogil=True)
def activated(
    bounds: np.ndarray,
    onset: np.ndarray,
    rate: np.ndarray,
    node: np.ndarray,
    log_w: np.ndarray,
    out: np.ndarray,
    t_first: float,
    new_onsets: np.ndarray,
    log_mass: np.ndarray,
    log_tail: np.ndarray,
    rates: np.ndarray,
    log_rate_prior: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The entries with the hypotheses of new onsets appended to each class's.

    Each class's "waiting" lump gives the new onsets their prior mass, times the evidence it
    holds; a hypothesis already over by ``t_first`` goes to "done"; a class ``out`` of the
    race takes its new onsets at its central rate node only.

    Args:
        bounds: Each class's first entry, then the number of entries, (K + 1,).
        onset: Onset of each entry, (n_entries,), in [s].
        rate: Its rate, (n_entries,), in [1/s].
        node: Index of its rate node, (n_entries,) (-1 for the lumps).
        log_w: Log-weights, (n_entries,).
        out: Whether each class is out of the race, bool (K,).
        t_first: Time of the first sample to come, in [s] since t0.
        new_onsets: The new onsets, (A,), in [s].
        log_mass: Their log prior mass per class, (K, A).
        log_tail: Log mass of the onsets from the first new one on, and from after the last
            new one on, per class, (K, 2).
        rates: Rate nodes, (K, M), in [1/s].
        log_rate_prior: Their log prior, (K, M).

    Returns:
        The new entries' onset, rate, node and log-weight, and the new bounds.
    """
    n_classes, n_rates = rates.shape
    central = n_rates // 2
    size = len(onset) + n_classes * len(new_onsets) * n_rates
    onset_, rate_, log_w_ = np.empty(size), np.empty(size), np.empty(size)
    node_ = np.empty(size, np.intp)
    new_bounds = np.empty(n_classes + 1, np.intp)
    j = 0
    for k in range(n_classes):
        a, b = bounds[k], bounds[k + 1]
        new_bounds[k] = j
        n = b - a
        onset_[j : j + n], rate_[j : j + n] = onset[a:b], rate[a:b]
        node_[j : j + n], log_w_[j : j + n] = node[a:b], log_w[a:b]
        log_wait = log_w[a] - log_tail[k, 0]
        log_w_[j] = log_tail[k, 1] + log_wait
        done, j = j + 1, j + n
        for i in range(len(new_onsets)):
            for r in range(n_rates):
                lw = log_mass[k, i] + log_rate_prior[k, r] + log_wait
                if not np.isfinite(lw) or (out[k] and r != central):
                    continue
                if (t_first - new_onsets[i]) * rates[k, r] >= 1.0:
                    log_w_[done] = _log_add(log_w_[done], lw)
                    continue
                onset_[j], rate_[j], node_[j], log_w_[j] = new_onsets[i], rates[k, r], r, lw
                j += 1
    new_bounds[n_classes] = j
    return onset_[:j], rate_[:j], node_[:j], log_w_[:j], new_bounds
