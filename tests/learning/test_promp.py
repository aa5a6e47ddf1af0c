"""Tests of ProMP (phasemp/learning/promp.py): fit, moments, sampling, conditioning, files."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import stats

from phasemp.datasets import parabolas
from phasemp.demonstration import Demonstration
from phasemp.errors import (
    InvalidDemonstrationError,
    InvalidParameterError,
    InvalidViaPointError,
    NotFittedError,
    PhasempError,
)
from phasemp.learning import BetaPhase, ProMP
from phasemp.via_points import JointViaPoint


@pytest.fixture(scope="module")
def model():
    return ProMP().fit(parabolas(0, n_train=30).train)


def _is_psd(cov, tol=1e-12):
    sym = np.allclose(cov, cov.T, atol=0, rtol=0)
    return sym and np.linalg.eigvalsh(cov).min() >= -tol * max(1.0, np.abs(cov).max())


def test_fitted_attributes_have_the_documented_shapes(model):
    n_demos, n_w = 30, 2 * 9
    assert model.n_dims_ == 2 and model.n_weights == n_w
    assert model.alignment_.shape == (n_demos, 2)
    assert model.weights_.shape == (n_demos, n_w)
    assert model.mean_w_.shape == (n_w,) and model.cov_w_.shape == (n_w, n_w)
    assert model.cov_y_.shape == (2, 2)
    phase = np.linspace(0, 1, 7)
    assert model.mean(phase).shape == (7, 2)
    assert model.cov(phase).shape == (7, 2, 2)
    assert model.design_matrix(phase).shape == (7, 2, n_w)
    assert model.sample(5, phase, rng=0).shape == (5, 7, 2)
    assert model.sample(0, phase, rng=0).shape == (0, 7, 2)


def _ledoit_wolf_intensity(samples):
    """Shrinkage intensity towards mu I of Ledoit and Wolf (2004), from the paper's definitions.

    Lemma 3.2-3.4 and Theorem 3.1 there, with the p-normalised Frobenius product
    <A, B> = tr(A B^T) / p, centred samples x_k and S = sum_k x_k x_k^T / n: m = <S, I>,
    d2 = ||S - m I||^2, b2_bar = sum_k ||x_k x_k^T - S||^2 / n^2, b2 = min(b2_bar, d2); the
    estimator is (b2 / d2) m I + (1 - b2 / d2) S.
    """
    n, p = samples.shape
    x = [row - sum(samples) / n for row in samples]
    S = sum(np.outer(x_k, x_k) for x_k in x) / n

    def norm2(A):
        return sum(A[i, j] ** 2 for i in range(p) for j in range(p)) / p

    m = sum(S[i, i] for i in range(p)) / p
    d2 = norm2(S - m * np.eye(p))
    b2_bar = sum(norm2(np.outer(x_k, x_k) - S) for x_k in x) / n**2
    return min(b2_bar, d2) / d2


@pytest.mark.parametrize("n_demos", [3, 4, 5])
def test_cov_w_is_positive_definite_with_fewer_demonstrations_than_weights(n_demos):
    demos = parabolas(1, n_train=n_demos).train
    model = ProMP(n_basis=12).fit(demos)
    assert model.n_weights == 24 > len(demos)
    assert np.linalg.eigvalsh(model.cov_w_).min() > 0
    assert 0.0 < model.shrinkage_ <= 1.0  # "auto" never weighs 0 then
    assert 0.0 not in model.selection_.best.shrinkages


def test_shrinkage_ledoit_wolf_is_the_ledoit_wolf_intensity():
    demos = parabolas(1, n_train=4).train
    model = ProMP(n_basis=12, shrinkage="ledoit-wolf").fit(demos)
    assert model.n_weights == 24 > len(demos)
    expected = _ledoit_wolf_intensity(model.weights_)
    assert 0.01 < expected < 0.99  # inside (0, 1): not a clipped value
    assert model.shrinkage_ == pytest.approx(expected, rel=1e-9)
    # cov_w is the unbiased covariance shrunk by that much towards the identity of its trace
    W = model.weights_ - model.weights_.mean(axis=0)
    S = W.T @ W / (len(W) - 1)
    target = np.trace(S) / len(S) * np.eye(len(S))
    np.testing.assert_allclose(
        model.cov_w_, (1 - expected) * S + expected * target, rtol=0, atol=1e-9 * np.trace(S)
    )


def test_sample_moments_match_the_analytic_moments(model):
    phase = np.linspace(0.0, 1.0, 5)
    samples = model.sample(40000, phase, rng=1)
    np.testing.assert_allclose(samples.mean(axis=0), model.mean(phase), atol=0.01)
    emp = np.einsum("snd,sne->nde", samples - samples.mean(0), samples - samples.mean(0))
    np.testing.assert_allclose(emp / len(samples), model.cov(phase), atol=0.01, rtol=0.05)


def test_sampled_timing_comes_from_the_training_profiles(model):
    profiles = model.sample_timing(50, rng=3)
    assert all(p in model.profiles_ for p in profiles)
    t = np.linspace(0.0, 1.5, 31)
    assert model.sample(4, t=t, sample_timing=True, rng=0).shape == (4, 31, 2)


def test_sampled_timing_draws_every_training_profile_about_equally_often(model):
    n_draws, n_profiles = 30000, len(model.profiles_)
    index = {profile: i for i, profile in enumerate(model.profiles_)}
    assert len(index) == n_profiles  # distinct profiles, so every draw names its own
    draws = model.sample_timing(n_draws, rng=3)
    counts = np.bincount([index[p] for p in draws], minlength=n_profiles)
    expected = n_draws / n_profiles  # 1000, binomial spread about 31
    assert np.all(np.abs(counts / expected - 1.0) < 0.15), counts
    assert stats.chisquare(counts).pvalue > 1e-3


def test_sampled_onsets_and_durations_have_the_training_profiles_mean_and_spread(model):
    draws = model.sample_timing(30000, rng=4)
    for name in ("delta1", "duration"):
        sampled = np.array([getattr(p, name) for p in draws])  # [s]
        training = np.array([getattr(p, name) for p in model.profiles_])
        assert training.std() > 0.05  # the training timing varies by tenths of a second
        assert abs(sampled.mean() - training.mean()) < 0.03 * training.std(), name
        assert sampled.std() == pytest.approx(training.std(), rel=0.03), name


def test_samples_with_sampled_timing_have_the_moments_of_the_profile_mixture(model):
    """Over a timing drawn from the N training profiles, y(t) is a mixture of N Gaussians.

    Its mean is the average of the per-profile means m_i(t) and its covariance the average of
    the per-profile covariances plus the spread of the m_i(t) (law of total covariance).
    """
    t = np.linspace(0.0, 1.5, 7)  # [s]
    samples = model.sample(20000, t=t, sample_timing=True, rng=5)
    means = np.array([model.mean(t=t, timing=p) for p in model.profiles_])  # (N, n, d)
    covs = np.array([model.cov(t=t, timing=p) for p in model.profiles_])
    mean = means.mean(axis=0)
    timing_spread = np.einsum("knd,kne->nde", means - mean, means - mean) / len(means)
    cov = covs.mean(axis=0) + timing_spread
    emp = np.einsum("snd,sne->nde", samples - samples.mean(0), samples - samples.mean(0))
    np.testing.assert_allclose(samples.mean(axis=0), mean, atol=0.01)
    np.testing.assert_allclose(emp / len(samples), cov, atol=0.01, rtol=0.05)
    # The timing matters: its spread and shift are far above the tolerances, so samples drawn
    # at the reference timing alone would fail the checks above.
    assert np.abs(timing_spread).max() > 0.05
    assert np.abs(mean - model.mean(t=t)).max() > 0.05


def test_velocity_mean_is_the_time_derivative_of_the_mean(model):
    t = np.linspace(0.1, 0.9, 9)
    eps = 1e-6
    numeric = (model.mean(t=t + eps) - model.mean(t=t - eps)) / (2 * eps)
    np.testing.assert_allclose(model.mean(t=t, derivative=1), numeric, atol=1e-6)
    numeric2 = (model.mean(t=t + eps, derivative=1) - model.mean(t=t - eps, derivative=1)) / (
        2 * eps
    )
    np.testing.assert_allclose(model.mean(t=t, derivative=2), numeric2, atol=1e-4)
    numeric3 = (model.mean(t=t + eps, derivative=2) - model.mean(t=t - eps, derivative=2)) / (
        2 * eps
    )
    scale = np.abs(numeric3).max()
    np.testing.assert_allclose(model.mean(t=t, derivative=3), numeric3, atol=1e-4 * scale)


def test_mean_and_derivatives_in_one_pass_equal_each_derivative_asked_alone(model):
    rng = np.random.default_rng(4)
    timing = model.sample_timing(1, rng)[0]  # a profile of its own: onset, duration, shape
    t = np.sort(rng.uniform(-0.2, 1.4, 200)) * model.reference_timing_.t_end
    for k in range(4):
        together = model.mean_and_derivatives(t, k, timing)
        assert len(together) == k + 1
        for d, values in enumerate(together):
            alone = model.mean(t=t, derivative=d, timing=timing)
            np.testing.assert_allclose(values, alone, rtol=1e-12, atol=1e-12 * np.abs(alone).max())
    with pytest.raises(InvalidParameterError, match="derivative 0, 1, 2 or 3"):
        model.mean_and_derivatives(t, 4)


def test_log_likelihood_matches_the_dense_gaussian(model):
    demo = parabolas(5, n_train=2).train[0]
    t, y = demo.t[::10], demo.y[::10]
    Psi = model.design_matrix(t=t).reshape(-1, model.n_weights)
    cov = Psi @ model.cov_w_ @ Psi.T + np.kron(np.eye(len(t)), model.cov_y_)
    dense = stats.multivariate_normal(Psi @ model.mean_w_, cov).logpdf(y.ravel())
    assert model.log_likelihood(t, y) == pytest.approx(dense, rel=1e-9)


def test_conditioned_mean_passes_through_the_via_point_with_smaller_variance(model):
    cov = np.diag([1e-4, 4e-4])
    target = np.array([0.2, 0.9])
    post = model.condition(JointViaPoint(0.4, target, cov=cov))
    var = post.cov([0.4])[0]
    assert np.all(np.linalg.eigvalsh(cov - var) >= -1e-15)
    # A via-point held far tighter than the prior's spread there is passed through.
    tight_cov = 1e-8 * model.cov([0.4])[0]
    tight = model.condition(JointViaPoint(0.4, target, cov=tight_cov))
    np.testing.assert_allclose(tight.mean([0.4])[0], target, atol=1e-5)
    exact = model.condition(JointViaPoint(0.4, target, cov=0.0))
    np.testing.assert_allclose(exact.mean([0.4])[0], target, atol=1e-9)


def test_conditioning_returns_a_new_model_and_leaves_the_old_one(model):
    mean, cov = model.mean_w_.copy(), model.cov_w_.copy()
    post = model.condition([JointViaPoint(0.0, [0.1], dims=[1]), JointViaPoint(1.0, [0.0, 0.5])])
    assert post is not model
    np.testing.assert_array_equal(model.mean_w_, mean)
    np.testing.assert_array_equal(model.cov_w_, cov)


def test_velocity_via_point_sets_the_velocity(model):
    post = model.condition(JointViaPoint(0.5, [0.0, 1.0], derivative=1, cov=0.0))
    t_half = model.reference_timing_.time_of_phase([0.5])
    np.testing.assert_allclose(post.mean(t=t_half, derivative=1)[0], [0.0, 1.0], atol=1e-4)


via_point = st.builds(
    lambda phase, value, dim, var, vel: JointViaPoint(
        phase, [value], dims=[dim], derivative=int(vel), cov=var
    ),
    st.floats(0.0, 1.0),
    st.floats(-3.0, 3.0),
    st.integers(0, 1),
    st.floats(1e-8, 1.0),
    st.booleans(),
)


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(via_point, min_size=1, max_size=6))
def test_conditioned_covariances_stay_symmetric_psd(model, via_points):
    post = model
    for vp in via_points:
        post = post.condition(vp)
        assert _is_psd(post.cov_w_)
    assert _is_psd(post.condition(via_points).cov_w_)


def test_save_and_load_round_trip_exactly(model, tmp_path):
    path = tmp_path / "model.npz"
    post = model.condition(JointViaPoint(0.3, [0.0, 0.2]))
    post.save(path)
    back = ProMP.load(path)
    for name in ("mean_w_", "cov_w_", "cov_y_", "weights_", "alignment_", "residuals_"):
        np.testing.assert_array_equal(getattr(back, name), getattr(post, name))
    assert back.profiles_ == post.profiles_
    assert back.reference_timing_ == post.reference_timing_
    phase = np.linspace(0, 1, 11)
    np.testing.assert_array_equal(back.mean(phase), post.mean(phase))
    np.testing.assert_array_equal(back.sample(3, phase, rng=7), post.sample(3, phase, rng=7))
    assert back.alignment_result_.cost == post.alignment_result_.cost


def test_unfitted_use_raises_not_fitted():
    with pytest.raises(NotFittedError, match="fit"):
        ProMP().mean([0.5])


def _good_demos():
    t = np.linspace(0.0, 1.0, 50)
    return [Demonstration(t, np.c_[t, t**2]), Demonstration(t, np.c_[t, t**3])]


@pytest.mark.parametrize(
    ("demos", "message"),
    [
        ([(np.linspace(0, 1, 5), np.array([0, 1, np.nan, 2, 3.0]))] * 2, "finite y"),
        ([(np.linspace(0, 1, 5), np.array([0, 1, np.inf, 2, 3.0]))] * 2, "finite y"),
        ([(np.array([0, 0.1, 0.3, 0.2, 0.4]), np.zeros(5))] * 2, "strictly increasing"),
        ([(np.linspace(0, 1, 5), np.zeros(4))] * 2, "same length"),
        ([(np.linspace(0, 1, 5), np.zeros(5))], "at least 2 demonstrations"),
        (
            [(np.linspace(0, 1, 5), np.zeros((5, 2))), (np.linspace(0, 1, 5), np.zeros((5, 3)))],
            "3 in demonstration 1",
        ),
    ],
)
def test_bad_demonstrations_raise_and_change_nothing(demos, message):
    model = ProMP().fit(_good_demos(), align=False)
    before = model.mean_w_.copy()
    with pytest.raises(InvalidDemonstrationError, match=message) as info:
        model.fit(demos)
    assert "expected" in str(info.value)
    assert isinstance(info.value, PhasempError)
    np.testing.assert_array_equal(model.mean_w_, before)


def test_phases_outside_the_unit_interval_raise(model):
    with pytest.raises(InvalidParameterError, match=r"in \[0, 1\]"):
        model.mean([0.2, 1.5])


@pytest.mark.parametrize(
    "via",
    [
        lambda: JointViaPoint(0.5, [0.0, 0.0, 0.0]),
        lambda: JointViaPoint(0.5, [0.0], dims=[2]),
    ],
)
def test_via_points_whose_dimensions_do_not_match_raise(model, via):
    with pytest.raises(InvalidViaPointError, match="dimensions"):
        model.condition(via())


def test_given_timing_is_used_for_time_queries(model):
    slow = BetaPhase(2.0, 2.0, 0.0, 1.0, model.t_ref_)
    t = slow.time_of_phase([0.25, 0.75])
    np.testing.assert_allclose(model.mean(t=t, timing=slow), model.mean([0.25, 0.75]), atol=1e-12)


# ---------------------------------------------------------------- bad and unusual input


def _locked_joint(n=5):
    t = np.linspace(0.0, 1.0, 50)
    return t, [(t, np.c_[np.sin(np.pi * t) * (1 + 0.05 * i), np.zeros(50)]) for i in range(n)]


def test_a_dimension_that_never_moves_gets_a_positive_noise_and_finite_likelihoods():
    t, demos = _locked_joint()
    model = ProMP().fit(demos)
    assert model.cov_y_[1, 1] >= 1e-18  # the absolute floor, (1 nm)^2, in the data's units
    assert np.isfinite(model.log_likelihood(t, demos[0][1]))
    from phasemp.recognition.prediction import predict

    out = predict(model, t[:20], demos[0][1][:20])
    assert np.all(np.isfinite(out.mean)) and np.all(np.isfinite(out.cov))


def test_demonstrations_that_are_all_zero_give_finite_likelihoods():
    t = np.linspace(0.0, 1.0, 50)
    model = ProMP().fit([(t, np.zeros((50, 2)))] * 5)
    value = model.log_likelihood(t, np.full((50, 2), 0.01))
    assert np.isfinite(value) and value < model.log_likelihood(t, np.zeros((50, 2)))


def test_a_via_point_without_noise_leaves_no_negative_variance(reaching_mov1):
    grid = np.linspace(0.0, 1.0, 33)
    for phase in np.linspace(0.0, 1.0, 8):
        post = reaching_mov1.condition(
            JointViaPoint(phase, reaching_mov1.mean([phase])[0], cov=0.0)
        )
        assert np.all(np.diagonal(post.cov_w_) >= 0.0)
        assert np.all(np.einsum("nii->ni", post.cov(grid)) >= 0.0)
        assert np.all(np.isfinite(np.sqrt(np.einsum("nii->ni", post.cov(grid)))))


@pytest.fixture(scope="module")
def reaching_mov1():
    from phasemp.datasets import reaching

    return ProMP().fit(reaching(seed=0).by_label("mov1"))


@pytest.mark.parametrize(
    ("H", "target", "cov", "message"),
    [
        ("ones", [np.nan], [[1.0]], "finite H and target"),
        ("inf", [0.0], [[1.0]], "finite H and target"),
        ("ones", [0.0], [[-1.0]], "positive semi-definite observation covariance"),
        ("ones2", [0.0, 0.0], [[1.0, 0.5], [0.0, 1.0]], "symmetric observation covariance"),
        ("ones", [0.0], [[np.nan]], "finite observation covariance"),
    ],
)
def test_condition_linear_refuses_non_finite_or_indefinite_observations(
    reaching_mov1, H, target, cov, message
):
    n_w = reaching_mov1.n_weights
    rows = {"ones": np.ones((1, n_w)), "inf": np.full((1, n_w), np.inf), "ones2": np.eye(2, n_w)}
    with pytest.raises(InvalidViaPointError, match=message):
        reaching_mov1.condition_linear(rows[H], target, cov)


@pytest.mark.parametrize(
    ("mean", "cov", "message"),
    [
        ("nan", "ok", "finite mean_w"),
        ("ok", "negative", "positive semi-definite cov_w"),
        ("ok", "asymmetric", "symmetric cov_w"),
        ("ok", "nan", "finite cov_w"),
    ],
)
def test_with_weight_distribution_refuses_what_is_no_distribution(
    reaching_mov1, mean, cov, message
):
    m = reaching_mov1
    means = {"ok": m.mean_w_, "nan": np.full(m.n_weights, np.nan)}
    covs = {
        "ok": m.cov_w_,
        "negative": -m.cov_w_,
        "asymmetric": np.triu(m.cov_w_) + np.eye(m.n_weights),
        "nan": np.full_like(m.cov_w_, np.nan),
    }
    with pytest.raises(InvalidParameterError, match=message):
        m.with_weight_distribution(means[mean], covs[cov])


def test_a_huge_observation_raises_instead_of_returning_nan(reaching_mov1):
    t = np.linspace(0.0, 1.0, 30)
    with pytest.raises(InvalidDemonstrationError, match="overflows"):
        reaching_mov1.log_likelihood(t, np.full((30, 2), 1e200))


def test_an_observation_of_no_samples_raises(reaching_mov1):
    with pytest.raises(InvalidDemonstrationError, match="n_steps >= 1"):
        reaching_mov1.log_likelihood(np.zeros(0), np.zeros((0, 2)))


def test_values_around_1e80_with_few_demonstrations_fit_to_finite_moments():
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 1.0, 40)
    demos = [(t, 1e80 * np.c_[np.sin(np.pi * t) * (1 + 0.05 * rng.normal()), t]) for _ in range(4)]
    model = ProMP().fit(demos)
    assert model.n_weights > len(demos)
    assert np.isfinite(model.shrinkage_) and 0 < model.shrinkage_ <= 1
    assert np.all(np.isfinite(model.cov_w_)) and np.linalg.eigvalsh(model.cov_w_ / 1e160).min() > 0
    assert np.all(np.isfinite(model.sample(3, np.linspace(0, 1, 5), rng=0)))
    assert np.isfinite(model.log_likelihood(t, demos[0][1]))


def test_a_fit_is_the_same_in_any_power_of_two_units():
    # The samples are scaled by a power of two internally: 2^k y fits to 2^k the weights. Only
    # the absolute noise floor (1 nm) is not scaled with the data: it moves the last bits.
    demos = parabolas(3, n_train=6).train
    small = ProMP().fit(demos)
    big = ProMP().fit([(d.t, d.y * 2.0**60) for d in demos])
    assert big.profiles_ == small.profiles_
    assert big.shrinkage_ == small.shrinkage_
    np.testing.assert_array_equal(big.mean_w_, small.mean_w_ * 2.0**60)
    np.testing.assert_allclose(big.cov_w_, small.cov_w_ * 2.0**120, rtol=1e-9, atol=0)


@pytest.mark.parametrize("n_samples", [np.nan, -1, 2.5, "3", None, True])
def test_sample_refuses_a_count_that_is_not_a_count(model, n_samples):
    with pytest.raises(InvalidParameterError, match="n_samples an integer >= 0"):
        model.sample(n_samples, [0.5])


@pytest.mark.parametrize("rng", [-1, 1.5, "seed", True, np.random.RandomState(0)])
def test_sample_refuses_an_rng_that_is_no_seed(model, rng):
    for draw in (
        lambda: model.sample(2, [0.5], rng=rng),
        lambda: model.sample_weights(2, rng=rng),
        lambda: model.sample_timing(2, rng=rng),
    ):
        with pytest.raises(InvalidParameterError, match="expected rng"):
            draw()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_iter": -5}, "max_iter an integer >= 0"),
        ({"n_basis": "many"}, "n_basis an integer >= 2 or 'auto'"),
        ({"n_basis": 1}, "n_basis an integer >= 2"),
        ({"min_phase_std": 0.0}, "min_phase_std > 0"),
        ({"ignore_offsets": "yes"}, "ignore_offsets True or False"),
        ({"ridge": -1.0}, "ridge >= 0"),
        ({"shrinkage": -0.1}, "shrinkage"),
    ],
)
def test_bad_settings_fail_at_construction(kwargs, message):
    with pytest.raises(InvalidParameterError, match=message):
        ProMP(**kwargs)


def test_derivative_true_is_not_taken_for_a_velocity(model):
    with pytest.raises(InvalidParameterError, match="derivative 0, 1, 2 or 3, got True"):
        model.mean([0.5], derivative=True)


def test_fitted_arrays_are_read_only_so_conditioned_models_cannot_change_each_other(model):
    post = model.condition(JointViaPoint(0.5, [0.1, 0.2]))
    for name in ("weights_", "cov_y_", "mean_w_", "cov_w_", "alignment_", "residuals_"):
        for m in (model, post):
            with pytest.raises(ValueError, match="read-only"):
                getattr(m, name)[(0,) * getattr(m, name).ndim] = 5.0
    assert post.weights_ is model.weights_  # shared, and safe to share


# ---------------------------------------------------------------- a property over inputs

_SCALES = [1e-150, 1e-30, 1e-6, 1.0, 1e6, 1e30, 1e150]


@st.composite
def _demo_sets(draw):
    n_demos = draw(st.integers(2, 5))
    n_dims = draw(st.integers(1, 3))
    scale = draw(st.sampled_from(_SCALES))
    kinds = draw(st.lists(st.sampled_from(["moving", "constant", "zero"]), min_size=n_dims,
                          max_size=n_dims))  # fmt: skip
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    demos = []
    for _ in range(n_demos):
        n_steps = int(rng.integers(8, 30))
        t = np.sort(rng.uniform(0.0, 2.0, n_steps))
        t = t[0] + np.cumsum(np.r_[0.0, np.maximum(np.diff(t), 1e-3)])
        s = np.clip((t - t[0]) / (t[-1] - t[0]), 0.0, 1.0) ** rng.uniform(0.5, 2.0)
        cols = []
        for kind in kinds:
            if kind == "moving":
                cols.append(np.sin(3.0 * s + rng.normal()) + 0.01 * rng.normal(size=n_steps))
            else:
                cols.append(np.full(n_steps, 0.0 if kind == "zero" else 0.7))
        demos.append((t, scale * np.column_stack(cols)))
    return demos, scale


@settings(max_examples=20, deadline=None)
@given(_demo_sets(), st.booleans(), st.floats(0.0, 1.0), st.sampled_from([0.0, 1e-4]))
def test_no_nan_or_inf_leaves_the_model_and_every_error_is_a_phasemp_error(
    data, align, via_phase, via_var
):
    demos, scale = data
    try:
        model = ProMP(n_basis=5).fit(demos, align=align)
        t, y = demos[0]
        phases = np.linspace(0.0, 1.0, 7)
        assert np.all(np.isfinite(model.mean_w_)) and np.all(np.isfinite(model.cov_w_))
        assert np.all(np.isfinite(model.cov_y_)) and np.all(np.diag(model.cov_y_) > 0)
        assert np.isfinite(model.log_likelihood(t, y))
        assert np.all(np.isfinite(model.sample(3, phases, rng=0)))
        value = model.mean([via_phase])[0]
        post = model.condition(JointViaPoint(via_phase, value, cov=via_var * scale**2))
        for m in (model, post):
            cov = m.cov(phases)
            assert np.all(np.isfinite(cov)) and np.all(np.einsum("nii->ni", cov) >= 0.0)
            assert np.all(np.isfinite(m.sample(2, phases, rng=1)))
    except PhasempError:
        pass  # a clear error is allowed; any other exception fails the test
