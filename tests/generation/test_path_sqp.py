"""Tests of the path program's sequential QPs (path_sqp.py): rows left out, determinism."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse

from phasemp.generation import condition_goals, new_motion, refine_path
from phasemp.generation.path_line import Linearisation
from phasemp.generation.path_sqp import _qp, _reachable
from phasemp.generation.solver_cache import clear_solvers
from phasemp.kinematics.obstacles import Sphere
from phasemp.via_points import CartesianViaPoint


def test_rows_out_of_reach_change_neither_the_step_nor_the_multipliers():
    rng = np.random.default_rng(5)
    n, m = 8, 120
    A = rng.normal(size=(m, n))
    g = np.r_[0.0, 0.0, rng.uniform(-0.5, 30.0, size=m - 2)]  # some violated, most far
    lo, hi = np.r_[0.0, 0.0, np.zeros(m - 2)], np.r_[0.0, 0.0, np.full(m - 2, np.inf)]
    hard = np.r_[True, True, np.zeros(m - 2, dtype=bool)]
    z, radius, weight = rng.normal(size=n), 0.5, 1e3
    lin = Linearisation(g, scipy.sparse.csr_matrix(A), np.eye(n))
    rows, A_rows = _reachable(lin, (lo, hi), hard, radius)
    assert 2 < rows.size < m // 2
    np.testing.assert_allclose(A_rows, A[rows])
    every = _qp(z, (A, g, hard), (lo, hi), radius, weight)
    some = _qp(z, (A[rows], g[rows], hard[rows]), (lo[rows], hi[rows]), radius, weight)
    assert every is not None and some is not None
    np.testing.assert_allclose(some[0], every[0], atol=1e-9)
    np.testing.assert_allclose(some[1], every[1][rows], rtol=1e-6, atol=1e-6)
    assert np.all(np.delete(every[1], rows) == 0.0)


def test_the_same_request_gives_the_same_path_with_or_without_built_solvers(hook, panda):
    target = panda.frame_position(hook.mean([0.5])[0]) + [0.05, 0.0, -0.03]
    sphere = Sphere(panda.frame_position(hook.mean([0.7])[0]), 0.03)
    motion = new_motion(hook, panda, [CartesianViaPoint(0.5, position=target)], obstacles=[sphere])
    warm = condition_goals(motion)
    first = refine_path(warm)
    again = refine_path(warm)
    clear_solvers()
    rebuilt = refine_path(warm)
    assert first.stats["path"].solver == "sqp"
    assert np.array_equal(first.weights, again.weights)
    assert np.array_equal(first.weights, rebuilt.weights)


def test_stopped_by_its_tangential_step_the_sqp_ends_where_ipopt_ends(hook, panda):
    """The split stop (tangential gain below 1e-7, then Newton onto the active rows) costs
    no more than 1e-6 of the objective against IPOPT's solve of the same program."""
    target = panda.frame_position(hook.mean([0.5])[0]) + [0.05, 0.0, -0.03]
    sphere = Sphere(panda.frame_position(hook.mean([0.3])[0]), 0.03)
    results = []
    for bounds in (None, (0.5, 0.5 + 1e-12)):  # a free phase in bounds too narrow to matter
        goal = CartesianViaPoint(0.5, position=target, phase_bounds=bounds)
        motion = new_motion(hook, panda, [goal], obstacles=[sphere])
        results.append(refine_path(condition_goals(motion)))
    by_sqp, by_ipopt = results
    assert by_sqp.stats["path"].solver == "sqp" and by_ipopt.stats["path"].solver == "ipopt"
    assert by_sqp.goal_residuals()[0, 0] <= 1e-9
    assert by_sqp.mahalanobis == pytest.approx(by_ipopt.mahalanobis, rel=1e-6)
