"""Temporal alignment of demonstrations by per-demonstration phase profiles (paper Eq. 6-8).

The paper alternates the mean of the demonstrations in the phase domain (Eq. 6) and, per
demonstration, the profile that brings it closest to that mean (Eq. 7). Alone, that objective
has degenerate optima: a window can shrink onto the part of the movement where all
demonstrations look alike, clipping the rest of the recording at phase 0 or 1. The objective
minimised here therefore adds each demonstration's own fit residual (docs/design.md,
"Alignment"):

    cost_i = mean_phase |y_i(t_i(phase)) - ybar(phase)|^2 + fit_weight * mean_t |y_i(t) - Phi W_i|^2

minimised for all demonstrations at once (:mod:`phasemp.learning.alignment_steps`).

What the alignment returns is decided by one criterion, the held-out log-likelihood of the
demonstrations (:mod:`phasemp.learning.held_out`), never by this objective: for each profile
shape it weighs the aligned profiles, then keeps over their own recording (the set's shape over
the whole recording) the demonstrations that, held out, are explained better that way, and
compares every option, each with its best shrinkage, with the classic ProMP. A set shares one
shape; the classic normalisation is the shape (1, 1) over every recording.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from phasemp.errors import InvalidParameterError
from phasemp.learning.alignment_objective import AlignmentObjective, Evaluation
from phasemp.learning.alignment_result import AlignmentResult, reasons
from phasemp.learning.alignment_state import (
    AlignmentState,
    WindowBounds,
    classic_state,
    detected_state,
)
from phasemp.learning.alignment_steps import IterationBudget, align_windows
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.held_out import HeldOutCriterion
from phasemp.learning.phase import BetaPhase
from phasemp.learning.regression import PaddedDemonstrations
from phasemp.learning.selection import (
    Candidate,
    Selection,
    checked_shrinkage,
    score_candidate,
    shrinkage_options,
)

__all__ = [
    "ITERATIONS_PER_SHAPE",
    "SHAPE_CANDIDATES",
    "VARIANTS",
    "AlignmentSettings",
    "align_batch",
    "align_demonstrations",
    "alignment_cost",
    "checked_shape",
    "iteration_cap",
]

#: Profile shapes (a, b) weighed when the data choose the shape, the default first.
SHAPE_CANDIDATES: tuple[tuple[float, float], ...] = (
    (2.0, 2.0),
    (1.5, 1.5),
    (3.0, 3.0),
    (1.0, 1.0),
    (2.0, 1.0),
    (1.0, 2.0),
)
VARIANTS = ("samples", "mp")
"""Alignment variants: Eq. 7 on the resampled demonstrations, or on their projections Phi w."""

_ROUNDS = 3  # most rounds of keeping demonstrations over their recordings, per shape


@dataclass(frozen=True)
class AlignmentSettings:
    """The settings of an alignment (see :func:`align_demonstrations` for their meaning)."""

    shape: tuple[float, float] | str = (2.0, 2.0)
    variant: str = "samples"
    fit_weight: float = 1.0
    ridge: float = 1e-6
    n_grid: int = 100
    min_duration: float = 0.25
    ignore_offsets: bool = True
    max_iter: int | None = None
    tol: float = 1e-4
    shrinkage: str | float = "auto"
    progress: bool = False

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise InvalidParameterError(f"expected variant one of {VARIANTS}, got {self.variant!r}")
        if not (np.isfinite(self.fit_weight) and self.fit_weight > 0):
            raise InvalidParameterError(f"expected fit_weight > 0, got {self.fit_weight!r}")
        if not 0 < self.min_duration <= 1:
            raise InvalidParameterError(
                f"expected min_duration in (0, 1], got {self.min_duration!r}"
            )
        m = self.max_iter
        if m is not None and (
            isinstance(m, bool)
            or not isinstance(m, int | float | np.integer | np.floating)
            or not np.isfinite(m)
            or int(m) != m
            or m < 0
        ):
            raise InvalidParameterError(
                f"expected max_iter an integer >= 0 or None, got {self.max_iter!r}"
            )
        checked_shape(self.shape)
        checked_shrinkage(self.shrinkage)


ITERATIONS_PER_SHAPE = 300
"""Alignment iterations for each shape weighed when ``max_iter`` is None."""


def iteration_cap(max_iter: int | None, n_shapes: int) -> int:
    """The most iterations in all: ``max_iter``, or ``ITERATIONS_PER_SHAPE`` per shape.

    A budget shared by the shapes of ``shape="auto"`` would leave each of its six shapes a
    sixth of the iterations one shape gets alone: on a 7-DoF set of 34 recordings the shape
    (2, 2) needs 92, got 50, and scored 19800 nats below its own converged fit, so that the
    shapes were compared on unfinished alignments.
    """
    return ITERATIONS_PER_SHAPE * n_shapes if max_iter is None else int(max_iter)


def checked_shape(shape: object) -> tuple[tuple[float, float], ...]:
    """The shapes a setting stands for: every candidate for "auto", else the one (a, b)."""
    if isinstance(shape, str):
        if shape != "auto":
            raise InvalidParameterError(f"expected shape (a, b) or 'auto', got {shape!r}")
        return SHAPE_CANDIDATES
    try:
        a, b = (float(v) for v in shape)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise InvalidParameterError(f"expected shape (a, b) or 'auto', got {shape!r}") from None
    if not (a > 0 and b > 0 and np.isfinite(a) and np.isfinite(b)):
        raise InvalidParameterError(f"expected a > 0 and b > 0, got a={a}, b={b}")
    return ((a, b),)


def align_demonstrations(
    demos_t: Sequence[np.ndarray],
    demos_y: Sequence[np.ndarray],
    basis: GaussianBasis,
    **settings: object,
) -> AlignmentResult:
    """Fit one phase profile per demonstration, chosen by the held-out log-likelihood.

    Args:
        demos_t: Times of each demonstration, shapes (n_steps_i,), in [s], strictly increasing
            (validated by the caller), at least three demonstrations.
        demos_y: Samples of each demonstration, shapes (n_steps_i, n_dims).
        basis: The features of the model.
        **settings: Fields of :class:`AlignmentSettings`: ``shape`` (a, b) or "auto" (the
            data choose among :data:`SHAPE_CANDIDATES`); ``variant`` "samples" (Eq. 7 on the
            resampled demonstrations) or "mp" (on their projections ``Phi w``); ``fit_weight``
            (> 0), the weight of the fit term; ``ridge``; ``n_grid``, points of the phase grid;
            ``min_duration`` in (0, 1], the floor on each duration as a fraction of its
            recording; ``ignore_offsets``, compare the demonstrations up to a constant offset
            each (timing cannot explain one); ``max_iter``, most iterations in all (None:
            :data:`ITERATIONS_PER_SHAPE` per shape weighed); ``tol``, the relative decrease of
            the objective below which a step is no progress;
            ``shrinkage`` of ``cov_w`` in the criterion ("auto", "ledoit-wolf" or a number);
            ``progress``, a tqdm bar.

    Returns:
        The profiles and what the alignment measured; see :class:`AlignmentResult`.

    Raises:
        InvalidParameterError: An invalid setting.
    """
    config = AlignmentSettings(**settings)  # type: ignore[arg-type]
    batch = PaddedDemonstrations.from_arrays(list(demos_t), list(demos_y))
    return align_batch(batch, basis, config)


def align_batch(
    batch: PaddedDemonstrations, basis: GaussianBasis, settings: AlignmentSettings
) -> AlignmentResult:
    """:func:`align_demonstrations` on padded demonstrations with checked settings."""
    objective = AlignmentObjective(
        batch, basis, settings.variant, settings.fit_weight, settings.ridge, settings.n_grid,
        settings.ignore_offsets,
    )  # fmt: skip
    bounds = WindowBounds(batch, settings.min_duration)
    criterion = HeldOutCriterion(batch, basis, settings.ridge, batch.noise_floor())
    alphas = shrinkage_options(
        settings.shrinkage, len(batch.counts), basis.n_basis * batch.y.shape[2]
    )
    log_scale = float(np.log(batch.scale))
    classic = classic_state(batch)
    classic_eval = objective.evaluate(classic)
    n = len(batch.counts)
    kept = np.ones(n, bool)
    fitted = objective.fit(classic)
    candidates = [score_candidate(criterion, classic, "classic", kept, alphas, log_scale, fitted)]
    states = [classic]
    histories = [np.array([classic_eval.cost(settings.fit_weight).mean()])]
    shapes = checked_shape(settings.shape)
    cap = iteration_cap(settings.max_iter, len(shapes))
    with _progress(settings, cap) as bar:
        budget = IterationBudget(cap, bar)
        for k, (a, b) in enumerate(shapes):
            share = budget.share(len(shapes) - k)
            start = _start(objective, bounds, a, b)
            aligned, history = align_windows(objective, bounds, start, share, settings.tol)
            for state, candidate in _per_demo_options(criterion, objective, aligned, alphas):
                candidates.append(candidate)
                states.append(state)
                histories.append(np.array(history))
    selection = Selection.of(tuple(candidates), criterion.n_folds)
    chosen = selection.chosen
    return _result(objective, selection, states[chosen], classic_eval, histories[chosen], budget)


@contextmanager
def _progress(settings: AlignmentSettings, total: int) -> Iterator[Callable[[], object] | None]:
    """A tqdm bar over the iterations when asked (its update, else None)."""
    if not settings.progress:
        yield None
        return
    from tqdm.auto import tqdm

    with tqdm(total=total, desc="aligning", leave=False) as bar:
        yield bar.update


def _start(
    objective: AlignmentObjective, bounds: WindowBounds, a: float, b: float
) -> AlignmentState:
    """The better start by the alignment objective (an optimiser's start, not a fit's choice).

    The windows over the recordings, or windows placed where each recording's progress crosses
    10 % and 90 %.
    """
    window = classic_state(objective.batch)
    window.a[:], window.b[:] = a, b
    detected = bounds.project(
        detected_state(objective.batch, a, b, level=0.1), np.zeros((len(window.a), 2))
    )
    fw = objective.fit_weight
    if objective.evaluate(detected).cost(fw).mean() < objective.evaluate(window).cost(fw).mean():
        return detected
    return window


def _per_demo_options(
    criterion: HeldOutCriterion,
    objective: AlignmentObjective,
    aligned: AlignmentState,
    alphas: np.ndarray | str,
) -> list[tuple[AlignmentState, Candidate]]:
    """The aligned profiles, then those that alignment does not help over their recordings.

    A demonstration that, held out, is explained better over its own recording (with the set's
    shape) than with its timing fitted keeps its recording's window in the next option; until
    that set of demonstrations stops changing, at most three options.
    """
    batch = objective.batch
    log_scale = float(np.log(batch.scale))
    a, b = float(aligned.a[0]), float(aligned.b[0])
    window = classic_state(batch)
    window.a[:], window.b[:] = a, b
    kept = np.zeros(len(batch.counts), dtype=bool)
    out: list[tuple[AlignmentState, Candidate]] = []
    for _ in range(_ROUNDS):
        state = aligned.copy()
        for name in ("onset", "end"):
            getattr(state, name)[kept] = getattr(window, name)[kept]
        label = f"aligned ({a:g}, {b:g})" + (f", {kept.sum()} kept classic" if kept.any() else "")
        fitted = objective.fit(state)
        candidate = score_candidate(criterion, state, label, kept.copy(), alphas, log_scale, fitted)
        out.append((state, candidate))
        worse = candidate.held_out_window > candidate.held_out_fitted
        if np.array_equal(worse, kept):
            break
        kept = worse
    return out


def _result(
    objective: AlignmentObjective,
    selection: Selection,
    state: AlignmentState,
    classic: Evaluation,
    history: np.ndarray,
    budget: IterationBudget,
) -> AlignmentResult:
    """The result of the chosen option (``classic``: the classic profiles' evaluation)."""
    scale2 = objective.batch.scale**2
    evaluation = objective.evaluate(state)
    fw = objective.fit_weight
    chosen = selection.best
    profiles, t_ref = state.profiles()
    return AlignmentResult(
        profiles=profiles,
        shape=chosen.shape,
        t_ref=t_ref,
        cost=float(evaluation.cost(fw).mean()) * scale2,
        classic_cost=float(classic.cost(fw).mean()) * scale2,
        residuals=evaluation.fit_cost * scale2,
        classic_residuals=classic.fit_cost * scale2,
        kept_classic=chosen.kept_classic,
        reasons=reasons(chosen),
        selection=selection,
        n_iter=budget.used,
        history=history * scale2,
    )


def alignment_cost(
    demos_t: Sequence[np.ndarray],
    demos_y: Sequence[np.ndarray],
    profiles: Sequence[BetaPhase],
    basis: GaussianBasis,
    *,
    variant: str = "samples",
    fit_weight: float = 1.0,
    ridge: float = 1e-6,
    n_grid: int = 100,
    ignore_offsets: bool = True,
) -> float:
    """The alignment objective of a set of profiles (mean over demonstrations).

    Args:
        demos_t: Times of each demonstration, shapes (n_steps_i,), in [s].
        demos_y: Samples of each demonstration, shapes (n_steps_i, n_dims).
        profiles: One phase profile per demonstration.
        basis: The features used for the fit term.
        variant: "samples" (Eq. 7 on the resampled demonstrations) or "mp" (on ``Phi w``).
        fit_weight: Weight of the fit residual term (>= 0).
        ridge: Ridge factor of the weight fit.
        n_grid: Number of points of the phase grid.
        ignore_offsets: As in :func:`align_demonstrations`.

    Returns:
        The cost, in squared units of y.
    """
    batch = PaddedDemonstrations.from_arrays(list(demos_t), list(demos_y))
    objective = AlignmentObjective(batch, basis, variant, fit_weight, ridge, n_grid, ignore_offsets)
    state = AlignmentState(
        np.array([p.a for p in profiles]),
        np.array([p.b for p in profiles]),
        np.array([p.delta1 for p in profiles]),
        np.array([p.t_end for p in profiles]),
    )
    return float(objective.evaluate(state).cost(fit_weight).mean()) * batch.scale**2
