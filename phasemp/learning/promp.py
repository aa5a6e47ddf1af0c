"""ProMP: a Gaussian over basis-function weights, learned with per-demonstration phase profiles.

Paper Eq. 1-5 (model), Eq. 6-8 (alignment, in :mod:`phasemp.learning.alignment`) and Eq. 12-13
(conditioning, with the covariance update's sign corrected; docs/design.md,
"Conditioning").
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from phasemp.demonstration import validate_demonstrations
from phasemp.errors import (
    InvalidDemonstrationError,
    InvalidParameterError,
    InvalidViaPointError,
    NotFittedError,
    PhasempWarning,
)
from phasemp.io.npz import build_from, read_npz, write_npz
from phasemp.learning.alignment import AlignmentSettings
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.covariance import checked_covariance, covariance_factor
from phasemp.learning.fitting import FitOutcome, basis_candidates, fit_arrays
from phasemp.learning.linear_gaussian import ObservedTrajectories, condition_gaussian
from phasemp.learning.phase import BetaPhase
from phasemp.learning.phase_distribution import PhaseDistribution
from phasemp.learning.promp_arrays import KIND, decode, encode
from phasemp.learning.via_point_rows import via_point_observation
from phasemp.rng import RNG, checked_rng
from phasemp.threads import one_blas_thread
from phasemp.via_points import JointViaPoint, stack_via_points

__all__ = ["ProMP"]


class ProMP:
    """Probabilistic Movement Primitive with phase-aligned learning.

    ``y(t) = Psi(phase(t)) w + eps`` with ``w ~ N(mean_w, cov_w)`` and ``eps ~ N(0, cov_y)``;
    ``Psi(phase) = kron(I_n_dims, Phi(phase))`` so weight vectors are dimension-major. Every
    choice :meth:`fit` makes is made by the held-out log-likelihood of the demonstrations
    (docs/design.md, "Fit").

    Args:
        n_basis: Number of Gaussian features per dimension (>= 2), or "auto" to let the
            criterion choose among :data:`~phasemp.learning.fitting.N_BASIS_CANDIDATES`.
        width: Width (standard deviation) of each feature, in units of phase; with
            ``n_basis="auto"`` the width at 9 features, scaled with the centres' spacing.
        shape: Shape (a, b) of the phase profiles, or "auto" to let the criterion choose it.
        alignment: "samples" (Eq. 7 on the resampled demonstrations) or "mp" (on ``Phi w``).
        fit_weight: Weight of the fit residual in the alignment objective (> 0).
        ridge: Ridge factor of the weight fit (added to ``Phi^T Phi / n_steps``, >= 0).
        min_duration: Floor on each aligned duration, as a fraction of its recording, (0, 1].
        ignore_offsets: Align the demonstrations up to a constant offset each.
        max_iter: Most alignment iterations in all (every trial step of every shape, >= 0);
            None: 300 for each shape weighed (one, or six with ``shape="auto"``).
        min_phase_std: Floor on the deviation of p(phase | t), in units of phase (> 0).
        shrinkage: Shrinkage of ``cov_w`` towards smooth deviations with the demonstrations'
            spread at every phase (:func:`~phasemp.learning.covariance.trajectory_target`):
            "auto" (the intensity the held-out likelihood prefers), "ledoit-wolf" (the
            Ledoit-Wolf intensity, towards the scaled identity), or an intensity in [0, 1].
        progress: Show a tqdm progress bar while aligning.

    Attributes (after :meth:`fit`; arrays are read-only):
        n_dims_: Number of dimensions.
        aligned_: Whether the fit was asked to align (False for the classic ProMP).
        profiles_: One phase profile per demonstration, all of shape ``shape_``: the
            empirical timing distribution that :meth:`sample_timing` and
            ``sample(..., sample_timing=True)`` draw from.
        alignment_: Per-demonstration (delta1, delta2), shape (n_demos, 2), in [s]. The paper
            fixes the average profile at delta1 = delta2 = 0; here delta2 has mean zero
            (``t_ref_`` is the mean end time) while delta1 keeps each onset's delay from the
            start of its recording, so that p(phase | t) runs on the recording's clock.
        t_ref_: Reference duration, in [s].
        shape_: Profile shape (a, b) of the set; (1, 1) for classic profiles.
        reference_timing_: The average profile, used when times are given instead of phases.
        weights_: Per-demonstration weights, shape (n_demos, n_weights).
        residuals_: Mean squared fit residual per demonstration, shape (n_demos,).
        mean_w_: Mean of the weights, shape (n_weights,).
        cov_w_: Covariance of the weights, shape (n_weights, n_weights), symmetric positive
            definite (also with fewer demonstrations than weights).
        shrinkage_: Shrinkage intensity used for ``cov_w_``, in [0, 1].
        cov_y_: Observation noise covariance, shape (n_dims, n_dims), diagonal.
        phase_distribution_: p(phase | t).
        alignment_result_: What the alignment measured and kept (None for the classic ProMP).
        selection_: Every option the fit weighed with the held-out log-likelihood of each
            (None when it had nothing to choose).
    """

    def __init__(
        self,
        n_basis: int | str = 9,
        width: float = 0.15,
        *,
        shape: tuple[float, float] | str = (2.0, 2.0),
        alignment: str = "samples",
        fit_weight: float = 1.0,
        ridge: float = 1e-6,
        min_duration: float = 0.25,
        ignore_offsets: bool = True,
        max_iter: int | None = None,
        min_phase_std: float = 0.02,
        shrinkage: str | float = "auto",
        progress: bool = False,
    ) -> None:
        if isinstance(n_basis, str) and n_basis != "auto":
            raise InvalidParameterError(
                f"expected n_basis an integer >= 2 or 'auto', got {n_basis!r}"
            )
        # With "auto", a placeholder until fit replaces it by the chosen basis.
        self.basis = GaussianBasis(9 if n_basis == "auto" else n_basis, width)  # type: ignore[arg-type]
        if not (np.isfinite(ridge) and ridge >= 0):
            raise InvalidParameterError(f"expected ridge >= 0, got {ridge!r}")
        if not (np.isfinite(min_phase_std) and min_phase_std > 0):
            raise InvalidParameterError(f"expected min_phase_std > 0, got {min_phase_std!r}")
        for name, flag in (("ignore_offsets", ignore_offsets), ("progress", progress)):
            if not isinstance(flag, bool | np.bool_):
                raise InvalidParameterError(f"expected {name} True or False, got {flag!r}")
        self._settings = AlignmentSettings(
            shape=shape, variant=alignment, fit_weight=fit_weight, ridge=float(ridge),
            min_duration=min_duration, ignore_offsets=bool(ignore_offsets),
            max_iter=max_iter, shrinkage=shrinkage, progress=bool(progress),
        )  # fmt: skip
        self.n_basis, self.width = n_basis, float(width)
        self.shape, self.alignment, self.fit_weight = shape, alignment, fit_weight
        self.ridge, self.min_duration = float(ridge), min_duration
        self.ignore_offsets = bool(ignore_offsets)
        self.max_iter = None if max_iter is None else int(max_iter)
        self.min_phase_std, self.shrinkage = float(min_phase_std), shrinkage
        self.progress = bool(progress)
        self._factor: np.ndarray | None = None

    # ------------------------------------------------------------------ fitting
    @one_blas_thread
    def fit(self, demos: Sequence[object], align: bool = True) -> ProMP:
        """Learn the weight distribution (and, with ``align``, one phase profile per demo).

        Args:
            demos: At least two demonstrations (:class:`~phasemp.datasets.Demonstration` or
                pairs ``(t, y)`` with t of shape (n_steps,) in [s], y of shape (n_steps, n_dims)).
            align: Fit the phase profiles (Eq. 6-8), kept where the held-out likelihood says
                they help. ``False`` is the classic ProMP: each demonstration's time divided by
                its own duration.

        Returns:
            self.

        Raises:
            InvalidDemonstrationError: Malformed demonstrations (the model is left unchanged).

        Warns:
            PhasempWarning: ``align`` and classic profiles came back for some or all
                demonstrations; the message gives the criterion's numbers.
        """
        records = validate_demonstrations(demos, min_count=2)
        bases = basis_candidates(self.n_basis, self.width)
        out = fit_arrays(
            [d.t for d in records], [d.y for d in records], bases, self._settings, align
        )
        self._store(out, records[0].n_dims, bool(align))
        message = None if out.alignment_result is None else out.alignment_result.classic_message()
        if message is not None:
            warnings.warn(message, PhasempWarning, stacklevel=2)
        return self

    def _store(self, out: FitOutcome, n_dims: int, aligned: bool) -> None:
        """Set the fitted attributes (read-only arrays)."""
        self.basis = out.basis
        self.n_dims_ = n_dims
        self.aligned_ = aligned
        self.profiles_ = out.profiles
        self.alignment_ = _frozen(np.array([[p.delta1, p.delta2] for p in out.profiles]))
        self.t_ref_ = out.t_ref
        self.shape_ = out.shape
        self.reference_timing_ = BetaPhase(
            out.shape[0], out.shape[1], float(np.mean(self.alignment_[:, 0])), 0.0, out.t_ref
        )
        self.weights_ = _frozen(out.weights)
        self.residuals_ = _frozen(out.residuals)
        self.mean_w_ = _frozen(out.mean_w)
        self.cov_w_ = _frozen(out.cov_w)
        self.shrinkage_ = out.shrinkage
        self.cov_y_ = _frozen(out.cov_y)
        self.phase_distribution_ = PhaseDistribution.from_profiles(
            out.profiles, min_std=self.min_phase_std
        )
        self.alignment_result_ = out.alignment_result
        self.selection_ = out.selection
        self._factor = None

    # ------------------------------------------------------------------ basics
    @property
    def n_weights(self) -> int:
        """Length of a weight vector, ``n_dims * n_basis``."""
        self._check_fitted()
        return self.n_dims_ * self.basis.n_basis

    def _check_fitted(self) -> None:
        if not hasattr(self, "mean_w_"):
            raise NotFittedError("this ProMP is not fitted yet; call fit(demos) first")

    def _phases(
        self,
        phase: ArrayLike | None,
        t: ArrayLike | None,
        timing: BetaPhase | None,
        jerk: bool = False,
    ) -> tuple[np.ndarray, ...]:
        """Phases and their first two (with ``jerk`` three) time derivatives, each shape (n,)."""
        self._check_fitted()
        if (phase is None) == (t is None):
            raise InvalidParameterError("expected exactly one of phase and t")
        prof = self.reference_timing_ if timing is None else timing
        if phase is not None:
            p = np.atleast_1d(np.asarray(phase, dtype=float))
            if p.ndim != 1 or not np.all((p >= 0.0) & (p <= 1.0)):
                bad = p[~((p >= 0.0) & (p <= 1.0))]
                raise InvalidParameterError(
                    f"expected phases of shape (n,) in [0, 1], got {bad[0] if bad.size else p}"
                )
            times = prof.time_of_phase(p)
        else:
            times = np.atleast_1d(np.asarray(t, dtype=float))
            if times.ndim != 1 or not np.all(np.isfinite(times)):
                raise InvalidParameterError(f"expected finite t of shape (n,), got {times!r}")
            p = prof.phase(times)
        out = (p, prof.phase_velocity(times), prof.phase_acceleration(times))
        return (*out, prof.phase_jerk(times)) if jerk else out

    def _features_in_time(
        self,
        phase: ArrayLike | None,
        t: ArrayLike | None,
        derivative: int,
        timing: BetaPhase | None,
    ) -> np.ndarray:
        """Rows of Phi or of its time derivatives (chain rule through the phase), (n, n_basis)."""
        return self._time_features(phase, t, derivative, timing)[derivative]

    def _time_features(
        self,
        phase: ArrayLike | None,
        t: ArrayLike | None,
        max_derivative: int,
        timing: BetaPhase | None,
    ) -> list[np.ndarray]:
        """Rows of Phi and of its time derivatives up to ``max_derivative``: each (n, n_basis).

        The time derivatives by the chain rule through the phase, from one evaluation of the
        features and their phase derivatives.
        """
        if isinstance(max_derivative, bool) or max_derivative not in (0, 1, 2, 3):
            raise InvalidParameterError(f"expected derivative 0, 1, 2 or 3, got {max_derivative!r}")
        p, pd, pdd, *rest = self._phases(phase, t, timing, jerk=max_derivative == 3)
        feats = self.basis.features_and_derivatives(p, max_derivative=max_derivative)
        out = [feats[0]]
        if max_derivative >= 1:
            out.append(feats[1] * pd[:, None])
        if max_derivative >= 2:
            out.append(feats[2] * (pd**2)[:, None] + feats[1] * pdd[:, None])
        if max_derivative == 3:
            out.append(
                feats[3] * (pd**3)[:, None]
                + 3.0 * feats[2] * (pd * pdd)[:, None]
                + feats[1] * rest[0][:, None]
            )
        return out

    def design_matrix(
        self,
        phase: ArrayLike | None = None,
        *,
        t: ArrayLike | None = None,
        derivative: int = 0,
        timing: BetaPhase | None = None,
    ) -> np.ndarray:
        """``Psi`` at phases or times: ``y = Psi w``.

        Args:
            phase: Phases, shape (n,), in [0, 1] (or give ``t``).
            t: Times, shape (n,), in [s], read through ``timing``.
            derivative: 0 positions, 1 velocities ([1/s]), 2 accelerations ([1/s^2]), 3 jerks
                ([1/s^3]); time derivatives under ``timing``.
            timing: Phase profile; defaults to :attr:`reference_timing_`.

        Returns:
            Psi, shape (n, n_dims, n_weights).
        """
        rows = self._features_in_time(phase, t, derivative, timing)
        return self.basis.design_matrix(rows, self.n_dims_)

    def mean(
        self,
        phase: ArrayLike | None = None,
        *,
        t: ArrayLike | None = None,
        derivative: int = 0,
        timing: BetaPhase | None = None,
    ) -> np.ndarray:
        """Mean positions (or velocities, accelerations) at phases or times.

        Args:
            phase: Phases, shape (n,), in [0, 1] (or give ``t``).
            t: Times, shape (n,), in [s].
            derivative: 0, 1 or 2 (time derivatives under ``timing``).
            timing: Phase profile; defaults to :attr:`reference_timing_`.

        Returns:
            Mean, shape (n, n_dims), in units of y (per [s]^derivative).
        """
        rows = self._features_in_time(phase, t, derivative, timing)
        return rows @ self.mean_w_.reshape(self.n_dims_, -1).T

    def mean_and_derivatives(
        self, t: ArrayLike, max_derivative: int = 3, timing: BetaPhase | None = None
    ) -> list[np.ndarray]:
        """Mean positions and their time derivatives at times ``t``, from one feature pass.

        Equal to ``[mean(t=t, derivative=k, timing=timing) for k in range(max_derivative + 1)]``
        at a quarter to a half of its cost (the features and their phase derivatives once).

        Args:
            t: Times, shape (n,), in [s].
            max_derivative: Highest time derivative, 0 to 3.
            timing: Phase profile; defaults to :attr:`reference_timing_`.

        Returns:
            ``max_derivative + 1`` arrays of shape (n, n_dims): positions, velocities [1/s],
            accelerations [1/s^2], jerks [1/s^3], in units of y.
        """
        if isinstance(max_derivative, bool) or max_derivative not in (0, 1, 2, 3):
            raise InvalidParameterError(f"expected derivative 0, 1, 2 or 3, got {max_derivative!r}")
        p, pd, pdd, *rest = self._phases(None, t, timing, jerk=max_derivative == 3)
        feats = self.basis.features_and_derivatives(p, max_derivative=max_derivative)
        # Derivatives in phase first, then the chain rule on (n, n_dims) rather than on rows
        weights = self.mean_w_.reshape(self.n_dims_, -1).T
        y = [f @ weights for f in feats]
        out = y[:1]
        if max_derivative >= 1:
            out.append(y[1] * pd[:, None])
        if max_derivative >= 2:
            out.append(y[2] * (pd * pd)[:, None] + y[1] * pdd[:, None])
        if max_derivative == 3:
            out.append(
                y[3] * (pd**3)[:, None] + y[2] * (3.0 * pd * pdd)[:, None] + y[1] * rest[0][:, None]
            )
        return out

    def cov(
        self,
        phase: ArrayLike | None = None,
        *,
        t: ArrayLike | None = None,
        derivative: int = 0,
        timing: BetaPhase | None = None,
        observation_noise: bool = False,
    ) -> np.ndarray:
        """Covariance of positions (or their time derivatives) at each phase or time.

        Args:
            phase: Phases, shape (n,), in [0, 1] (or give ``t``).
            t: Times, shape (n,), in [s].
            derivative: 0, 1 or 2.
            timing: Phase profile; defaults to :attr:`reference_timing_`.
            observation_noise: Add ``cov_y_`` (positions only).

        Returns:
            Covariances, shape (n, n_dims, n_dims).
        """
        rows = self._features_in_time(phase, t, derivative, timing)
        d, nb = self.n_dims_, self.basis.n_basis
        blocks = self.cov_w_.reshape(d, nb, d, nb)
        out = np.einsum("nb,ibjc,nc->nij", rows, blocks, rows)
        if observation_noise and derivative == 0:
            out = out + self.cov_y_
        out = 0.5 * (out + np.swapaxes(out, 1, 2))
        # Variances of a positive semi-definite form: rounding can leave -1e-20 where a
        # via-point without noise removed all of it.
        diag = np.einsum("nii->ni", out)
        np.maximum(diag, 0.0, out=diag)
        return out

    # ------------------------------------------------------------------ sampling
    def _weight_factor(self) -> np.ndarray:
        """A matrix L with ``L L^T = cov_w`` (Cholesky, or eigen-factor when singular)."""
        if self._factor is None:
            self._factor = covariance_factor(self.cov_w_)
        return self._factor

    def sample_weights(self, n_samples: int, rng: RNG = None) -> np.ndarray:
        """Weights drawn from ``N(mean_w, cov_w)``, shape (n_samples, n_weights).

        Raises:
            InvalidParameterError: ``n_samples`` not an integer >= 0, or an invalid ``rng``.
        """
        self._check_fitted()
        count = _checked_count(n_samples)
        z = checked_rng(rng).standard_normal((count, self.n_weights))
        return self.mean_w_ + z @ self._weight_factor().T

    def sample_timing(self, n_samples: int, rng: RNG = None) -> list[BetaPhase]:
        """Phase profiles drawn from the empirical timing distribution of the training set.

        Raises:
            InvalidParameterError: ``n_samples`` not an integer >= 0, or an invalid ``rng``.
        """
        self._check_fitted()
        count = _checked_count(n_samples)
        idx = checked_rng(rng).integers(0, len(self.profiles_), count)
        return [self.profiles_[i] for i in idx]

    def sample(
        self,
        n_samples: int,
        phase: ArrayLike | None = None,
        *,
        t: ArrayLike | None = None,
        sample_timing: bool = False,
        observation_noise: bool = False,
        rng: RNG = None,
    ) -> np.ndarray:
        """Trajectories drawn from the model.

        Args:
            n_samples: Number of trajectories.
            phase: Phases, shape (n,), in [0, 1] (or give ``t``).
            t: Times, shape (n,), in [s]; read through the reference timing, or through a
                profile drawn per trajectory with ``sample_timing``.
            sample_timing: Draw each trajectory's timing from the training set's profiles
                (needs ``t``).
            observation_noise: Add noise drawn from ``cov_y_``.
            rng: Random generator or seed.

        Returns:
            Trajectories, shape (n_samples, n, n_dims).

        Raises:
            InvalidParameterError: ``n_samples`` not an integer >= 0, an invalid ``rng``, or
                phases or times that do not fit.
        """
        gen = checked_rng(rng)
        count = _checked_count(n_samples)
        w = self.sample_weights(count, gen)
        w = w.reshape(count, self.n_dims_, self.basis.n_basis)
        if sample_timing:
            if t is None:
                raise InvalidParameterError("sample_timing needs times t, not phases")
            timings = self.sample_timing(count, gen)
            rows = np.array([self._features_in_time(None, t, 0, tm) for tm in timings])
            out = np.einsum("snb,sdb->snd", rows, w)
        else:
            rows = self._features_in_time(phase, t, 0, None)
            out = np.einsum("nb,sdb->snd", rows, w)
        if observation_noise:
            noise_l = np.linalg.cholesky(self.cov_y_)
            out = out + gen.standard_normal(out.shape) @ noise_l.T
        return out

    # ------------------------------------------------------------------ likelihood
    def log_likelihood(
        self, t: ArrayLike, y: ArrayLike, *, timing: BetaPhase | None = None
    ) -> float:
        """Log-density of a whole observed trajectory, with the weights integrated out.

        ``vec(y) ~ N(Psi mean_w, Psi cov_w Psi^T + I (x) cov_y)``, evaluated with the matrix
        determinant lemma and Woodbury's identity
        (:class:`~phasemp.learning.linear_gaussian.ObservedTrajectories`), so the cost grows
        linearly in n_steps.

        Args:
            t: Times, shape (n_steps,), in [s], n_steps >= 1, finite.
            y: Observations, shape (n_steps, n_dims), finite.
            timing: Phase profile of the observation; defaults to the reference timing.

        Returns:
            The log-likelihood (natural log).

        Raises:
            InvalidDemonstrationError: No samples, wrong shapes or non-finite values, or an
                observation so far from the model that its log-likelihood overflows.
        """
        self._check_fitted()
        y_arr = np.asarray(y, dtype=float)
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        y_arr = y_arr.reshape(-1, 1) if y_arr.ndim == 1 and self.n_dims_ == 1 else y_arr
        if t_arr.ndim != 1 or t_arr.size == 0 or y_arr.shape != (t_arr.size, self.n_dims_):
            raise InvalidDemonstrationError(
                f"expected t of shape (n_steps,), n_steps >= 1, and y of shape (n_steps, "
                f"{self.n_dims_}), got {t_arr.shape} and {y_arr.shape}"
            )
        if not (np.all(np.isfinite(y_arr)) and np.all(np.isfinite(t_arr))):
            raise InvalidDemonstrationError("expected finite t and y, got NaN or inf")
        features = self._features_in_time(None, t_arr, 0, timing)
        with np.errstate(over="ignore", invalid="ignore"):  # checked below
            residual = y_arr - self.mean(t=t_arr, timing=timing)
            stats = ObservedTrajectories.from_features(features[None], residual[None], self.cov_y_)
            value = float(stats.log_density(self._weight_factor())[0])
        if not np.isfinite(value):
            raise InvalidDemonstrationError(
                "expected an observation whose log-likelihood is a finite number, got one so "
                f"far from the model (largest |y| {np.abs(y_arr).max():.3g}) that it overflows"
            )
        return value

    # ------------------------------------------------------------------ conditioning
    def condition(self, via_points: JointViaPoint | Sequence[JointViaPoint]) -> ProMP:
        """The model conditioned on joint-space via-points (Eq. 12-13, sign corrected).

        Args:
            via_points: One via-point or several (positions or velocities, all or some
                dimensions, each with its own covariance); all are applied at once.

        Returns:
            A new ProMP; this one is unchanged.

        Raises:
            InvalidViaPointError: A via-point that does not match the model.
        """
        self._check_fitted()
        H, target, R = via_point_observation(
            stack_via_points(via_points), self.basis, self.n_dims_, self._phase_velocity
        )
        return self._conditioned(H, target, R)

    def _phase_velocity(self, phase: float) -> float:
        """dphase/dt of the reference timing at a phase, in [1/s]."""
        return float(self._phases([phase], None, None)[1][0])

    def condition_linear(self, H: ArrayLike, target: ArrayLike, cov: ArrayLike) -> ProMP:
        """The model conditioned on a linear observation ``H w = target + noise(cov)``.

        With ``S = H cov_w H^T + cov = L L^T`` (Cholesky) and ``Z = L^-1 H cov_w``:
        ``K = Z^T L^-1``, ``mean = mean_w + K (target - H mean_w)`` and
        ``cov = cov_w - Z^T Z`` (Eq. 13 with the sign corrected: ``cov_w - K H cov_w``),
        symmetric by construction.

        Args:
            H: Observation matrix, shape (m, n_weights).
            target: Observed values, shape (m,).
            cov: Observation covariance, shape (m, m), symmetric positive semi-definite.

        Returns:
            A new ProMP; this one is unchanged.

        Raises:
            InvalidViaPointError: Wrong shapes, or an innovation covariance S that is singular.
        """
        self._check_fitted()
        H = np.atleast_2d(np.asarray(H, dtype=float))
        target = np.atleast_1d(np.asarray(target, dtype=float))
        R = np.atleast_2d(np.asarray(cov, dtype=float))
        m = H.shape[0]
        if H.shape != (m, self.n_weights) or target.shape != (m,) or R.shape != (m, m):
            raise InvalidViaPointError(
                f"expected H ({m}, {self.n_weights}), target ({m},), cov ({m}, {m}); got "
                f"{H.shape}, {target.shape}, {R.shape}"
            )
        if not (np.all(np.isfinite(H)) and np.all(np.isfinite(target))):
            raise InvalidViaPointError("expected a finite H and target, got NaN or inf")
        R = checked_covariance(R, (m, m), "observation covariance", InvalidViaPointError)
        return self._conditioned(H, target, R)

    def _conditioned(self, H: np.ndarray, target: np.ndarray, R: np.ndarray) -> ProMP:
        """Linear-Gaussian conditioning on checked arrays (see :meth:`condition_linear`)."""
        return self._replaced(*condition_gaussian(self.mean_w_, self.cov_w_, H, target, R))

    def with_weight_distribution(self, mean_w: ArrayLike, cov_w: ArrayLike) -> ProMP:
        """A copy of this model with another weight distribution (shapes as mean_w_, cov_w_)."""
        self._check_fitted()
        mean = np.array(mean_w, dtype=float)
        if mean.shape != self.mean_w_.shape or not np.all(np.isfinite(mean)):
            raise InvalidParameterError(
                f"expected a finite mean_w of shape {self.mean_w_.shape}, got shape {mean.shape}"
                + ("" if mean.shape != self.mean_w_.shape else " with NaN or inf")
            )
        cov = checked_covariance(cov_w, self.cov_w_.shape, "cov_w", InvalidParameterError)
        return self._replaced(mean, 0.5 * (cov + cov.T))

    def _replaced(self, mean_w: np.ndarray, cov_w: np.ndarray) -> ProMP:
        """A shallow copy with another (already checked) weight distribution.

        The copy shares the other fitted arrays, which are read-only.
        """
        new = object.__new__(ProMP)
        new.__dict__.update(self.__dict__)
        new.mean_w_, new.cov_w_, new._factor = _frozen(mean_w), _frozen(cov_w), None
        return new

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        """Write the model to an ``.npz`` file (no pickled objects, versioned; atomic).

        Raises:
            NotFittedError: The model is not fitted.
        """
        self._check_fitted()
        settings = {
            "n_basis": self.n_basis,
            "width": self.width,
            "shape": self.shape,
            "alignment": self.alignment,
            "fit_weight": self.fit_weight,
            "ridge": self.ridge,
            "min_duration": self.min_duration,
            "ignore_offsets": self.ignore_offsets,
            "max_iter": -1 if self.max_iter is None else self.max_iter,  # -1: None
            "min_phase_std": self.min_phase_std,
            "shrinkage": self.shrinkage,
        }
        fitted = {name: value for name, value in vars(self).items() if name.endswith("_")}
        write_npz(path, KIND, encode(settings, {**fitted, "basis": self.basis}))

    @classmethod
    def load(cls, path: str | Path) -> ProMP:
        """Read a model written by :meth:`save`.

        Raises:
            MissingFileError: There is no file at ``path``.
            ModelFormatError: A corrupted or inconsistent file, one of another kind or format
                version, or one whose values no fit produces (a covariance that is not positive
                semi-definite, a non-finite reference duration, an unknown setting).
        """
        arrays = read_npz(path, KIND)

        def build() -> ProMP:
            settings, fitted = decode(arrays)
            model = cls(**settings)
            n_basis, width = fitted.pop("basis")
            model.basis = GaussianBasis(n_basis, width)
            for name in ("alignment_", "weights_", "residuals_", "mean_w_", "cov_w_", "cov_y_"):
                fitted[name] = _frozen(np.array(fitted[name], dtype=float))
            vars(model).update(fitted)
            return model

        return build_from("ProMP", path, build)

    def __getstate__(self) -> dict[str, Any]:
        """Settings and learned arrays; the covariance factor is computed again when needed."""
        return {**self.__dict__, "_factor": None}

    def __repr__(self) -> str:
        state = "fitted" if hasattr(self, "mean_w_") else "not fitted"
        return (
            f"ProMP(n_basis={self.n_basis!r}, width={self.width}, "
            f"shape={self.shape!r}, alignment={self.alignment!r}; {state})"
        )


def _checked_count(n_samples: object) -> int:
    """A number of samples: an integer >= 0 (a float with an integer value is accepted)."""
    try:
        ok = not isinstance(n_samples, bool | str) and float(n_samples).is_integer()  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or float(n_samples) < 0:  # type: ignore[arg-type]
        raise InvalidParameterError(f"expected n_samples an integer >= 0, got {n_samples!r}")
    return int(n_samples)  # type: ignore[call-overload]


def _frozen(array: np.ndarray) -> np.ndarray:
    """The array, made read-only: models that share it (a conditioned copy) cannot change it."""
    array.flags.writeable = False
    return array
