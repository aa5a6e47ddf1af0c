"""Recognition of a movement and its phase, sample by sample (paper Eq. 9-11).

:class:`RecognitionStream` is the one implementation of recognition (docs/design.md, "Movement
recognition" and "Phase recognition"), and it owns its state (the running evidence, the timing
filter's posterior, the clock origin, the phase estimator's window):
:meth:`MovementLibrary.recognize <phasemp.recognition.library.MovementLibrary.recognize>` feeds
a whole trajectory to a new stream in one vectorised call, :meth:`RecognitionStream.update`
feeds one sample; both run the same code for each sample's terms (``_terms``), the class
posterior and the commit, so they give the same numbers; an update does the rest of it on the
one row, with floats where the vectorised code would make arrays of one element (30 classes,
integral: 77-85 us an update against 90-104 us when it went through the run's code, same-run
alternation on a shared machine). The per-sample terms come from the library's precomputed
:class:`~phasemp.recognition.evidence.Evidence`; what an estimator is shown, from
:class:`~phasemp.recognition.estimator_feed.EstimatorFeed`.

An update is all or nothing: bad input, or an estimator that raises or returns the wrong
shape, raises before anything of the stream changes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from phasemp.demonstration import check_times
from phasemp.errors import InvalidDemonstrationError, InvalidParameterError, UnknownNameError
from phasemp.recognition.estimator_feed import EstimatorFeed
from phasemp.recognition.evidence import Evidence, Terms
from phasemp.recognition.filter_state import FilterState
from phasemp.recognition.result import (
    METHODS,
    PhaseEstimateFunction,
    RecognitionResult,
    StreamUpdate,
)

__all__ = ["RecognitionStream"]


class _Step(NamedTuple):
    """What one run of samples produced."""

    t: np.ndarray  # (n,) [s], the caller's clock
    log_evidence: np.ndarray  # (n, K) running log-likelihood plus log prior
    moments: np.ndarray  # (n, K, 2)
    class_posterior: np.ndarray  # (n, K)
    phase_mean: np.ndarray  # (n,)
    phase_std: np.ndarray  # (n,)
    class_phase: np.ndarray | None  # (n, K, n_phase)
    phase_posterior: np.ndarray | None  # (n, n_phase)


class _OneSample(NamedTuple):
    """What one update produced, made into a :class:`_Step` only when asked for."""

    t: float  # [s], the caller's clock
    log_evidence: np.ndarray  # (K,)
    class_posterior: np.ndarray  # (K,)
    phase_mean: float
    phase_std: float
    terms: Terms

    def step(self) -> _Step:
        """As a run of one sample."""
        post, terms = self.class_posterior[None], self.terms
        return _Step(
            np.array([self.t]),
            self.log_evidence[None],
            terms.moments,
            post,
            np.array([self.phase_mean]),
            np.array([self.phase_std]),
            terms.grid_posterior,
            _mixed_grid(terms.grid_posterior, post),
        )


class RecognitionStream:
    """Online movement and phase recognition; create with :meth:`MovementLibrary.stream`.

    Args:
        evidence: The library's precomputed per-sample terms.
        method: "integral" (Eq. 9-10), "estimate" (Eq. 11) or "filter" (the timing filter of
            :mod:`phasemp.recognition.phase_filter`).
        phase_estimate: For "estimate": a causal :data:`PhaseEstimateFunction` (such as a
            fitted :class:`~phasemp.recognition.phase_estimator.PhaseEstimator`) called with all
            samples seen so far, their times since ``t0`` (only the last
            ``phase_estimate.window`` of them if it has an integer attribute ``window``: it
            must then look no further back; for one new sample its ``estimate_latest(t, y) ->
            float``, if it has one; both read once, here; the arrays it is given are read-only
            views, see :mod:`~phasemp.recognition.estimator_feed`), or ``None`` to pass
            ``phase`` to every :meth:`update`.
        t0: The time, on the stream's clock, at which the recording starts in the sense of the
            training recordings (their ``t = 0``, e.g. the go signal), in [s]; default: the
            time of the first sample. Every method reads times as ``t - t0``: "integral" and
            "estimate" assume the movement's timing after t0 is that of the training
            recordings; "filter" only that its onset comes after t0 as the training onsets
            did, and keeps waiting at phase 0 as long as the samples rest.
        phase_posteriors: Also compute the per-class phase posteriors on the grid (and the MAP
            phase) of every sample; off, only their means and deviations are computed.
    """

    def __init__(
        self,
        evidence: Evidence,
        method: str = "integral",
        phase_estimate: PhaseEstimateFunction | None = None,
        *,
        t0: float | None = None,
        phase_posteriors: bool = False,
    ) -> None:
        if method not in METHODS:
            raise UnknownNameError(
                f"unknown recognition method {method!r}; methods are: {', '.join(METHODS)}"
            )
        if phase_estimate is not None and not callable(phase_estimate):
            raise InvalidParameterError(
                "expected phase_estimate a callable (t, y) -> phase for a stream, got "
                f"{type(phase_estimate).__name__}; pass per-sample estimates as update(phase=...)"
            )
        self.evidence = evidence
        self.method = method
        self.phase_estimate = phase_estimate
        self.phase_posteriors = bool(phase_posteriors)
        self._t0 = None if t0 is None else _finite_time(t0, "t0")
        self._cum = evidence.log_prior.copy()
        self._least_log_odds = -evidence.max_log_odds
        self._filter: FilterState = evidence.phase_filter.initial_state()
        self._t_last: float | None = None
        self._n_samples = 0
        self._n_dims = evidence.n_dims
        self._feed = None if phase_estimate is None else EstimatorFeed(phase_estimate, self._n_dims)
        self._last: _Step | _OneSample | None = None

    @property
    def labels(self) -> tuple[str, ...]:
        """Class labels, length n_classes."""
        return self.evidence.labels

    @property
    def n_samples(self) -> int:
        """Number of samples seen."""
        return self._n_samples

    @property
    def t0(self) -> float | None:
        """The clock origin in [s] (None before the first sample when not given)."""
        return self._t0

    @property
    def last(self) -> RecognitionResult | None:
        """The posteriors after the latest sample (None before any), copies of the stream's."""
        if self._last is None:
            return None
        last = self._last.step() if isinstance(self._last, _OneSample) else self._last
        return self._result(_Step._make(None if a is None else a[-1:].copy() for a in last))

    def update(self, t: float, y: ArrayLike, phase: float | None = None) -> StreamUpdate:
        """Take in one sample.

        Args:
            t: Its time, in [s], later than the previous sample's.
            y: The sample, shape (n_dims,); NaN entries are missing (marginalised).
            phase: Its phase estimate, in [0, 1] (NaN or inf: none), for method "estimate"
                without an estimator.

        Returns:
            The class posterior, shape (n_classes,), and the phase's posterior mean and
            standard deviation.

        Raises:
            InvalidDemonstrationError: A time that is not a number after the previous one, a
                sample of the wrong shape or with an infinite entry.
            InvalidParameterError: A phase that is not a number in [0, 1].
        """
        t_f = _finite_time(t, "t")
        if self._t_last is not None and t_f <= self._t_last:
            raise InvalidDemonstrationError(
                f"expected a time after the previous sample's t = {self._t_last}, got {t_f}"
            )
        y_row, any_missing, none_seen = self._one_sample(y)
        est = None
        if phase is not None:
            est = _as_floats(phase, "phase", InvalidParameterError).reshape(-1)
            if est.shape != (1,):
                raise InvalidParameterError(f"expected one phase estimate, got {phase!r}")
        t0 = t_f if self._t0 is None else self._t0
        since = np.array([t_f - t0])
        terms, state, called = self._terms(since, y_row, est, any_missing, none_seen)
        cum = terms.increment[0] + self._cum
        post = self._posterior(cum)
        first, second = np.add.reduce(terms.moments[0] * post[:, None], axis=0).tolist()
        mean, std = min(max(first, 0.0), 1.0), math.sqrt(max(second - first * first, 0.0))
        self._commit(t0, state, called, t_f, 1, cum)
        self._last = _OneSample(t_f, cum, post, mean, std, terms)  # a _Step when asked for
        return StreamUpdate(post, mean, std)

    def _one_sample(self, y: ArrayLike) -> tuple[np.ndarray, bool, np.ndarray | None]:
        """One sample checked, as a row (1, n_dims), with what is missing (see :meth:`_terms`).

        Its values are checked as floats, without array calls (n_dims is small).
        """
        y_arr = _as_floats(y, "y", InvalidDemonstrationError)
        if y_arr.shape != (self._n_dims,):
            raise InvalidDemonstrationError(
                f"expected one sample y of shape ({self._n_dims},), got shape {y_arr.shape}"
            )
        values = y_arr.tolist()
        if math.inf in values or -math.inf in values:
            raise InvalidDemonstrationError(
                f"expected finite y (NaN for a missing value), got {values}"
            )
        nan = [v != v for v in values]
        if True not in nan:
            return y_arr[None, :], False, None
        return y_arr[None, :], True, np.array([False not in nan])

    def extend(
        self, t: ArrayLike, y: ArrayLike, phase: ArrayLike | None = None
    ) -> RecognitionResult:
        """Take in a run of samples at once (vectorised over the samples).

        Args:
            t: Times, shape (n_steps,), in [s], strictly increasing, after the previous sample.
            y: Samples, shape (n_steps, n_dims); NaN entries are missing (marginalised).
            phase: Phase estimates, shape (n_steps,), in [0, 1] (NaN or inf: none, the sample
                falls back to the integral), for method "estimate" without an estimator.

        Returns:
            The posteriors after each of these samples.

        Raises:
            InvalidDemonstrationError: Times that are not strictly increasing numbers after the
                previous sample, samples of the wrong shape or with infinite entries.
            InvalidParameterError: Estimates that are not numbers in [0, 1] or of the wrong
                shape.
        """
        t_arr, y_arr = self._checked(t, y)
        est = None
        if phase is not None:
            est = np.atleast_1d(_as_floats(phase, "phase", InvalidParameterError))
            if est.shape != t_arr.shape:
                raise InvalidParameterError(
                    f"expected phase estimates of shape {t_arr.shape}, got shape {est.shape}"
                )
        missing = np.isnan(y_arr)
        any_missing = bool(np.logical_or.reduce(missing, axis=None))
        none_seen = np.logical_and.reduce(missing, axis=1) if any_missing else None
        return self._result(self._step(t_arr, y_arr, est, any_missing, none_seen))

    def _step(
        self,
        t: np.ndarray,
        y: np.ndarray,
        est: np.ndarray | None,
        any_missing: bool,
        none_seen: np.ndarray | None,
    ) -> _Step:
        """A run of samples (inputs checked): the running sums, posteriors, mixed moments."""
        t0 = float(t[0]) if self._t0 is None else self._t0
        terms, state, called = self._terms(t - t0, y, est, any_missing, none_seen)
        cum = terms.increment.copy()
        cum[0] += self._cum
        np.add.accumulate(cum, axis=0, out=cum)
        post = self._posterior(cum)
        mixed = np.add.reduce(terms.moments * post[..., None], axis=1)  # (n, 2)
        mean = np.minimum(np.maximum(mixed[:, 0], 0.0), 1.0)
        std = np.sqrt(np.maximum(mixed[:, 1] - mixed[:, 0] ** 2, 0.0))
        phase_post = _mixed_grid(terms.grid_posterior, post)
        step = _Step(t, cum, terms.moments, post, mean, std, terms.grid_posterior, phase_post)
        self._commit(t0, state, called, float(t[-1]), len(t), cum[-1].copy())
        self._last = step
        return step

    def _terms(
        self,
        since: np.ndarray,
        y: np.ndarray,
        est: np.ndarray | None,
        any_missing: bool,
        none_seen: np.ndarray | None,
    ) -> tuple[Terms, FilterState, bool]:
        """The shared code of update and extend: each sample's terms; changes nothing.

        Args:
            since: Times since t0, shape (n,), in [s].
            y: Samples, shape (n, n_dims), checked.
            est: Phase estimates given, shape (n,), or None.
            any_missing: Whether y holds a NaN.
            none_seen: Which samples have nothing observed, shape (n,) (None: none missing).

        Returns:
            The terms, the filter's new state, whether the estimator was shown the samples.
        """
        est, called = self._estimates(since, y, est)
        ev, grid = self.evidence, self.phase_posteriors
        state = self._filter
        if self.method == "filter":
            out = ev.phase_filter.run(state, since, y, any_missing, ev.phase_grid if grid else None)
            terms, state = Terms(out.increment, out.moments, out.grid_posterior), out.state
        elif est is None:
            terms = ev.integral(since, y, any_missing, grid)
        else:
            terms = ev.at_estimates(since, y, est, any_missing, grid)
        if none_seen is not None:
            terms.increment[none_seen] = 0.0  # nothing observed: the sample changes nothing
        return terms, state, called

    def _commit(
        self, t0: float, state: FilterState, called: bool, t_last: float, n: int, cum: np.ndarray
    ) -> None:
        """Take in what a run of n samples computed (nothing before this changed the stream)."""
        self._t0, self._filter, self._cum = t0, state, cum
        if called:
            self._feed.commit(n)  # type: ignore[union-attr]
        self._t_last = t_last
        self._n_samples += n

    def _posterior(self, cum: np.ndarray) -> np.ndarray:
        """Class posteriors from running evidence (..., n_classes), floored at max_log_odds."""
        odds = cum - np.maximum.reduce(cum, axis=-1, keepdims=True)
        post = np.exp(np.maximum(odds, self._least_log_odds, out=odds), out=odds)
        post /= np.add.reduce(post, axis=-1, keepdims=True)
        return post

    def _result(self, step: _Step) -> RecognitionResult:
        grid = self.evidence.phase_grid
        phase_map = None
        if step.phase_posterior is not None:
            phase_map = grid[np.argmax(step.phase_posterior, axis=1)]
        return RecognitionResult(
            labels=self.evidence.labels,
            t=step.t,
            phase_grid=grid,
            log_evidence=step.log_evidence,
            class_posterior=step.class_posterior,
            class_phase_moments=step.moments,
            phase_mean=step.phase_mean,
            phase_std=step.phase_std,
            class_phase_posterior=step.class_phase,
            phase_posterior=step.phase_posterior,
            phase_map=phase_map,
        )

    # ------------------------------------------------------------------ input checks
    def _checked(self, t: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        t_arr = np.atleast_1d(_as_floats(t, "t", InvalidDemonstrationError))
        y_arr = _as_floats(y, "y", InvalidDemonstrationError)
        d = self.evidence.n_dims
        if t_arr.ndim != 1 or len(t_arr) == 0:
            raise InvalidDemonstrationError(
                f"expected t of shape (n_steps,) with n_steps >= 1, got shape {t_arr.shape}"
            )
        if y_arr.shape != (len(t_arr), d):
            raise InvalidDemonstrationError(
                f"expected y of shape ({len(t_arr)}, {d}) for {len(t_arr)} times and a library "
                f"of {d} dimensions, got shape {y_arr.shape}"
            )
        check_times(t_arr)
        if np.any(np.isinf(y_arr)):
            row, col = np.argwhere(np.isinf(y_arr))[0]
            raise InvalidDemonstrationError(
                f"expected finite y (NaN for a missing value), got {y_arr[row, col]} at sample "
                f"{row}, dimension {col}"
            )
        if self._t_last is not None and t_arr[0] <= self._t_last:
            raise InvalidDemonstrationError(
                f"expected a time after the previous sample's t = {self._t_last}, got {t_arr[0]}"
            )
        return t_arr, y_arr

    def _estimates(
        self, since: np.ndarray, y: np.ndarray, est: np.ndarray | None
    ) -> tuple[np.ndarray | None, bool]:
        """The estimates of the new samples (checked), and whether the estimator was called."""
        if self.method != "estimate":
            if est is not None:
                raise InvalidParameterError(
                    f"phase estimates are used by method 'estimate' only, not {self.method!r}"
                )
            return None, False
        called = est is None
        if est is None:
            if self._feed is None:
                raise InvalidParameterError(
                    "method 'estimate' needs phase estimates: give phase_estimate (an array of "
                    "shape (n_steps,) or a callable (t, y) -> phase), or pass phase= to update"
                )
            est = self._feed.phases(since, y)
        _check_estimates(est)
        return est, called


def _mixed_grid(class_phase: np.ndarray | None, post: np.ndarray) -> np.ndarray | None:
    """The phase posterior on the grid (n, n_phase): the classes' mixed by ``post`` (n, K)."""
    if class_phase is None:
        return None
    mixed = np.add.reduce(class_phase * post[..., None], axis=1)
    mixed /= np.add.reduce(mixed, axis=1, keepdims=True)
    return mixed


def _check_estimates(est: np.ndarray) -> None:
    """Finite estimates must lie in [0, 1]; NaN and inf mean "no estimate"."""
    if len(est) == 1:  # a stream's update: one comparison, no arrays
        value = float(est[0])
        if not math.isfinite(value) or 0.0 <= value <= 1.0:
            return
    bad = np.isfinite(est) & ~((est >= 0.0) & (est <= 1.0))
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise InvalidParameterError(
            f"expected phase estimates in [0, 1] (NaN or inf for none), got {est[i]} at sample {i}"
        )


def _finite_time(value: object, name: str) -> float:
    """A finite time in [s] from a number."""
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidDemonstrationError(f"expected {name} a number in [s], got {value!r}") from None
    if not math.isfinite(out):
        raise InvalidDemonstrationError(f"expected a finite {name}, got {out}")
    return out


def _as_floats(value: object, name: str, error: type[Exception]) -> np.ndarray:
    """``value`` as a float array, or ``error`` saying what came."""
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"expected {name} numbers, got {value!r}") from None
