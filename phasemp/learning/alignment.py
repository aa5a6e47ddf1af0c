"""Temporal alignment of demonstrations by per-demonstration phase profiles (paper Eq. 6-8).

The paper alternates two steps: the mean of the demonstrations in the phase domain (Eq. 6), and per
demonstration the profile that brings it closest to that mean (Eq. 7). Used alone, that objective
has degenerate optima: a window can shrink onto the part of the movement where all
demonstrations look alike, clipping the rest of the recording at phase 0 or 1, which the distance
in the phase domain never sees. Here the per-demonstration objective is

    cost_i = mean_phase |y_i(t_i(phase)) - ybar(phase)|^2 + fit_weight * mean_t |y_i(t) - Phi W_i|^2

The second term is the residual of the demonstration's own weight fit over all of its samples,
so clipping a moving part of the recording costs what the model loses. Moving every window
together (the set's common timing) is a near-symmetry of the first term, which the paper removes
by fixing the average profile; here the distance term moves the demonstrations only relative to
each other, and the common timing is set by the fit residual alone.

Each step is a damped Gauss-Newton (Levenberg-Marquardt) update of (onset, end) for all
demonstrations at once, with analytic derivatives: the demonstration's time derivative at the
warped times for the first term, the derivative of the ridge fit for the second. The profile's
shape (a, b) can be chosen from the data, and no demonstration ends up fitted worse than by the
classic normalisation (time divided by the demonstration's own duration): where alignment does
not help, the classic profile is kept, and a set whose weights would vary more than under the
classic normalisation keeps the classic profiles throughout.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from phasemp.errors import InvalidParameterError
from phasemp.learning.alignment_objective import (
    AlignmentObjective,
    AlignmentState,
    Linearisation,
    WindowBounds,
    classic_state,
    detected_state,
)
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.phase import BetaPhase
from phasemp.learning.regression import PaddedDemonstrations, WeightFit

__all__ = ["SHAPE_CANDIDATES", "AlignmentResult", "align_demonstrations", "alignment_cost"]

#: Profile shapes (a, b) tried when the data choose the shape.
SHAPE_CANDIDATES: tuple[tuple[float, float], ...] = (
    (1.0, 1.0),
    (1.5, 1.5),
    (2.0, 2.0),
    (3.0, 3.0),
    (2.0, 1.0),
    (1.0, 2.0),
)
_VARIANTS = ("samples", "mp")


@dataclass(frozen=True)
class AlignmentResult:
    """Outcome of :func:`align_demonstrations`.

    Attributes:
        profiles: One phase profile per demonstration, all with the same ``t_ref``.
        shape: The set's profile shape (a, b); demonstrations kept classic have (1, 1).
        t_ref: Reference duration: the mean time at which the movements end, in [s].
        cost: Alignment cost (mean over demonstrations of the objective above), in squared
            units of y.
        classic_cost: The same cost under the classic normalisation.
        residuals: Mean squared fit residual per demonstration, shape (n_demos,).
        classic_residuals: The same under the classic normalisation, shape (n_demos,).
        kept_classic: Demonstrations whose classic profile was kept, shape (n_demos,).
        n_iter: Number of alternation steps taken.
        history: Cost after every alternation step, shape (n_iter + 1,).
    """

    profiles: tuple[BetaPhase, ...]
    shape: tuple[float, float]
    t_ref: float
    cost: float
    classic_cost: float
    residuals: np.ndarray
    classic_residuals: np.ndarray
    kept_classic: np.ndarray
    n_iter: int
    history: np.ndarray

    @property
    def shifts(self) -> np.ndarray:
        """Per-demonstration ``(delta1, delta2)``, shape (n_demos, 2), in [s]."""
        return np.array([[p.delta1, p.delta2] for p in self.profiles])


def _iterate(
    objective: AlignmentObjective,
    bounds: WindowBounds,
    state: AlignmentState,
    max_iter: int,
    tol: float,
    progress: bool,
) -> tuple[AlignmentState, int, list[float]]:
    """Alternate relative alignment and the set's common timing until neither improves.

    The common timing (all onsets, or all ends, moved together) is a near-symmetry of Eq. 7:
    the mean moves along and the distance hardly changes, except that holding a recording's end
    values past its ends makes wider windows look ever closer. It is therefore fixed by the fit
    residual alone, and the distance term only moves the demonstrations relative to each other.
    """
    history = [float(objective.evaluate(state).cost(objective.fit_weight).mean())]
    n_iter = 0
    for _ in range(2):
        state, k, relative = _relative_steps(objective, bounds, state, max_iter, tol, progress)
        state, common = _common_steps(objective, bounds, state, tol)
        n_iter += k
        history.extend(relative[1:])
        history.append(float(objective.evaluate(state).cost(objective.fit_weight).mean()))
        if not common:
            break
    return state, n_iter, history


def _relative_steps(
    objective: AlignmentObjective,
    bounds: WindowBounds,
    state: AlignmentState,
    max_iter: int,
    tol: float,
    progress: bool,
) -> tuple[AlignmentState, int, list[float]]:
    """Alternate the phase-domain mean (Eq. 6) and damped Gauss-Newton steps on Eq. 7.

    The step of every demonstration's (onset, end) is taken with the mean's response to it
    included (the mean eliminated, as in variable projection): the normal matrix is the
    per-demonstration 2x2 blocks of Eq. 7 minus a low-rank coupling through the mean. Without
    the coupling, directions along which many demonstrations move together take hundreds of
    alternations; with it, a few tens. Steps keep the set's mean onset and end fixed.
    """
    fw = objective.fit_weight
    mu = 1e-3
    evaluation = objective.evaluate(state)
    history = [float(evaluation.cost(fw).mean())]
    iterator: Iterable[int] = range(max_iter)
    if progress:
        from tqdm.auto import tqdm

        iterator = tqdm(iterator, desc=f"aligning (a={state.a[0]:g}, b={state.b[0]:g})")
    n_iter, stalled, lin = 0, 0, None
    for _ in iterator:
        n_iter += 1
        if lin is None:
            lin = objective.linearise(state)
        g, H = _coupled_normal_equations(lin)
        diag = np.diag(H) + 1e-12 * (1.0 + np.diag(H).max())
        step = _relative_step(H + mu * np.diag(diag), g)
        trial = bounds.project(state, step)
        trial_eval = objective.evaluate(trial)
        trial_cost = float(trial_eval.cost(fw).mean())
        if trial_cost < history[-1]:
            state, evaluation, lin = trial, trial_eval, None
            mu = max(mu * 0.3, 1e-9)
            history.append(trial_cost)
        else:
            mu = min(mu * 10.0, 1e9)
            history.append(history[-1])
        gain = history[-2] - history[-1]
        stalled = stalled + 1 if gain <= tol * max(history[-2], 1e-300) else 0
        if stalled >= 2 or mu >= 1e9:
            break
    return state, n_iter, history


def _relative_step(H: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Minimiser of ``g.x + x.H x / 2`` over steps that leave the mean onset and end unchanged.

    Solves the saddle-point system ``[[H, C^T], [C, 0]]`` with ``C`` summing the onset and the
    end steps; returns the steps, shape (n_demos, 2).
    """
    n2 = g.shape[0]
    C = np.tile(np.eye(2), n2 // 2)
    kkt = np.block([[H, C.T], [C, np.zeros((2, 2))]])
    rhs = np.concatenate([-g, np.zeros(2)])
    return np.linalg.solve(kkt, rhs)[:n2].reshape(-1, 2)


def _common_steps(
    objective: AlignmentObjective,
    bounds: WindowBounds,
    state: AlignmentState,
    tol: float,
    max_iter: int = 8,
) -> tuple[AlignmentState, bool]:
    """Levenberg-Marquardt on one (onset, end) shift shared by all, minimising the fit residual.

    Returns the new state and whether it moved.
    """
    n = len(state.onset)
    mu, moved = 1e-3, False
    fit = float(objective.fit(state).cost.sum())
    lin = objective.linearise(state, distance=False)
    for _ in range(max_iter):
        JfT = np.swapaxes(lin.J_fit, 1, 2)
        H = (JfT @ lin.J_fit).sum(axis=0)
        g = (JfT @ lin.r_fit[..., None])[..., 0].sum(axis=0)
        step = -np.linalg.solve(H + mu * np.diag(np.diag(H) + 1e-12), g)
        trial = bounds.project(state, np.broadcast_to(step, (n, 2)))
        trial_fit = float(objective.fit(trial).cost.sum())
        if trial_fit < fit:
            gain = fit - trial_fit
            state, fit, moved = trial, trial_fit, True
            mu = max(mu * 0.3, 1e-9)
            if gain <= 1e-3 * fit:
                break
            lin = objective.linearise(state, distance=False)
        else:
            mu *= 10.0
            if mu >= 1e9:
                break
    return state, moved


def _coupled_normal_equations(lin: Linearisation) -> tuple[np.ndarray, np.ndarray]:
    """Gradient (2 n_demos,) and Gauss-Newton matrix (2 n_demos, 2 n_demos) of the mean cost.

    With ``r_i = c_i - mean_j c_j`` the Jacobian of ``r_k`` in demonstration i's parameters is
    ``(delta_ki - 1/n) J_i``, so the normal matrix is ``blockdiag(J_i^T J_i) - B B^T / n`` with
    ``B = [J_1 ... J_n]^T`` (distance term only; the fit term is per demonstration).
    """
    n = lin.J_dist.shape[0]
    JdT = np.swapaxes(lin.J_dist, 1, 2)
    JfT = np.swapaxes(lin.J_fit, 1, 2)
    blocks = JdT @ lin.J_dist + JfT @ lin.J_fit
    g = ((JdT @ lin.r_dist[..., None]) + (JfT @ lin.r_fit[..., None]))[..., 0].ravel()
    B = JdT.reshape(2 * n, -1)
    H = -(B @ B.T) / n
    idx = np.arange(n)
    H.reshape(n, 2, n, 2)[idx, :, idx, :] += blocks
    return g / n, H / n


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
    return float(objective.evaluate(state).cost(fit_weight).mean())


def align_demonstrations(
    demos_t: Sequence[np.ndarray],
    demos_y: Sequence[np.ndarray],
    basis: GaussianBasis,
    *,
    shape: tuple[float, float] | str = (2.0, 2.0),
    variant: str = "samples",
    fit_weight: float = 1.0,
    ridge: float = 1e-6,
    n_grid: int = 100,
    min_duration: float = 0.25,
    ignore_offsets: bool = True,
    max_iter: int = 200,
    tol: float = 1e-6,
    progress: bool = False,
) -> AlignmentResult:
    """Fit one phase profile per demonstration so the set is as alike as its fit allows.

    Args:
        demos_t: Times of each demonstration, shapes (n_steps_i,), in [s], strictly increasing
            (validated by the caller).
        demos_y: Samples of each demonstration, shapes (n_steps_i, n_dims).
        basis: The features of the model.
        shape: The profile's shape (a, b), or "auto" to let the data choose among
            :data:`SHAPE_CANDIDATES`.
        variant: "samples" compares the demonstrations resampled in the phase domain (Eq. 7);
            "mp" compares their projections ``Phi w`` (the paper's MP-projected variant).
        fit_weight: Weight of the fit residual term relative to the distance term (> 0).
        ridge: Ridge factor of the weight fit (dimensionless, >= 0).
        n_grid: Number of points of the phase grid of the distance term.
        min_duration: Floor on each movement's duration, as a fraction of its recording (0, 1].
        ignore_offsets: Compare the demonstrations in the phase domain up to a constant offset
            each (their mean over phase removed). Timing cannot explain an offset, and without
            this a set that differs by offsets (the parabolas of Fig. 2) is warped to hide them.
        max_iter: Most alternation steps per shape.
        tol: Relative decrease of the cost below which a step counts as no progress.
        progress: Show a tqdm progress bar.

    Returns:
        The profiles and what the alignment measured; see :class:`AlignmentResult`.
    """
    if variant not in _VARIANTS:
        raise InvalidParameterError(f"expected variant one of {_VARIANTS}, got {variant!r}")
    if not fit_weight > 0:
        raise InvalidParameterError(f"expected fit_weight > 0, got {fit_weight!r}")
    if not 0 < min_duration <= 1:
        raise InvalidParameterError(f"expected min_duration in (0, 1], got {min_duration!r}")
    candidates = _shape_candidates(shape)
    batch = PaddedDemonstrations.from_arrays(list(demos_t), list(demos_y))
    objective = AlignmentObjective(batch, basis, variant, fit_weight, ridge, n_grid, ignore_offsets)
    bounds = WindowBounds(batch, min_duration)
    classic = classic_state(batch)
    classic_fit = objective.fit(classic)
    classic_cost = objective.evaluate(classic).cost(fit_weight)

    best: tuple[float, AlignmentState, int, list[float], tuple[float, float]] | None = None
    for a, b in candidates:
        start = classic.copy()
        start.a[:], start.b[:] = a, b
        detected = detected_state(batch, a, b, level=0.1)
        detected = bounds.project(detected, np.zeros((len(detected.onset), 2)))
        if (
            objective.evaluate(detected).cost(fit_weight).mean()
            < objective.evaluate(start).cost(fit_weight).mean()
        ):
            start = detected
        state, n_iter, history = _iterate(objective, bounds, start, max_iter, tol, progress)
        if best is None or history[-1] < best[0]:
            best = (history[-1], state, n_iter, history, (a, b))
    assert best is not None
    _, state, n_iter, history, chosen = best

    # Never return a demonstration fitted worse than by the classic normalisation, nor a set
    # whose weights vary more than the classic set's.
    fit = objective.fit(state)
    keep = fit.cost > classic_fit.cost
    for field_name in ("a", "b", "onset", "end"):
        getattr(state, field_name)[keep] = getattr(classic, field_name)[keep]
    fit = objective.fit(state)
    if keep.all() or _weight_spread(fit) > _weight_spread(classic_fit):
        state, fit, keep = classic.copy(), classic_fit, np.ones(len(keep), dtype=bool)
        chosen = (1.0, 1.0)
    cost = objective.evaluate(state).cost(fit_weight)
    profiles, t_ref = state.profiles()
    return AlignmentResult(
        profiles=profiles,
        shape=chosen,
        t_ref=t_ref,
        cost=float(cost.mean()),
        classic_cost=float(classic_cost.mean()),
        residuals=fit.cost,
        classic_residuals=classic_fit.cost,
        kept_classic=keep,
        n_iter=n_iter,
        history=np.array(history),
    )


def _weight_spread(fit: WeightFit) -> float:
    """Trace of the empirical covariance of the weights."""
    return float(np.var(fit.flat_weights(), axis=0, ddof=1).sum())


def _shape_candidates(shape: tuple[float, float] | str) -> tuple[tuple[float, float], ...]:
    if isinstance(shape, str):
        if shape != "auto":
            raise InvalidParameterError(f"expected shape (a, b) or 'auto', got {shape!r}")
        return SHAPE_CANDIDATES
    try:
        a, b = (float(v) for v in shape)
    except (TypeError, ValueError):
        raise InvalidParameterError(f"expected shape (a, b) or 'auto', got {shape!r}") from None
    if not (a > 0 and b > 0 and np.isfinite(a) and np.isfinite(b)):
        raise InvalidParameterError(f"expected a > 0 and b > 0, got a={a}, b={b}")
    return ((a, b),)
