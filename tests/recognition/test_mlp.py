"""Tests of the network and its training (phasemp/recognition/mlp.py)."""

import numpy as np
import pytest
from scipy import special

from phasemp.recognition.mlp import MLP, _lm_step, train_levenberg_marquardt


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


def test_primal_and_dual_damped_steps_agree_with_and_without_weight_decay():
    rng = np.random.default_rng(3)
    for n_rows, n_weights in ((30, 12), (12, 30)):
        J, r = rng.normal(size=(n_rows, n_weights)), rng.normal(size=n_rows)
        theta = rng.normal(size=n_weights)
        for decay in (0.0, 0.7):
            # The Gauss-Newton step of |r|^2 + decay |theta|^2, damped by mu = 0.1.
            direct = np.linalg.solve(
                J.T @ J + (0.1 + decay) * np.eye(n_weights), J.T @ r + decay * theta
            )
            primal = _lm_step(J, r, 0.1, J.T @ J, decay, theta)
            dual = _lm_step(J, r, 0.1, J @ J.T, decay, theta)
            np.testing.assert_allclose(primal, direct, rtol=1e-9, atol=1e-12)
            np.testing.assert_allclose(dual, direct, rtol=1e-8, atol=1e-12)


def test_weight_decay_shrinks_the_weights_and_its_loss_decreases():
    rng = np.random.default_rng(2)
    X = rng.normal(size=(60, 3))
    target = special.expit(X[:, 0] - X[:, 1] * X[:, 2])
    net = MLP((3, 8, 1))
    start = net.init_weights(rng)
    free, _ = train_levenberg_marquardt(net, start, (X, target), max_iter=30)
    decayed, hist = train_levenberg_marquardt(
        net, start, (X, target), max_iter=30, weight_decay=1.0
    )
    assert np.all(np.diff(hist.loss) < 0)
    assert decayed @ decayed < 0.5 * (free @ free)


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


def test_layers_are_views_of_the_flat_weights_in_their_documented_order():
    net = MLP((5, 4, 3, 1))
    theta = np.random.default_rng(3).normal(size=net.n_weights)
    layers = net.layers(theta)
    assert [W.shape for W, _ in layers] == [(4, 5), (3, 4), (1, 3)]
    flat = np.concatenate([np.concatenate([W.ravel(), b]) for W, b in layers])
    np.testing.assert_array_equal(flat, theta)
    assert all(np.shares_memory(W, theta) and np.shares_memory(b, theta) for W, b in layers)


@pytest.mark.parametrize("activation", ["tanh", "logistic"])
def test_one_row_gives_its_row_of_the_batch(activation):
    rng = np.random.default_rng(4)
    net = MLP((41, 40, 20, 10, 1), activation)
    theta = net.init_weights(rng) + 0.1 * rng.normal(size=net.n_weights)
    X = rng.normal(size=(50, 41))
    layers = net.layers(theta)
    rows = np.concatenate([net.outputs(layers, X[i : i + 1]) for i in range(len(X))])
    np.testing.assert_allclose(rows, net.forward(theta, X), rtol=0, atol=1e-14)
    assert rows.shape == (50,) and np.all((rows > 0) & (rows < 1))
