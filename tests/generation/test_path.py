"""Tests of the path step (phasemp/generation/path.py): exact goals, limits, free phases."""

from __future__ import annotations

import numpy as np
import pytest

from phasemp.errors import InvalidParameterError, SolverError
from phasemp.generation import condition_goals, new_motion, refine_path
from phasemp.kinematics.obstacles import Sphere
from phasemp.via_points import CartesianViaPoint, JointViaPoint


def _path(hook, panda, goals, **kwargs):
    return refine_path(condition_goals(new_motion(hook, panda, goals, **kwargs)))


def test_full_pose_and_joint_goals_are_met_exactly(hook, panda):
    q = hook.sample(1, phase=[0.3, 0.7], rng=1)[0]
    T = panda.forward_kinematics(q[0])
    goals = [
        CartesianViaPoint(0.3, position=T[:3, 3], rotation=T[:3, :3], position_cov=1e-4),
        JointViaPoint(0.7, q[1][:3], dims=(0, 1, 2), cov=1e-3),
    ]
    motion = _path(hook, panda, goals)
    residuals = motion.goal_residuals()
    assert residuals[0, 0] <= 1e-8 and residuals[0, 1] <= 1e-7  # met, whatever the covariance
    assert residuals[1, 0] <= 1e-8


def test_the_exact_path_is_at_least_as_likely_as_its_conditioned_warm_start(hook, panda):
    target = panda.frame_position(hook.mean([0.5])[0]) + [0.05, 0.0, -0.03]
    motion = new_motion(hook, panda, [CartesianViaPoint(0.5, position=target)])
    warm = condition_goals(motion)
    exact = refine_path(warm)
    assert exact.mahalanobis <= warm.mahalanobis * (1.0 + 1e-6)


def test_position_limits_hold_on_the_grid(hook, panda):
    q = hook.mean(np.linspace(0.0, 1.0, 200))
    tight = panda.limits.replaced(
        upper=np.maximum(q.max(axis=0) - 0.03, q.min(axis=0) + 0.1), source="t"
    )
    motion = _path(hook, panda, [], limits=tight)
    grid = motion.promp.with_weight_distribution(motion.weights, hook.cov_w_).mean(
        np.linspace(0, 1, 30)
    )
    assert np.all(grid <= tight.upper + 1e-8)
    assert np.any(grid >= tight.upper - 1e-6)  # active


def test_a_free_phase_is_chosen_within_its_bounds(hook, panda):
    target = panda.frame_position(hook.mean([0.62])[0])
    goal = CartesianViaPoint(0.45, position=target, phase_bounds=(0.4, 0.8))
    motion = _path(hook, panda, [goal])
    assert 0.4 <= motion.goal_phases[0] <= 0.8
    assert motion.goal_phases[0] == pytest.approx(0.62, abs=0.05)  # where the prior passes
    assert motion.goal_residuals()[0, 0] <= 1e-8


def test_an_unreachable_target_raises_solver_error_with_the_status(hook, panda):
    far = CartesianViaPoint(0.5, position=[2.5, 0.0, 0.5])
    with pytest.raises(SolverError) as info:
        _path(hook, panda, [far])
    assert info.value.status and info.value.status != "Solve_Succeeded"
    assert "most violated constraints are the goals" in str(info.value)


def test_bad_settings_raise(hook, panda):
    motion = condition_goals(new_motion(hook, panda))
    for kwargs in ({"grid": 1}, {"inflation": -0.1}):
        with pytest.raises(InvalidParameterError):
            refine_path(motion, **kwargs)


def test_with_an_obstacle_the_sqp_meets_every_row_and_matches_ipopt(hook, panda):
    """The sequential QPs end where IPOPT ends on the same program, every row met."""
    phase = 0.7
    target = panda.frame_position(hook.mean([0.5])[0]) + [0.05, 0.0, -0.03]
    obstacle = Sphere(panda.frame_position(hook.mean([phase])[0]), 0.03)
    by_sqp = _path(hook, panda, [CartesianViaPoint(0.5, position=target)], obstacles=[obstacle])
    # A free phase in bounds too narrow to matter makes the same program one for IPOPT.
    pinned = CartesianViaPoint(0.5, position=target, phase_bounds=(0.5, 0.5 + 1e-12))
    by_ipopt = _path(hook, panda, [pinned], obstacles=[obstacle])
    assert by_sqp.stats["path"].solver == "sqp" and by_ipopt.stats["path"].solver == "ipopt"
    assert by_sqp.goal_residuals()[0, 0] <= 1e-8
    assert by_sqp.mahalanobis == pytest.approx(by_ipopt.mahalanobis, rel=1e-5)
