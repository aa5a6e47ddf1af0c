"""Continuation of a movement in progress (paper Section 4, "Movement Generation", Fig. 6c).

From the samples observed so far: recognise the movement and the phase of every sample
(:class:`~phasemp.recognition.library.MovementLibrary`), fit the observed movement's phase profile
(delta1, delta2) to those phases, condition the class's ProMP on the observed samples at the
profile's phases with the observation noise ``cov_y`` (Eq. 12-13 with the corrected covariance
update; docs/design.md, "Conditioning"), and read the conditioned model over the rest of the
refitted profile.

The profile is fitted to each sample's whole phase posterior
(:func:`~phasemp.learning.phase_fit.profile_from_phase_posterior`), not to point estimates:
while the movement rests before its onset the posterior piles up against phase 0 and its mean is
biased upwards, which drags a least-squares fit to point estimates towards an early onset and a
long duration (prediction RMSE on the reaching set 0.0065 m instead of 0.0044 m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import InvalidDemonstrationError, InvalidParameterError
from phasemp.learning.phase import BetaPhase
from phasemp.learning.phase_fit import profile_from_phase_posterior
from phasemp.learning.promp import ProMP
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.result import PhaseEstimateFunction
from phasemp.rng import RNG
from phasemp.threads import one_blas_thread

__all__ = ["Prediction", "predict"]


@dataclass(frozen=True)
class Prediction:
    """The predicted rest of a movement.

    Attributes:
        label: The class the prediction is made with.
        class_posterior: p(class | observed samples), shape (n_classes,).
        t: Future times, shape (n_future,), in [s].
        phase: Their phases under ``profile``, shape (n_future,), in [0, 1].
        mean: Predicted mean, shape (n_future, n_dims), in units of y.
        cov: Predicted covariance of the movement (without observation noise), shape
            (n_future, n_dims, n_dims).
        samples: Trajectories drawn from the conditioned model, (n_samples, n_future, n_dims).
        profile: The observed movement's refitted phase profile, on the clock of the
            observed times.
        observed_phase: Estimated phase of each observed sample, shape (n_obs,), in [0, 1].
        model: The class's ProMP conditioned on the observed samples.
    """

    label: str
    class_posterior: np.ndarray
    t: np.ndarray
    phase: np.ndarray
    mean: np.ndarray
    cov: np.ndarray
    samples: np.ndarray
    profile: BetaPhase
    observed_phase: np.ndarray
    model: ProMP


@one_blas_thread
def predict(
    library_or_promp: MovementLibrary | ProMP,
    t_obs: ArrayLike,
    y_obs: ArrayLike,
    t_future: ArrayLike | None = None,
    label: str | None = None,
    method: str = "integral",
    n_samples: int = 0,
    rng: RNG = None,
    phase_estimate: ArrayLike | PhaseEstimateFunction | None = None,
    *,
    t0: float | None = None,
) -> Prediction:
    """Predict the rest of a partially observed movement.

    Args:
        library_or_promp: A movement library, or one fitted ProMP (its class is then given).
        t_obs: Observed times, shape (n_obs,), in [s], strictly increasing, n_obs >= 2.
        y_obs: Observed samples, shape (n_obs, n_dims); NaN entries are missing.
        t_future: Times to predict, shape (n_future,), in [s]; default: from the last observed
            time to the end of the refitted profile, at the observed (median) sampling step.
        label: Class to predict with; default: the most likely after the observed samples.
        method: Recognition method: "integral", "estimate" or "filter".
        n_samples: Number of trajectories to draw from the conditioned model.
        rng: Random generator or seed (for the samples).
        phase_estimate: Phase estimates for method "estimate" (see MovementLibrary.recognize).
        t0: The recording's clock origin on the clock of ``t_obs``, in [s] (see
            MovementLibrary.recognize); default: ``t_obs[0]``. The returned times and profile
            are on the clock of ``t_obs``.

    Returns:
        The prediction.

    Raises:
        UnknownNameError: An unknown label or method.
        InvalidDemonstrationError: Malformed observations.
        InvalidParameterError: A negative n_samples, a non-finite t0.
    """
    if isinstance(library_or_promp, ProMP):
        library = MovementLibrary([(label or "model", library_or_promp)])
        label = label or "model"
    else:
        library = library_or_promp
    if label is not None:
        library.model(label)  # an unknown label fails before any work
    if isinstance(n_samples, bool) or not isinstance(n_samples, int | np.integer) or n_samples < 0:
        raise InvalidParameterError(f"expected n_samples an integer >= 0, got {n_samples!r}")
    t_arr = np.atleast_1d(np.asarray(t_obs, dtype=float))
    if t_arr.ndim != 1 or len(t_arr) < 2:
        raise InvalidDemonstrationError(
            f"expected t_obs of shape (n_obs,) with n_obs >= 2, got shape {t_arr.shape}"
        )
    y_arr = np.asarray(y_obs, dtype=float)
    result = library.recognize(t_arr, y_arr, method, phase_estimate, t0=t0, phase_posteriors=True)
    origin = float(t_arr[0]) if t0 is None else float(t0)
    label = result.label if label is None else label
    model = library.model(label)
    k = library.labels.index(label)
    phase_est = result.class_phase_mean()[:, k]
    posterior = result.class_phase_posterior
    assert posterior is not None
    since = t_arr - origin  # the recording's clock, which the model's profiles use
    fitted = profile_from_phase_posterior(model, since, posterior[:, k], library.phase_grid)
    conditioned = _condition_on_samples(model, fitted.phase(since), y_arr)
    profile = fitted.with_shifts(fitted.delta1 + origin, fitted.delta2 + origin)
    if t_future is None:
        dt = float(np.median(np.diff(t_arr)))
        t_fut = t_arr[-1] + dt * np.arange(1, int(np.floor((profile.t_end - t_arr[-1]) / dt)) + 1)
    else:
        t_fut = np.atleast_1d(np.asarray(t_future, dtype=float))
    phase_fut = profile.phase(t_fut)
    d, n_fut = library.n_dims, len(t_fut)
    mean, cov = np.zeros((n_fut, d)), np.zeros((n_fut, d, d))
    samples = np.zeros((int(n_samples), n_fut, d))
    if n_fut:  # the observation may already reach the end of the movement
        mean, cov = conditioned.mean(phase_fut), conditioned.cov(phase_fut)
        samples = conditioned.sample(int(n_samples), phase_fut, rng=rng)
    return Prediction(
        label=label,
        class_posterior=result.class_posterior[-1],
        t=t_fut,
        phase=phase_fut,
        mean=mean,
        cov=cov,
        samples=samples,
        profile=profile,
        observed_phase=phase_est,
        model=conditioned,
    )


def _condition_on_samples(model: ProMP, phase: np.ndarray, y: np.ndarray) -> ProMP:
    """``model`` conditioned on ``y[n] = Psi(phase[n]) w + noise(cov_y)`` for observed entries.

    Many samples are folded into an equivalent observation of at most n_weights rows before
    :meth:`ProMP.condition_linear`: whitened by the noise, ``A = R^-1/2 H = Q U`` (thin QR) and
    ``|R^-1/2 y - A w|^2 = |Q^T R^-1/2 y - U w|^2 + const``, so observing ``U w = Q^T R^-1/2 y``
    with unit noise gives the same posterior.
    """
    Psi = model.design_matrix(phase)  # (n, d, n_w)
    observed = ~np.isnan(y)
    noise = _noise_floored(model, Psi)
    if noise is None:  # no dimension has any variance: the samples say nothing new
        return model
    rows, targets = [], []
    for o in np.unique(observed, axis=0):
        if not o.any():
            continue
        sel = (observed == o).all(axis=1)
        white = np.linalg.inv(np.linalg.cholesky(noise[np.ix_(o, o)]))
        rows.append(np.einsum("ij,njk->nik", white, Psi[sel][:, o]).reshape(-1, Psi.shape[2]))
        targets.append((y[sel][:, o] @ white.T).ravel())
    if not rows:  # nothing observed: nothing to condition on
        return model
    A, b = np.vstack(rows), np.concatenate(targets)
    if A.shape[0] > A.shape[1]:
        Q, U = np.linalg.qr(A)
        A, b = U, Q.T @ b
    return model.condition_linear(A, b, np.eye(len(b)))


def _noise_floored(model: ProMP, Psi: np.ndarray) -> np.ndarray | None:
    """``cov_y`` with its diagonal raised to 1e-12 of the largest variance of any dimension.

    A dimension that never moves in the training set (a locked joint) has a noise variance of
    about 1e-300 in the model, whose inverse square root would whiten its rows to 1e150 and
    break the conditioning; the floor is in the units of the data. None when no dimension has
    any variance at all.
    """
    prior = np.einsum("ndw,wv,ndv->d", Psi, model.cov_w_, Psi) / len(Psi)
    scale = float(np.max(prior + np.diag(model.cov_y_)))
    if not scale > 1e-290:
        return None
    noise = model.cov_y_.copy()
    noise[np.diag_indices_from(noise)] = np.maximum(np.diag(noise), 1e-12 * scale)
    return noise
