"""Tests of PhaseFilter (phasemp/recognition/phase_filter.py): recognition method "filter"."""

from collections.abc import Callable

import numpy as np
import pytest
from scipy import special, stats

from phasemp.demonstration import DemonstrationSplit
from phasemp.recognition.library import MovementLibrary
from phasemp.recognition.phase_filter import PhaseFilter

T = np.arange(0.0, 1.6, 0.01)  # [s]


def test_the_filter_keeps_its_class_posterior_over_missing_samples(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[5]
    y = demo.y.copy()
    y[30:40] = np.nan
    res = library.recognize(demo.t, y, "filter", phase_posteriors=True)
    assert res.phase_posterior is not None and np.all(np.isfinite(res.phase_posterior))
    np.testing.assert_allclose(res.class_posterior[30:40], res.class_posterior[[29] * 10])
    assert np.all(np.diff(res.phase_mean[29:40]) >= 0)  # unobserved, every hypothesis moves on


def brute_force_log_likelihood(
    filt: PhaseFilter, library: MovementLibrary, t: np.ndarray, y: np.ndarray, k: int
) -> float:
    """log p(y | class k): the sum over the whole (onset, rate) lattice, written out."""
    model = library.models[k]
    a, b = model.shape_
    onsets = np.array([p.delta1 for p in model.profiles_])
    log_rates = np.log([1.0 / p.duration for p in model.profiles_])
    n = len(onsets)

    def predictive(v: np.ndarray, floor: float) -> tuple[float, float, float]:
        return v.mean(), max(v.std(ddof=1) * np.sqrt(1 + 1 / n), floor), n - 1.0

    mo, so, do = predictive(onsets, 0.05)
    ml, sl, dl = predictive(log_rates, 0.05)
    z = np.linspace(-4.0, 4.0, filt.rates.shape[1])
    rates = np.exp(ml + sl * z)
    log_pr = stats.t.logpdf(z, dl) - special.logsumexp(stats.t.logpdf(z, dl))
    step = filt.onset_step
    i = np.arange(int(np.floor((mo - 4 * so) / step)) - 1, int(np.ceil((mo + 60 * so) / step)))
    upper = stats.t.cdf(((i + 0.5) * step - mo) / so, do)
    upper[(i + 0.5) * step < mo - 4 * so] = 0.0
    mass = np.diff(np.concatenate([[0.0], upper]))
    obs = library.evidence.observation
    log_floor = obs.log_outlier(y)
    total = []
    for o, log_m in zip(i * step, np.log(np.maximum(mass, 1e-300)), strict=True):
        for r, lr in zip(rates, log_pr, strict=True):
            phase = special.betainc(a, b, np.clip((t - o) * r, 0.0, 1.0))
            mean, cov = model.mean(phase), model.cov(phase, observation_noise=True)
            dens = [
                stats.multivariate_normal.logpdf(v, m, c)
                for v, m, c in zip(y, mean, cov, strict=True)
            ]
            total.append(log_m + lr + np.sum(np.maximum(dens, log_floor)))
    return float(special.logsumexp(total))


def test_without_pruning_the_filter_is_exact_bayes_over_onsets_and_rates(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[3]
    t, y = demo.t[20:44:2] - demo.t[20] + 0.3, demo.y[20:44:2]  # 12 samples, moving
    filt = PhaseFilter(
        library.models,
        outlier_probability=1e-3,
        outlier_box=library.evidence.observation.outlier_box,
        n_states=4001,  # factor interpolation error far below the tolerance
        n_rates=5,
        onset_step=0.05,
        prune=1e9,
        out_of_race=1e9,
    )
    out = filt.run(filt.initial_state(), t, y, any_missing=False)
    for k, model in enumerate(library.models):
        if any((p.a, p.b) != model.shape_ for p in model.profiles_):
            continue  # written out for profiles of the model's own shape only
        expected = brute_force_log_likelihood(filt, library, t, y, k)
        np.testing.assert_allclose(out.increment[:, k].sum(), expected, rtol=0, atol=2e-3)


def test_rates_span_the_training_profiles_and_priors_normalise(library: MovementLibrary) -> None:
    filt = library.evidence.phase_filter
    np.testing.assert_allclose(np.exp(filt.log_rate_prior).sum(axis=1), 1.0)
    for k, model in enumerate(library.models):
        trained = 1.0 / np.array([p.duration for p in model.profiles_])
        assert filt.rates[k].min() < trained.min() and trained.max() < filt.rates[k].max()
    np.testing.assert_allclose(filt.class_phases[:, [0, -1]], [[0.0, 1.0]] * library.n_classes)


def test_a_stream_that_rests_long_before_the_movement_waits_for_it(
    library: MovementLibrary, split: DemonstrationSplit
) -> None:
    demo = split.test[6]
    rest = np.repeat(demo.y[:1], 300, axis=0)  # 3 s more at the start point
    t = np.arange(len(demo.t) + 300) * 0.01
    y = np.vstack([rest, demo.y])
    res = library.recognize(t, y, "filter")
    assert res.label == demo.label
    assert res.phase_mean[299] < 0.05  # still waiting at phase 0 after 3 s of rest
    assert res.phase_mean[-1] > 0.9


def speed_change(u: np.ndarray) -> np.ndarray:
    """Normalised time of a movement that goes at 2/3 of its mean speed, then at twice that."""
    return np.where(u < 0.5, 2.0 * u / 3.0, 1.0 / 3.0 + 4.0 * (u - 0.5) / 3.0)


@pytest.mark.parametrize(
    "timing",
    [lambda u: u**0.6, lambda u: u**1.6, speed_change],
    ids=["fast-then-slow", "slow-then-fast", "speed-change"],
)
def test_pruning_keeps_the_rate_that_explains_a_skewed_movement_by_its_end(
    library: MovementLibrary, timing: Callable[[np.ndarray], np.ndarray]
) -> None:
    # A movement of class 0 whose normalised time is skewed (fast then slow, or slow then fast)
    # or changes speed mid-movement: the rate that fits its first half best is not the one that
    # fits it all.
    # Pruning across the class's rates, or by a threshold below what the samples between two
    # prunings can swing, drops the latter mid-movement (70-130 nats lost by the end); per rate
    # node and with the default threshold it stays, and by the end of the movement the pruned
    # filter's log-likelihood is the exact one's.
    model = library.models[0]
    profile = model.profiles_[0]
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 0.3 + 1.1 * profile.duration, 0.01)
    s = timing(np.clip((t - 0.3) / profile.duration, 0.0, 1.0))
    y = model.mean(special.betainc(*model.shape_, s))
    y = y + rng.normal(scale=0.5 * np.sqrt(model.cov_y_.diagonal()), size=y.shape)
    pruned = library.evidence.phase_filter
    exact = PhaseFilter(
        library.models,
        outlier_probability=1e-3,
        outlier_box=library.evidence.observation.outlier_box,
        prune=1e9,
        out_of_race=1e9,
    )
    got, want = (f.run(f.initial_state(), t, y, False).increment for f in (pruned, exact))
    end = int(np.searchsorted(t, 0.3 + profile.duration))  # the movement's last sample
    np.testing.assert_allclose(got[:end, 0].sum(), want[:end, 0].sum(), rtol=0, atol=1.0)
