from types import SimpleNamespace

import numpy as np
import pytest
from scipy import special

from phasemp.datasets import Demonstration
from phasemp.errors import InvalidParameterError, ModelFormatError, NotFittedError
from phasemp.learning import BetaPhase, GaussianBasis, ProMP
from phasemp.learning.mlp import MLP, train_levenberg_marquardt
from phasemp.learning.phase_estimator import PhaseEstimator, _windows

SMALL = {"hidden": (12, 6), "window": 5, "max_iter": 30, "max_rows": 800, "patience": 8}


def known_profiles(seed: int, n_demos: int, label: str = ""):
    """Noiseless movements y = Phi(phase(t)) W from known BetaPhase profiles."""
    rng = np.random.default_rng(seed)
    basis = GaussianBasis()
    W = np.outer(np.linspace(0.0, 1.0, 9), [0.3, 0.2]) + 0.02 * rng.normal(size=(9, 2))
    demos, profiles = [], []
    for _ in range(n_demos):
        d1, d2 = rng.uniform(0.1, 0.3), rng.uniform(-0.2, 0.2)
        profile = BetaPhase(2.0, 2.0, d1, d2, 1.0)
        t = np.arange(0.0, 1.0 + d2 + 0.3, 0.01)
        s = np.clip((t - d1) / (1.0 + d2 - d1), 0.0, 1.0)
        demos.append(Demonstration(t, basis.features(special.betainc(2.0, 2.0, s)) @ W, label))
        profiles.append(profile)
    return demos, profiles


@pytest.fixture(scope="module")
def data():
    demos, profiles = known_profiles(0, 30)
    return demos[:22], profiles[:22], demos[22:], profiles[22:]


@pytest.fixture(scope="module")
def fitted(data):
    train, profiles, _, _ = data
    return PhaseEstimator(**SMALL, seed=1).fit(train, SimpleNamespace(profiles_=profiles))


# ---------------------------------------------------------------- network and training
@pytest.mark.parametrize("activation", ["tanh", "logistic"])
def test_analytic_jacobian_matches_central_differences(activation):
    rng = np.random.default_rng(0)
    net = MLP((4, 6, 3, 1), activation)
    theta = net.init_weights(rng) + 0.3 * rng.normal(size=net.n_weights)
    X = rng.normal(size=(9, 4))
    out, J = net.jacobian(theta, X)
    h = 1e-6
    numeric = np.column_stack(
        [(net.forward(theta + h * e, X) - net.forward(theta - h * e, X)) / (2 * h)
         for e in np.eye(net.n_weights)]
    )  # fmt: skip
    assert J.shape == (9, net.n_weights) and out.shape == (9,)
    np.testing.assert_allclose(out, net.forward(theta, X), rtol=0, atol=0)
    np.testing.assert_allclose(J, numeric, rtol=1e-5, atol=1e-9)


def test_jacobian_of_the_papers_network_matches_central_differences():
    rng = np.random.default_rng(2)
    net = MLP((41, 40, 20, 10, 1))
    assert net.n_weights == 41 * 40 + 40 + 40 * 20 + 20 + 20 * 10 + 10 + 10 + 1
    theta = net.init_weights(rng) + 0.1 * rng.normal(size=net.n_weights)
    X = rng.normal(size=(3, 41))
    _, J = net.jacobian(theta, X)
    columns = rng.choice(net.n_weights, 150, replace=False)
    h = 1e-6
    for k in columns:
        e = np.zeros(net.n_weights)
        e[k] = h
        numeric = (net.forward(theta + e, X) - net.forward(theta - e, X)) / (2 * h)
        np.testing.assert_allclose(J[:, k], numeric, rtol=1e-5, atol=1e-10)


def test_primal_and_dual_damped_steps_agree():
    from phasemp.learning.mlp import _lm_step

    rng = np.random.default_rng(3)
    for n_rows, n_weights in ((30, 12), (12, 30)):
        J, r = rng.normal(size=(n_rows, n_weights)), rng.normal(size=n_rows)
        primal = _lm_step(J, r, 0.1, J.T @ J)
        dual = J.T @ np.linalg.solve(J @ J.T + 0.1 * np.eye(n_rows), r)
        direct = np.linalg.solve(J.T @ J + 0.1 * np.eye(n_weights), J.T @ r)
        np.testing.assert_allclose(primal, direct, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(_lm_step(J, r, 0.1, J @ J.T), dual, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(dual, direct, rtol=1e-8, atol=1e-12)


def test_every_accepted_levenberg_marquardt_step_lowers_the_loss():
    rng = np.random.default_rng(1)
    X = rng.normal(size=(200, 3))
    target = special.expit(X[:, 0] - X[:, 1] * X[:, 2])
    net = MLP((3, 8, 1))
    theta, hist = train_levenberg_marquardt(net, net.init_weights(rng), (X, target), max_iter=40)
    assert len(hist.loss) == 41 and hist.stop == "max_iter"
    assert np.all(np.diff(hist.loss) < 0)
    assert hist.loss[-1] < 1e-2 * hist.loss[0]
    assert np.mean((net.forward(theta, X) - target) ** 2) == pytest.approx(hist.loss[-1])


def test_training_keeps_the_weights_of_lowest_validation_error(fitted):
    hist = fitted.history_
    assert np.all(np.diff(hist.loss) < 0)
    assert len(hist.val_loss) == len(hist.loss)
    assert hist.val_loss[hist.best] == min(hist.val_loss)


def test_the_same_seed_gives_the_same_estimator(data):
    train, profiles, _, _ = data
    source = SimpleNamespace(profiles_=profiles)
    first, again, other = (
        PhaseEstimator(**{**SMALL, "max_iter": 3}, seed=seed).fit(train, source)
        for seed in (4, 4, 5)
    )
    np.testing.assert_array_equal(again.weights_, first.weights_)
    assert not np.array_equal(other.weights_, first.weights_)


# ---------------------------------------------------------------- accuracy and causality
def test_recovers_a_known_phase_profile_on_held_out_demonstrations(data, fitted):
    _, _, test, test_profiles = data
    errors = [
        np.mean(np.abs(fitted.predict(d.t, d.y) - p.phase(d.t)))
        for d, p in zip(test, test_profiles, strict=True)
    ]
    assert np.mean(errors) < 0.05


def test_estimates_are_causal_and_in_the_unit_interval(data, fitted):
    demo = data[2][0]
    phase = fitted.predict(demo.t, demo.y)
    assert phase.shape == (demo.n_steps,)
    assert np.all((phase > 0) & (phase < 1))
    changed = demo.y.copy()
    changed[40:] += 0.1
    np.testing.assert_array_equal(fitted.predict(demo.t, changed)[:40], phase[:40])
    np.testing.assert_array_equal(fitted(demo.t[:40], demo.y[:40]), phase[:40])


def test_estimate_on_growing_prefixes_matches_predict_on_the_whole(data, fitted):
    demo, other = data[2][0], data[2][1]
    whole = fitted.predict(demo.t, demo.y)
    for n in (1, 2, 7, 7, 30, demo.n_steps, demo.n_steps):
        np.testing.assert_allclose(fitted.estimate(demo.t[:n], demo.y[:n]), whole[:n], atol=1e-12)
    np.testing.assert_allclose(
        fitted(other.t, other.y), fitted.predict(other.t, other.y), atol=1e-12
    )
    changed = demo.y.copy()
    changed[3] += 0.05
    np.testing.assert_allclose(
        fitted.estimate(demo.t, changed), fitted.predict(demo.t, changed), atol=1e-12
    )


def test_a_window_longer_than_the_demonstration_is_edge_padded(fitted):
    t, y = np.array([0.0, 0.01, 0.02]), np.array([[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])
    rows = _windows(t, y, 5)
    assert rows.shape == (3, 11)
    np.testing.assert_array_equal(rows[0], [0.0] + [0.0, 1.0] * 5)
    np.testing.assert_array_equal(rows[2], [0.02] + [0.0, 1.0] * 3 + [2.0, 3.0, 4.0, 5.0])
    assert np.all(np.isfinite(fitted.estimate(t, y)))
    assert fitted.predict(t[:1], y[:1]).shape == (1,)


def test_missing_samples_give_nan_for_the_windows_that_hold_them(data, fitted):
    demo = data[2][0]
    y = demo.y.copy()
    y[30, 1] = np.nan
    phase = fitted.predict(demo.t, y)
    assert np.all(np.isnan(phase[30:35])) and np.all(np.isfinite(np.delete(phase, range(30, 35))))


# ---------------------------------------------------------------- files
def test_a_loaded_estimator_gives_identical_outputs(data, fitted, tmp_path):
    path = tmp_path / "estimator.npz"
    fitted.save(path)
    loaded = PhaseEstimator.load(path)
    for demo in data[2]:
        np.testing.assert_array_equal(
            loaded.predict(demo.t, demo.y), fitted.predict(demo.t, demo.y)
        )
    for name in ("loss", "val_loss", "mu", "best", "stop", "rejected"):
        np.testing.assert_array_equal(
            getattr(loaded.history_, name), getattr(fitted.history_, name)
        )
    np.testing.assert_array_equal(loaded.validation_demos_, fitted.validation_demos_)


def _rewrite(src, dst, **changes):
    with np.load(src, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays.update(changes)
    np.savez(dst, **{k: v for k, v in arrays.items() if v is not None})


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        (
            {"format_version": np.array(2)},
            "expected PhaseEstimator format version 1, got version 2",
        ),
        ({"kind": np.array("phasemp.ProMP")}, "expected a file of kind"),
        ({"weights": None}, "missing: weights"),
        ({"weights": np.zeros(7)}, "weights, got shape \\(7,\\)"),
    ],
)
def test_other_versions_and_inconsistent_files_are_refused(fitted, tmp_path, changes, message):
    fitted.save(tmp_path / "good.npz")
    _rewrite(tmp_path / "good.npz", tmp_path / "bad.npz", **changes)
    with pytest.raises(ModelFormatError, match=message):
        PhaseEstimator.load(tmp_path / "bad.npz")


def test_corrupted_and_missing_files_are_refused(fitted, tmp_path):
    fitted.save(tmp_path / "good.npz")
    raw = (tmp_path / "good.npz").read_bytes()
    (tmp_path / "bad.npz").write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ModelFormatError, match="could not read"):
        PhaseEstimator.load(tmp_path / "bad.npz")
    with pytest.raises(ModelFormatError, match="found none"):
        PhaseEstimator.load(tmp_path / "absent.npz")


# ---------------------------------------------------------------- errors
def test_wrong_n_dims_is_refused_with_expected_and_got(fitted):
    with pytest.raises(
        InvalidParameterError, match=r"expected y of shape \(n_steps, 2\).*got shape \(10, 3\)"
    ):
        fitted.predict(np.arange(10) * 0.01, np.zeros((10, 3)))
    with pytest.raises(InvalidParameterError, match="10 times and 9 samples"):
        fitted.predict(np.arange(10) * 0.01, np.zeros((9, 2)))


def test_an_untrained_estimator_raises_not_fitted(tmp_path):
    estimator = PhaseEstimator()
    with pytest.raises(NotFittedError, match="expected a fitted PhaseEstimator"):
        estimator.predict(np.arange(5) * 0.01, np.zeros((5, 2)))
    with pytest.raises(NotFittedError):
        estimator.save(tmp_path / "x.npz")


def test_a_promp_gives_the_ith_demonstration_its_ith_profile(data):
    from phasemp.learning.phase_estimator import _target_phases

    train = data[0][:8]
    promp = ProMP().fit(train)
    for demo, phase, profile in zip(
        train, _target_phases(train, promp), promp.profiles_, strict=True
    ):
        np.testing.assert_array_equal(phase, profile.phase(demo.t))


def test_training_sources_that_do_not_match_are_refused(data):
    train, profiles, _, _ = data
    with pytest.raises(NotFittedError, match="expected the ProMP fitted"):
        PhaseEstimator(**SMALL).fit(train, ProMP())
    with pytest.raises(
        InvalidParameterError, match="expected the ProMP's 21 training demo.*got 22"
    ):
        PhaseEstimator(**SMALL).fit(train, SimpleNamespace(profiles_=profiles[:-1]))
    with pytest.raises(InvalidParameterError, match="expected window an integer >= 1, got 0"):
        PhaseEstimator(window=0)
    with pytest.raises(InvalidParameterError, match="expected activation one of tanh, logistic"):
        PhaseEstimator(activation="relu")


# ---------------------------------------------------------------- recognition
@pytest.fixture(scope="module")
def library():
    from phasemp.learning.recognition import MovementLibrary

    a, _ = known_profiles(2, 10, "a")
    b, _ = known_profiles(3, 10, "b")
    b = [Demonstration(d.t, d.y[:, ::-1], "b") for d in b]
    return MovementLibrary.fit({"a": a, "b": b}), a + b


def test_a_library_gives_each_demonstration_its_class_profile(library):
    lib, demos = library
    estimator = PhaseEstimator(**{**SMALL, "max_iter": 3}).fit(demos, lib)
    assert estimator.n_dims_ == 2
    from phasemp.learning.phase_estimator import _target_phases

    phases = _target_phases(demos, lib)
    np.testing.assert_array_equal(phases[12], lib.model("b").profiles_[2].phase(demos[12].t))
    with pytest.raises(InvalidParameterError, match="at most 10 demonstrations labelled 'a'"):
        estimator.fit(demos + demos[:1], lib)


def test_recognition_accepts_the_estimator_as_phase_estimate(library):
    lib, demos = library
    estimator = PhaseEstimator(**{**SMALL, "max_iter": 20}).fit(demos, lib)
    result = lib.recognize(demos[13].t, demos[13].y, method="estimate", phase_estimate=estimator)
    assert result.class_posterior.shape == (demos[13].n_steps, 2)
    assert result.label == "b"
    stream = lib.stream("estimate", estimator)
    for t, y in zip(demos[13].t, demos[13].y, strict=True):
        posterior = stream.update(t, y).class_posterior
    np.testing.assert_allclose(posterior, result.class_posterior[-1], rtol=1e-9, atol=1e-12)
