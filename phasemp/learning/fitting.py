"""What :meth:`ProMP.fit <phasemp.learning.promp.ProMP.fit>` computes, on arrays.

docs/design.md, "Fit". The profiles come from the alignment (or the classic normalisation); the
weights from a ridge fit against each demonstration's features (Eq. 4); ``mean_w`` and
``cov_w`` are their empirical moments, ``cov_w`` shrunk as far as the held-out likelihood asks;
``cov_y`` the residuals' variance with a floor. With ``n_basis="auto"`` all of it is done for
every basis size of :data:`N_BASIS_CANDIDATES` and the criterion picks one.

Everything runs on the samples divided by a power of two (:class:`PaddedDemonstrations`) and is
scaled back at the end, so values of 1e80 or 1e-80 fit as well as values near 1.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from phasemp.learning.alignment import AlignmentSettings, align_batch
from phasemp.learning.alignment_result import AlignmentResult
from phasemp.learning.alignment_state import classic_state
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.covariance import ledoit_wolf_intensity, shrinkage_path
from phasemp.learning.held_out import HeldOutCriterion
from phasemp.learning.phase import BetaPhase, LinearPhase, profile_phases
from phasemp.learning.regression import PaddedDemonstrations, fit_weights
from phasemp.learning.selection import Selection, score_candidate, shrinkage_options

__all__ = ["N_BASIS_CANDIDATES", "FitOutcome", "basis_candidates", "fit_arrays"]

N_BASIS_CANDIDATES: tuple[int, ...] = (5, 7, 9, 11, 13, 15)
"""Basis sizes weighed with ``n_basis="auto"``."""


@dataclass(frozen=True)
class FitOutcome:
    """Everything a fit learns, in the data's units (see :class:`ProMP` for the meanings)."""

    basis: GaussianBasis
    profiles: tuple[BetaPhase, ...]
    shape: tuple[float, float]
    t_ref: float
    weights: np.ndarray
    residuals: np.ndarray
    mean_w: np.ndarray
    cov_w: np.ndarray
    shrinkage: float
    cov_y: np.ndarray
    alignment_result: AlignmentResult | None
    selection: Selection | None


def basis_candidates(n_basis: int | str, width: float) -> tuple[GaussianBasis, ...]:
    """The bases a setting stands for; "auto" scales the width with the centres' spacing.

    ``width`` is the width at 9 features; N features get ``width * 8 / (N - 1)``, so every
    candidate overlaps its neighbours as the default does.
    """
    if n_basis == "auto":
        return tuple(GaussianBasis(n, width * 8.0 / (n - 1)) for n in N_BASIS_CANDIDATES)
    return (GaussianBasis(int(n_basis), width),)


def fit_arrays(
    t_list: list[np.ndarray],
    y_list: list[np.ndarray],
    bases: tuple[GaussianBasis, ...],
    settings: AlignmentSettings,
    align: bool,
) -> FitOutcome:
    """Fit a ProMP to validated demonstrations (t (n_i,) in [s], y (n_i, n_dims)).

    Args:
        t_list: Times of each demonstration.
        y_list: Samples of each demonstration.
        bases: The basis candidates (one unless the data choose).
        settings: The alignment and shrinkage settings.
        align: Align the profiles (else the classic normalisation).

    Returns:
        The fitted values.
    """
    batch = PaddedDemonstrations.from_arrays(t_list, y_list)
    options = [_option(batch, basis, settings, align, len(bases) > 1) for basis in bases]
    selection: Selection | None = options[0][1]
    result, basis = options[0][0], bases[0]
    if len(bases) > 1:
        selection = _merged([s for _, s in options if s is not None])
        k = next(i for i, b in enumerate(bases) if b.n_basis == selection.best.n_basis)
        result, basis = options[k][0], bases[k]
    if result is not None:
        result = replace(result, selection=selection) if selection is not None else result
        profiles, t_ref = result.profiles, result.t_ref
    else:
        t_ref = float(np.mean([t[-1] for t in t_list]))
        profiles = tuple(LinearPhase(t[0], t[-1], t_ref) for t in t_list)
    shape = (float(profiles[0].a), float(profiles[0].b))
    return _moments(batch, basis, settings, profiles, shape, t_ref, result, selection)


def _option(
    batch: PaddedDemonstrations,
    basis: GaussianBasis,
    settings: AlignmentSettings,
    align: bool,
    choosing_basis: bool,
) -> tuple[AlignmentResult | None, Selection | None]:
    """The alignment for one basis, or the classic profiles' score (None if nothing to choose)."""
    if align:
        result = align_batch(batch, basis, settings)
        return result, result.selection
    if settings.shrinkage != "auto" and not choosing_basis:
        return None, None
    criterion = HeldOutCriterion(batch, basis, settings.ridge, batch.noise_floor())
    n = len(batch.counts)
    alphas = shrinkage_options(settings.shrinkage, n, basis.n_basis * batch.y.shape[2])
    candidate = score_candidate(
        criterion, classic_state(batch), "classic", np.ones(n, bool), alphas, np.log(batch.scale)
    )
    return None, Selection.of((candidate,), criterion.n_folds)


def _merged(selections: list[Selection]) -> Selection:
    """One selection of every basis's options, labelled by their basis size."""
    candidates = tuple(
        replace(c, label=f"n_basis={c.n_basis}: {c.label}")
        for s in selections
        for c in s.candidates
    )
    return Selection.of(candidates, selections[0].n_folds)


def _moments(
    batch: PaddedDemonstrations,
    basis: GaussianBasis,
    settings: AlignmentSettings,
    profiles: tuple[BetaPhase, ...],
    shape: tuple[float, float],
    t_ref: float,
    result: AlignmentResult | None,
    selection: Selection | None,
) -> FitOutcome:
    """Weights, their moments and the noise under the chosen profiles."""
    phase = profile_phases(profiles, batch.t)  # padding repeats the last time and phase
    wf = fit_weights(batch, phase, basis, settings.ridge)
    W = wf.flat_weights()
    n, p = W.shape
    X = W - W.mean(axis=0)
    S = X.T @ X / max(n - 1, 1)
    floor = batch.noise_floor()
    alpha, target = _shrinkage(settings.shrinkage, selection, W)
    path = shrinkage_path(S, n, target, basis, batch.y.shape[2], float(floor.min()))
    cov_w = path.covariance(alpha)
    resid = wf.residual[batch.mask]
    noise = np.maximum((resid**2).mean(axis=0), floor)
    s = batch.scale
    return FitOutcome(
        basis=basis,
        profiles=profiles,
        shape=shape,
        t_ref=t_ref,
        weights=W * s,
        residuals=wf.cost * s**2,
        mean_w=W.mean(axis=0) * s,
        cov_w=cov_w * s**2,
        shrinkage=float(alpha),
        cov_y=np.diag(noise) * s**2,
        alignment_result=result,
        selection=selection,
    )


def _shrinkage(
    setting: str | float, selection: Selection | None, W: np.ndarray
) -> tuple[float, str]:
    """The intensity and target of ``cov_w``.

    "auto" takes the criterion's choice, except with two demonstrations: each held-out model
    then has one demonstration and no covariance to weigh intensities with, and two
    demonstrations determine no correlation along the movement, so the target alone is used
    (intensity 1: each phase keeps the spread the two show there).
    """
    if setting == "ledoit-wolf":
        return ledoit_wolf_intensity(W), "identity"
    if setting == "auto":
        return (1.0 if selection is None or len(W) < 3 else selection.best.shrinkage), "trajectory"
    return float(setting), "trajectory"
