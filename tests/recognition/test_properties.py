"""Property tests of recognize and predict over random small inputs (issue 14's property test).

Random libraries of two classes fitted on a few short demonstrations, with dimensions that are
constant or exactly zero, at huge and tiny scales, recognised by every method on random
observations (outliers and missing values included): no NaN or inf leaves recognize or
predict, and every exception is a PhasempError.
"""

import warnings

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from phasemp.errors import PhasempError
from phasemp.learning.promp import ProMP
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.prediction import predict
from phasemp.recognition.result import METHODS

KINDS = ("moving", "constant", "zero")


@st.composite
def libraries(draw: st.DrawFn) -> tuple[MovementLibrary, float, list[str]]:
    n_dims = draw(st.integers(1, 3))
    kinds = [draw(st.sampled_from(KINDS)) for _ in range(n_dims)]
    scale = draw(st.sampled_from([1e-6, 1.0, 1e6]))
    seed = draw(st.integers(0, 2**16))
    rng = np.random.default_rng(seed)
    models = []
    for label in ("a", "b"):
        demos = []
        for _ in range(draw(st.integers(2, 4))):
            n = int(rng.integers(8, 30))
            t = np.sort(rng.uniform(0.0, 2.0, n)) + np.arange(n) * 1e-3
            s = np.clip((t - rng.uniform(0, 0.3)) / rng.uniform(0.5, 1.5), 0.0, 1.0)
            y = np.empty((n, n_dims))
            for d, kind in enumerate(kinds):
                if kind == "moving":
                    y[:, d] = np.sin(np.pi * s * (1 + d)) + 0.01 * rng.normal(size=n)
                    y[:, d] *= 1.0 if label == "a" else -1.0
                else:
                    y[:, d] = 0.0 if kind == "zero" else 0.7
            demos.append((t, scale * y))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                models.append((label, ProMP().fit(demos)))
        except PhasempError:
            assume(False)  # the learning layer refused the set: nothing to recognise with
    try:
        return MovementLibrary(models), scale, kinds
    except PhasempError:
        assume(False)
        raise AssertionError from None  # not reached: assume(False) stops the example


def observation(rng: np.random.Generator, n_dims: int, scale: float) -> tuple[np.ndarray, ...]:
    n = int(rng.integers(2, 40))
    t = np.cumsum(rng.uniform(0.005, 0.05, n)) + rng.uniform(-5.0, 5.0)
    y = scale * rng.normal(0.0, 1.0, (n, n_dims))
    y[rng.uniform(size=(n, n_dims)) < 0.1] = np.nan
    y[rng.integers(n)] = scale * 1e8 * rng.choice([-1.0, 1.0], n_dims)  # a glitch
    phase = rng.uniform(0.0, 1.0, n)
    phase[rng.uniform(size=n) < 0.2] = np.nan
    return t, y, phase


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(libraries(), st.integers(0, 2**16))
def test_recognize_and_predict_give_finite_values_or_phasemp_errors(lib_scale, seed) -> None:
    lib, scale, _ = lib_scale
    rng = np.random.default_rng(seed)
    t, y, phase = observation(rng, lib.n_dims, scale)
    for method in METHODS:
        est = phase if method == "estimate" else None
        try:
            res = lib.recognize(t, y, method, est, phase_posteriors=True)
        except PhasempError:
            continue
        for arr in (res.log_evidence, res.class_posterior, res.phase_mean, res.phase_std):
            assert np.all(np.isfinite(arr)), method
        assert res.phase_posterior is not None and np.all(np.isfinite(res.phase_posterior))
        np.testing.assert_allclose(res.class_posterior.sum(axis=1), 1.0, atol=1e-9)
        assert np.all((res.phase_mean >= 0.0) & (res.phase_mean <= 1.0))
        try:
            pred = predict(lib, t, y, method=method, phase_estimate=est, n_samples=2, rng=seed)
        except PhasempError:
            continue
        for arr in (pred.mean, pred.cov, pred.samples, pred.phase, pred.class_posterior):
            assert np.all(np.isfinite(arr)), method
