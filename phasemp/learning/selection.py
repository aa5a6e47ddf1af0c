"""The options a fit weighs and the criterion's value of each (docs/design.md, "Fit").

Every choice :meth:`ProMP.fit <phasemp.learning.promp.ProMP.fit>` makes (each demonstration's
profile against the classic normalisation, the set's profile shape, the shrinkage of ``cov_w``,
the number of basis functions when asked) is made by one criterion, the held-out
log-likelihood of the demonstrations (:mod:`phasemp.learning.held_out`). A
:class:`Candidate` is one option with the criterion's value at every shrinkage intensity tried;
a :class:`Selection` is every option weighed and the one chosen.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from phasemp.errors import InvalidParameterError
from phasemp.learning.alignment_state import AlignmentState
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.held_out import HeldOutCriterion
from phasemp.learning.phase import BetaPhase
from phasemp.learning.regression import PaddedDemonstrations, WeightFit

__all__ = [
    "SHRINKAGE_GRID",
    "Candidate",
    "Selection",
    "checked_shrinkage",
    "held_out_log_likelihood",
    "score_candidate",
    "shrinkage_options",
]

SHRINKAGE_GRID: tuple[float, ...] = (0.0, 1e-3, 3e-3, 0.01, 0.03, 0.1, 0.2, 0.35, 0.5, 0.7, 1.0)
"""Intensities ``shrinkage="auto"`` weighs (0 only with more demonstrations than weights)."""


@dataclass(frozen=True)
class Candidate:
    """One option a fit weighed, with the criterion's values.

    Attributes:
        label: What the option is, e.g. ``"classic"``, ``"aligned (2, 2)"``, ``"aligned (2,
            2), 3 kept classic"``; prefixed by the basis size when the fit chose it.
        profiles: The option's phase profiles, one per demonstration.
        n_basis: Number of basis functions per dimension.
        shape: Profile shape (a, b) of every demonstration ((1, 1) for the classic option).
        kept_classic: Demonstrations whose profile spans their own recording, shape (n_demos,).
        shrinkages: Shrinkage intensities weighed, shape (n_alpha,) (nan: Ledoit-Wolf per fold).
        log_likelihoods: The criterion at each, shape (n_alpha,), in [nats].
        held_out: Each demonstration's held-out log-likelihood at the best intensity, shape
            (n_demos,), in [nats]; the better of ``held_out_fitted`` and ``held_out_window``.
        held_out_fitted: The same with its timing fitted to the held-out model.
        held_out_window: The same with the set's shape over its own recording.
    """

    label: str
    profiles: tuple[BetaPhase, ...]
    n_basis: int
    shape: tuple[float, float]
    kept_classic: np.ndarray
    shrinkages: np.ndarray
    log_likelihoods: np.ndarray
    held_out: np.ndarray
    held_out_fitted: np.ndarray
    held_out_window: np.ndarray

    @property
    def best(self) -> int:
        """Index of the best shrinkage intensity."""
        values = np.where(np.isnan(self.log_likelihoods), -np.inf, self.log_likelihoods)
        return int(np.argmax(values))

    @property
    def log_likelihood(self) -> float:
        """The criterion at the best intensity, in [nats]."""
        return float(self.log_likelihoods[self.best])

    @property
    def shrinkage(self) -> float:
        """The best intensity (nan: each subset its own Ledoit-Wolf intensity)."""
        return float(self.shrinkages[self.best])


@dataclass(frozen=True)
class Selection:
    """Every option a fit weighed, and the one it chose (the largest criterion).

    Attributes:
        candidates: The options, in the order they were weighed.
        chosen: Index of the chosen option.
        n_folds: Number of held-out subsets (n_demos for leave-one-out).
    """

    candidates: tuple[Candidate, ...]
    chosen: int
    n_folds: int

    @property
    def best(self) -> Candidate:
        """The chosen option."""
        return self.candidates[self.chosen]

    @classmethod
    def of(cls, candidates: tuple[Candidate, ...], n_folds: int) -> Selection:
        """The selection of the largest criterion (the first among equals)."""
        values = [c.log_likelihood for c in candidates]
        return cls(candidates, int(np.argmax(values)), n_folds)


def checked_shrinkage(shrinkage: object) -> str | float:
    """A valid shrinkage setting: "auto", "ledoit-wolf" or an intensity in [0, 1]."""
    if isinstance(shrinkage, str) and shrinkage in ("auto", "ledoit-wolf"):
        return shrinkage
    if (
        isinstance(shrinkage, int | float | np.floating | np.integer)
        and not isinstance(shrinkage, bool)
        and 0.0 <= float(shrinkage) <= 1.0
    ):
        return float(shrinkage)
    raise InvalidParameterError(
        f"expected shrinkage 'auto', 'ledoit-wolf' or a number in [0, 1], got {shrinkage!r}"
    )


def shrinkage_options(shrinkage: str | float, n_demos: int, n_weights: int) -> np.ndarray | str:
    """The intensities a setting weighs: the grid for "auto" (without 0 when n_demos <= p)."""
    if shrinkage == "ledoit-wolf":
        return "ledoit-wolf"
    if shrinkage == "auto":
        grid = np.array(SHRINKAGE_GRID)
        return grid[grid > 0] if n_demos <= n_weights else grid
    return np.array([float(shrinkage)])


def score_candidate(
    criterion: HeldOutCriterion,
    state: AlignmentState,
    label: str,
    kept_classic: np.ndarray,
    shrinkages: np.ndarray | str,
    log_scale: float,
    fit: WeightFit | None = None,
) -> Candidate:
    """Score one set of profiles.

    Args:
        criterion: The criterion of the set.
        state: The profiles (one shape).
        label: The option's name.
        kept_classic: Demonstrations whose profile spans their recording, shape (n_demos,).
        shrinkages: The intensities to weigh, or "ledoit-wolf".
        log_scale: ``log`` of the factor the samples were divided by: every log-likelihood is
            reported in the data's units.
        fit: The weight fit under the state's profiles, if the caller has it.

    Returns:
        The candidate.
    """
    score = criterion.score(state, shrinkages, fit)
    size = criterion.batch.counts * criterion.batch.y.shape[2]
    shift = -size * log_scale  # the Jacobian of the scaling, per demonstration
    best = score.best
    return Candidate(
        label=label,
        profiles=state.profiles()[0],
        n_basis=criterion.basis.n_basis,
        shape=(float(state.a[0]), float(state.b[0])),
        kept_classic=np.asarray(kept_classic, dtype=bool),
        shrinkages=score.shrinkages,
        log_likelihoods=score.totals + shift.sum(),
        held_out=score.per_demo[best] + shift,
        held_out_fitted=score.fitted[best] + shift,
        held_out_window=score.window[best] + shift,
    )


def held_out_log_likelihood(
    demos_t: Sequence[np.ndarray],
    demos_y: Sequence[np.ndarray],
    profiles: Sequence[BetaPhase],
    basis: GaussianBasis,
    *,
    shrinkage: str | float = "auto",
    ridge: float = 1e-6,
) -> float:
    """The criterion of a fit for one set of profiles: what :meth:`ProMP.fit` maximises.

    The sum over demonstrations of each one's marginal log-density under the ProMP fitted to
    the others (leave-one-out up to 20 demonstrations, 10-fold beyond), with the timing fitted
    to it (its profile, or its recording's window if that explains it better), at the best
    shrinkage of ``cov_w`` (or the given one).

    Args:
        demos_t: Times of each demonstration, shapes (n_steps_i,), in [s].
        demos_y: Samples of each demonstration, shapes (n_steps_i, n_dims).
        profiles: One phase profile per demonstration, all of one shape.
        basis: The features.
        shrinkage: "auto" (the best of :data:`SHRINKAGE_GRID`), "ledoit-wolf" or a number.
        ridge: Ridge factor of the weight fit.

    Returns:
        The held-out log-likelihood, in [nats].
    """
    batch = PaddedDemonstrations.from_arrays(list(demos_t), list(demos_y))
    state = AlignmentState(
        np.array([p.a for p in profiles]),
        np.array([p.b for p in profiles]),
        np.array([p.delta1 for p in profiles]),
        np.array([p.t_end for p in profiles]),
    )
    classic = bool(
        np.all(state.a == 1.0)
        and np.all(state.b == 1.0)
        and np.allclose(state.onset, batch.t_first, rtol=0, atol=1e-12)
        and np.allclose(state.end, batch.t_last, rtol=0, atol=1e-12)
    )
    criterion = HeldOutCriterion(batch, basis, ridge, batch.noise_floor())
    n = len(batch.counts)
    alphas = shrinkage_options(checked_shrinkage(shrinkage), n, basis.n_basis * batch.y.shape[2])
    label = "classic" if classic else "profiles"
    kept = np.ones(n, bool) if classic else np.zeros(n, bool)
    return score_candidate(
        criterion, state, label, kept, alphas, float(np.log(batch.scale))
    ).log_likelihood
