"""The prior of the timing filter: each class's onset and rate, learned from its profiles.

Method "filter" (:mod:`phasemp.recognition.phase_filter`) weighs hypotheses of a movement's
onset ``o`` and rate ``r = 1 / D`` (docs/design.md, "Phase recognition"). Their prior, per
class: onset and log-rate independent, each the Student-t predictive of a normal sample of the
training values (``n - 1`` degrees of freedom, scale ``std * sqrt(1 + 1/n)``, with a floor), so a
handful of demonstrations gives a broad, heavy-tailed prior and many a narrow one. Rates sit on
nodes over +-4 scales; onsets on a lattice of fixed step in time, from 4 scales before the
class's mean (the mass before is the first point's) up to 200 scales after it. The step is by
default a fixed fraction of the library's shortest training duration: a step shifts the
normalised time of the fastest movement by that fraction, whatever the library's time scale
(on 0.5 s reaches a lattice of 0.04 s put the filter's phase 0.1 off mid-movement and its
predictions behind the unconditioned mean; on 3 s strokes it is fine).

Training profiles of another shape than the class's (kept classic by the alignment) enter as
the profile of the class's shape that passes phases 0.1 and 0.9 at the same times.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

from phasemp.learning.promp import ProMP

__all__ = ["TimingPrior"]

_LOW, _HIGH = 0.1, 0.9  # phases at which profiles of another shape are matched
_NODES = 4.0  # rate nodes span +- this many scales; the lattice starts this many before
_HORIZON = 200.0  # onset lattice reaches this many scales past the mean
_MAX_LATTICE = 20_000  # most onset lattice points per library


@dataclass(frozen=True)
class TimingPrior:
    """Rate nodes and the onset lattice of every class.

    Attributes:
        rates: Rate nodes, shape (n_classes, n_rates), in [1/s].
        log_rate_prior: Their log prior probabilities, same shape (rows log-sum to 0).
        onset_step: Step of the onset lattice, in [s]; point i is at ``i * onset_step``.
        lattice_lo: Index of the lattice's first point (every class's).
        log_mass: Log prior mass of each lattice point per class, (n_classes, n_lattice).
        log_tail: Log mass of the points from i on, (n_classes, n_lattice + 1).
    """

    rates: np.ndarray
    log_rate_prior: np.ndarray
    onset_step: float
    lattice_lo: int
    log_mass: np.ndarray
    log_tail: np.ndarray

    @property
    def n_lattice(self) -> int:
        """Number of onset lattice points."""
        return int(self.log_mass.shape[1])

    @classmethod
    def from_models(
        cls,
        models: Sequence[ProMP],
        n_rates: int,
        onset_step: float | None,
        onset_resolution: float,
        onset_scale_floor: float,
        log_rate_scale_floor: float,
    ) -> TimingPrior:
        """The prior of each model's training profiles (see the module docstring).

        Args:
            models: Fitted ProMPs, one per class.
            n_rates: Number of rate nodes (>= 1).
            onset_step: Step of the onset lattice, in [s] (> 0); None: ``onset_resolution``
                times the shortest training duration.
            onset_resolution: See ``onset_step``, a fraction of a duration (> 0).
            onset_scale_floor: Least scale of the onset prior, in [s].
            log_rate_scale_floor: Least scale of the log-rate prior.
        """
        timing = [_onsets_and_rates(m) for m in models]
        if onset_step is None:
            onset_step = onset_resolution / max(float(r.max()) for _, r in timing)
        onset = np.array([_predictive(o, onset_scale_floor) for o, _ in timing])  # (K, 3)
        log_rate = np.array([_predictive(np.log(r), log_rate_scale_floor) for _, r in timing])
        z = np.linspace(-_NODES, _NODES, int(n_rates)) if n_rates > 1 else np.zeros(1)
        log_p = stats.t.logpdf(z, log_rate[:, 2:3])
        lo, log_mass, log_tail = _lattice(onset, onset_step)
        return cls(
            rates=np.exp(log_rate[:, :1] + log_rate[:, 1:2] * z),
            log_rate_prior=log_p - special.logsumexp(log_p, axis=1, keepdims=True),
            onset_step=float(onset_step),
            lattice_lo=lo,
            log_mass=log_mass,
            log_tail=log_tail,
        )


def _lattice(onset: np.ndarray, step: float) -> tuple[int, np.ndarray, np.ndarray]:
    """First index, log mass of each point and of the tails, of the onset lattice."""
    lo = int(np.floor((onset[:, 0] - _NODES * onset[:, 1]).min() / step))
    hi = int(np.ceil((onset[:, 0] + _HORIZON * onset[:, 1]).max() / step))
    hi = min(hi, lo + _MAX_LATTICE)
    edges = (np.arange(lo, hi + 1) + 0.5) * step  # upper edge of each lattice cell
    cdf = stats.t.cdf((edges - onset[:, :1]) / onset[:, 1:2], onset[:, 2:3])  # (K, n)
    # Each class's lattice starts _NODES scales before its mean: the mass before is its first
    # point's (no hypotheses of negligible prior).
    first = edges[None, :] < (onset[:, :1] - _NODES * onset[:, 1:2])
    cdf = np.concatenate([np.zeros((len(onset), 1)), np.where(first, 0.0, cdf)], axis=1)
    with np.errstate(divide="ignore"):
        log_mass = np.log(np.maximum(np.diff(cdf, axis=1), 0.0))
        log_tail = np.log(np.maximum(1.0 - cdf, 1e-300))  # mass of the points from i on
    return lo, log_mass, log_tail


def _predictive(values: np.ndarray, floor: float) -> tuple[float, float, float]:
    """Location, scale and degrees of freedom of the Student-t predictive of a new value."""
    n = len(values)
    if n < 2:
        return float(values[0]), floor, 1.0
    scale = float(np.std(values, ddof=1)) * np.sqrt(1.0 + 1.0 / n)
    return float(np.mean(values)), max(scale, floor), float(n - 1)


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
