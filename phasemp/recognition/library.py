"""A library of labelled ProMPs: movement recognition and phase recognition (paper Section 1).

Movement recognition (Eq. 9; docs/design.md, "Movement recognition"): the likelihood of a sample
under class k is
``p(y_n | k) = sum_j N(y_n; Psi_j mean_w, Psi_j cov_w Psi_j^T + cov_y) p(phase_j | t_n)`` over a
bounded phase grid; samples are independent (the paper's assumption), so the log-likelihood of the
samples so far is the running sum, and the class posterior after each sample is the softmax of
that sum plus the log prior. Phase recognition (Eq. 10, with the garbled denominator
replaced by a normalisation over the grid): ``p(phase_j | y_n) ∝ sum_k p(k | y) N(y_n; ...)
p_k(phase_j | t_n)``. Eq. 11 replaces the integral with the density at a phase estimate
(method "estimate"), and method "filter" (not in the paper) tracks the phase with a forward
filter whose transition is learned from the training profiles
(:mod:`phasemp.recognition.phase_filter`). The library is data: the models, the priors and what
recognition precomputes from them (:class:`~phasemp.recognition.evidence.Evidence`); the
recogniser that owns a recognition's state is
:class:`~phasemp.recognition.stream.RecognitionStream`.

Departures from the paper, for robustness: everything is computed in log space with
log-sum-exp; every density is floored at that of an outlier (``outlier_probability`` times a
uniform density over the classes' range; see
:class:`~phasemp.recognition.observation_model.ObservationModel`), so one sample moves the
log-odds of two classes by a bounded number of nats and a glitch no class explains changes
nothing; the reported class posterior keeps every class within ``max_log_odds`` nats of the
best (no class is ever exactly zero; the running evidence itself is not clipped). NaN entries
of a sample are marginalised; a sample with nothing observed changes nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import InvalidParameterError, NotFittedError, UnknownNameError
from phasemp.learning.promp import ProMP
from phasemp.recognition.evidence import Evidence
from phasemp.recognition.observation_model import ObservationModel
from phasemp.recognition.phase_filter import PhaseFilter
from phasemp.recognition.phase_prior import PhasePrior, half_width_for
from phasemp.recognition.result import PhaseEstimateFunction, RecognitionResult
from phasemp.recognition.stream import RecognitionStream
from phasemp.threads import one_blas_thread

__all__ = ["MovementLibrary"]

_WINDOW_TOLERANCE = 1e-9  # nats per sample left out of the integral by its grid windows


class MovementLibrary:
    """Labelled, fitted ProMPs of the same dimension, with what recognition precomputes.

    Args:
        models: Label -> fitted ProMP, or a sequence of (label, ProMP) pairs (at least one; all
            with the same ``n_dims_``).
        priors: Prior probability of each class: label -> weight or a sequence in the models'
            order, each > 0; normalised to sum to 1. ``None`` is uniform.
        phase_grid: Number of grid phases from 0 to 1 (>= 2), or the increasing grid itself,
            shape (n_phase,), in [0, 1].
        outlier_probability: Probability that a sample is an outlier (a sensor glitch), in
            [0, 1): every density is floored at this times a uniform density over a box that
            holds every class's mean +- 5 standard deviations; 0 turns the floor off.
        max_log_odds: The reported posterior of a class is at least ``exp(-max_log_odds)``
            times the best class's, in nats, in (0, 700].

    Attributes:
        labels: Class labels, length n_classes.
        models: The ProMPs, in the labels' order.
        priors: Class priors, shape (n_classes,), summing to 1.
        log_prior: Their logs, shape (n_classes,).
        phase_grid: shape (n_phase,), in [0, 1].
        means: ``Psi_j mean_w`` per class and grid phase, shape (n_classes, n_phase, n_dims).
        chol: Cholesky factors of ``Psi_j cov_w Psi_j^T + cov_y``, shape (n_classes, n_phase,
            n_dims, n_dims).
        evidence: What recognition precomputes: the per-sample densities
            (``evidence.observation``), the phase filters of method "filter"
            (``evidence.phase_filter``), the priors and the floors.
    """

    def __init__(
        self,
        models: Mapping[str, ProMP] | Sequence[tuple[str, ProMP]],
        priors: Mapping[str, float] | Sequence[float] | None = None,
        phase_grid: int | ArrayLike = 101,
        *,
        outlier_probability: float = 1e-3,
        max_log_odds: float = 600.0,
    ) -> None:
        pairs = list(models.items()) if isinstance(models, Mapping) else list(models)
        if not pairs:
            raise InvalidParameterError("expected at least one model in the library, got none")
        self.labels = tuple(str(label) for label, _ in pairs)
        self.models = tuple(model for _, model in pairs)
        _check_models(self.labels, self.models)
        self.priors = _checked_priors(priors, self.labels)
        self.log_prior = np.log(self.priors)
        self.phase_grid = _checked_grid(phase_grid)
        if not 0.0 <= outlier_probability < 1.0:
            raise InvalidParameterError(
                f"expected outlier_probability in [0, 1), got {outlier_probability!r}"
            )
        if not 0 < max_log_odds <= 700:
            raise InvalidParameterError(f"expected max_log_odds in (0, 700], got {max_log_odds!r}")
        grids = np.broadcast_to(self.phase_grid, (len(self.models), len(self.phase_grid)))
        observation = ObservationModel(self.models, grids, float(outlier_probability))
        width = half_width_for(observation.max_sample_log_odds, _WINDOW_TOLERANCE)
        dists = [m.phase_distribution_ for m in self.models]
        self.evidence = Evidence(
            labels=self.labels,
            log_prior=self.log_prior,
            phase_grid=self.phase_grid,
            observation=observation,
            phase_prior=PhasePrior(dists, self.phase_grid, width),
            phase_filter=PhaseFilter(
                self.models,
                outlier_probability=float(outlier_probability),
                outlier_box=observation.outlier_box,
                out_of_race=float(max_log_odds),
            ),
            max_log_odds=float(max_log_odds),
        )
        self.means = observation.means
        self.chol = observation.chol

    @classmethod
    @one_blas_thread
    def fit(
        cls,
        demos_by_label: Mapping[str, Sequence[object]],
        *,
        align: bool = True,
        priors: Mapping[str, float] | Sequence[float] | None = None,
        phase_grid: int | ArrayLike = 101,
        **promp_kwargs: object,
    ) -> MovementLibrary:
        """Fit one ProMP per label and collect them.

        Args:
            demos_by_label: Label -> demonstrations of that class (as for :meth:`ProMP.fit`).
            align: Fit per-demonstration phase profiles (Eq. 6-8).
            priors: As for the constructor.
            phase_grid: As for the constructor.
            **promp_kwargs: Settings of every :class:`ProMP` (n_basis, width, shape, ...).

        Returns:
            The library.
        """
        models = [
            (label, ProMP(**promp_kwargs).fit(demos, align=align))  # type: ignore[arg-type]
            for label, demos in demos_by_label.items()
        ]
        return cls(models, priors=priors, phase_grid=phase_grid)

    @property
    def n_classes(self) -> int:
        """Number of classes."""
        return len(self.labels)

    @property
    def n_dims(self) -> int:
        """Number of dimensions of every model."""
        return int(self.models[0].n_dims_)

    def model(self, label: str) -> ProMP:
        """The ProMP of a class.

        Raises:
            UnknownNameError: An unknown label (the message lists the labels).
        """
        if label not in self.labels:
            raise UnknownNameError(
                f"class {label!r} not in the library; classes are: {', '.join(self.labels)}"
            )
        return self.models[self.labels.index(label)]

    def stream(
        self,
        method: str = "integral",
        phase_estimate: PhaseEstimateFunction | None = None,
        *,
        t0: float | None = None,
        phase_posteriors: bool = False,
    ) -> RecognitionStream:
        """A recogniser that takes in one sample at a time (the same numbers as recognize).

        Args:
            method: "integral", "estimate" or "filter" (see :meth:`recognize`).
            phase_estimate: For "estimate": a causal estimator (t, y) -> phase called with all
                samples so far (their times since t0), or ``None`` to pass ``phase`` to each
                update.
            t0: The clock origin, in [s] (see :meth:`recognize`); default: the first sample's
                time.
            phase_posteriors: Also compute the phase posteriors on the grid.

        Returns:
            A new :class:`RecognitionStream`.

        Raises:
            UnknownNameError: An unknown method.
        """
        return RecognitionStream(
            self.evidence, method, phase_estimate, t0=t0, phase_posteriors=phase_posteriors
        )

    @one_blas_thread
    def recognize(
        self,
        t: ArrayLike,
        y: ArrayLike,
        method: str = "integral",
        phase_estimate: ArrayLike | PhaseEstimateFunction | None = None,
        *,
        t0: float | None = None,
        phase_posteriors: bool = False,
    ) -> RecognitionResult:
        """Class and phase posteriors after every sample of an observed trajectory.

        Args:
            t: Times, shape (n_steps,), in [s], strictly increasing, on any clock (see t0).
            y: Samples, shape (n_steps, n_dims); NaN entries are missing (marginalised).
            method: "integral" integrates each sample's likelihood over p(phase | t) (Eq. 9-10);
                "estimate" evaluates it at a phase estimate (Eq. 11); "filter" weighs
                hypotheses of the movement's onset and rate learned from the training profiles,
                under each of which the phase is known at every time
                (:mod:`phasemp.recognition.phase_filter`).
            phase_estimate: For "estimate": phases, shape (n_steps,), in [0, 1] (NaN or inf:
                none, the sample falls back to the integral), or a causal estimator
                (t, y) -> phase (given the times since t0).
            t0: The time at which the recording starts in the sense of the training recordings
                (their ``t = 0``, e.g. the go signal), in [s] on the clock of ``t``; default:
                ``t[0]``. "integral" and "estimate" assume the timing after t0 is that of the
                training recordings; "filter" only that the onset comes after t0 as the
                training onsets did, waiting at phase 0 for as long as the samples rest.
            phase_posteriors: Also compute the per-class phase posteriors on the grid, their
                mixture and its MAP (otherwise only means and deviations of the phase).

        Returns:
            The posteriors; see :class:`RecognitionResult` for the shapes.

        Raises:
            UnknownNameError: An unknown method.
            InvalidDemonstrationError: t not strictly increasing, y of the wrong shape.
            InvalidParameterError: Missing or malformed phase estimates, or estimates outside
                [0, 1].
        """
        stream = self.stream(
            method,
            phase_estimate if callable(phase_estimate) else None,
            t0=t0,
            phase_posteriors=phase_posteriors,
        )
        if callable(phase_estimate):
            return stream.extend(t, y)
        return stream.extend(t, y, phase_estimate)

    def __repr__(self) -> str:
        return (
            f"MovementLibrary(labels={list(self.labels)}, n_dims={self.n_dims}, "
            f"n_phase={len(self.phase_grid)})"
        )


def _check_models(labels: tuple[str, ...], models: tuple[ProMP, ...]) -> None:
    if len(set(labels)) != len(labels):
        dup = next(label for label in labels if labels.count(label) > 1)
        raise InvalidParameterError(f"expected distinct labels, got {dup!r} twice")
    for label, model in zip(labels, models, strict=True):
        if not isinstance(model, ProMP):
            raise InvalidParameterError(
                f"expected a ProMP for class {label!r}, got {type(model).__name__}"
            )
        if not hasattr(model, "mean_w_"):
            raise NotFittedError(f"the ProMP of class {label!r} is not fitted; call fit first")
        for name in ("mean_w_", "cov_w_", "cov_y_"):
            if not np.all(np.isfinite(getattr(model, name))):
                raise InvalidParameterError(
                    f"expected finite {name} in the ProMP of class {label!r}, got NaN or inf"
                )
    first = models[0].n_dims_
    for label, model in zip(labels, models, strict=True):
        if model.n_dims_ != first:
            raise InvalidParameterError(
                f"expected every model to have {first} dimensions like {labels[0]!r}, "
                f"got {model.n_dims_} in {label!r}"
            )


def _checked_priors(
    priors: Mapping[str, float] | Sequence[float] | None, labels: tuple[str, ...]
) -> np.ndarray:
    if priors is None:
        return np.full(len(labels), 1.0 / len(labels))
    if isinstance(priors, Mapping):
        unknown = set(priors) - set(labels)
        if unknown or len(priors) != len(labels):
            raise InvalidParameterError(
                f"expected a prior for each of {list(labels)}, got {sorted(priors)}"
            )
        values = np.array([priors[label] for label in labels], dtype=float)
    else:
        values = np.asarray(priors, dtype=float)
    if values.shape != (len(labels),) or not np.all(np.isfinite(values) & (values > 0)):
        raise InvalidParameterError(
            f"expected {len(labels)} finite priors > 0, got {np.asarray(priors).tolist()}"
        )
    return np.asarray(values / values.sum())


def _checked_grid(phase_grid: int | ArrayLike) -> np.ndarray:
    if isinstance(phase_grid, int | np.integer) and not isinstance(phase_grid, bool):
        if phase_grid < 2:
            raise InvalidParameterError(f"expected phase_grid >= 2 points, got {phase_grid}")
        return np.linspace(0.0, 1.0, int(phase_grid))
    grid = np.asarray(phase_grid, dtype=float)
    if grid.ndim != 1 or grid.size < 2 or np.any(np.diff(grid) <= 0) or grid[0] < 0 or grid[-1] > 1:
        raise InvalidParameterError(
            "expected phase_grid an integer >= 2 or an increasing array of shape (n_phase,) "
            f"in [0, 1], got {np.asarray(phase_grid)!r}"
        )
    return grid
