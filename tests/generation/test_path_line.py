"""Tests of the path program's variables in whitened weights (path_line.py)."""

from __future__ import annotations

import numpy as np
import scipy.sparse

from phasemp.generation.path_line import Linearisation, WhitenedLine, path_layout
from phasemp.learning.basis import GaussianBasis


def test_the_bound_of_each_rows_jacobian_is_never_below_its_l1_norm():
    rng = np.random.default_rng(0)
    J = scipy.sparse.random(40, 25, density=0.2, random_state=1, format="csr")
    J.data = rng.normal(size=J.data.size)
    T = rng.normal(size=(25, 7))
    lin = Linearisation(np.zeros(40), J, T)
    exact = np.abs(J @ T).sum(axis=1)
    assert np.all(lin.bound >= exact - 1e-12)
    assert np.any(lin.bound > exact * 1.01)  # a bound, not the norm: signs cancel
    np.testing.assert_allclose(lin.rows(np.array([3, 17])), (J @ T)[[3, 17]])


def test_the_variables_are_the_weights_and_their_configurations_at_the_goals_and_grid():
    n_q, n_basis, grid = 3, 5, 4
    rows = (np.arange(2), np.zeros(2, dtype=bool))
    goals = (("cartesian", 7, (0, 1, 2), ()), ("joint", (0,)))
    layout = path_layout(n_q, n_basis, 0.1, goals, grid, rows)
    rng = np.random.default_rng(4)
    mean, L = rng.normal(size=n_q * n_basis), np.tril(rng.normal(size=(15, 15))) + 4 * np.eye(15)
    phases, z = np.array([0.3, 0.8]), rng.normal(size=n_q * n_basis)
    x = WhitenedLine(layout, phases, (mean, L)).x(z)
    w = mean + L @ z
    Wt = w.reshape(n_q, n_basis).T
    basis = GaussianBasis(n_basis, 0.1)
    np.testing.assert_allclose(x[:15], w)
    np.testing.assert_allclose(x[15:17], phases)
    np.testing.assert_allclose(x[17:20], basis.features([0.3])[0] @ Wt)  # the Cartesian goal's
    grid_q = basis.features(np.linspace(0.0, 1.0, grid)) @ Wt
    np.testing.assert_allclose(x[20:], grid_q.ravel())
