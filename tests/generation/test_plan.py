"""Tests of plan and its steps (phasemp/generation/plan.py): motions a robot executes."""

from __future__ import annotations

import numpy as np
import pytest

from phasemp.errors import InvalidParameterError, InvalidViaPointError, SolverError
from phasemp.generation import (
    condition_goals,
    new_motion,
    plan,
    refine_path,
    refine_timing,
    verify,
)
from phasemp.kinematics import RobotLimits
from phasemp.kinematics.obstacles import Box, Capsule, Sphere
from phasemp.robots import HOOK_LOOP_PHASE, HOOK_LOOP_POSITION, build_planar_arm
from phasemp.via_points import CartesianViaPoint, JointViaPoint

RATE = 1000.0  # [Hz]
REST_TOL = 1e-9


@pytest.fixture(scope="module")
def loop() -> CartesianViaPoint:
    return CartesianViaPoint(
        HOOK_LOOP_PHASE, position=np.add(HOOK_LOOP_POSITION, [0.03, -0.04, 0.02])
    )


@pytest.fixture(scope="module")
def free(hook, panda, loop):
    """The hook task with its moved loop, no obstacle."""
    return plan(hook, panda, [loop])


def _finite_difference_ratios(motion) -> np.ndarray:
    """Worst |derivative| / limit of the exported samples by central differences, (3, n_q)."""
    traj = motion.sample(RATE)
    dt = 1.0 / RATE
    out, x = [], traj.q
    for k in (1, 2, 3):
        x = np.gradient(x, dt, axis=0)
        out.append(np.abs(x[k:-k]).max(axis=0) / motion.limits.of_derivative(k))
    return np.array(out)


def _assert_executable(motion):
    check = motion.check(RATE)
    assert check.ok, (check.limits.worst, check.clearance)
    assert check.limits.ratios.shape == (4, motion.robot.n_q)
    # Finite differences of the samples also stay within the limits (to the error of the
    # difference quotient, which grows with the order).
    fd = _finite_difference_ratios(motion)
    assert np.all(fd[0] <= 1.0 + 1e-3) and np.all(fd[1] <= 1.0 + 1e-2) and np.all(fd[2] <= 1.05)
    traj = motion.sample(RATE)
    for end in (0, -1):
        assert np.abs(traj.qd[end]).max() <= REST_TOL
        assert np.abs(traj.qdd[end]).max() <= REST_TOL
    residuals = motion.goal_residuals()
    assert np.all(residuals[:, 0] <= 1e-6) and np.all(residuals[:, 1] <= 1e-5)


def test_plan_equals_the_steps_chained_by_hand(hook, panda, loop, free):
    motion = new_motion(hook, panda, [loop])
    by_hand = verify(refine_timing(refine_path(condition_goals(motion))))
    np.testing.assert_array_equal(by_hand.weights, free.weights)
    assert by_hand.profile == free.profile
    np.testing.assert_array_equal(by_hand.goal_phases, free.goal_phases)
    assert set(free.stats) == {"path", "timing"} and free.stats["path"].success


@pytest.mark.parametrize("robot_name", ["panda", "ur5"])
def test_ten_random_reachable_goals_keep_every_limit_at_1khz(
    robot_name, hook, panda, ur5, ur5_promp, reachable_targets
):
    robot, promp = (panda, hook) if robot_name == "panda" else (ur5, ur5_promp)
    for phase, target in reachable_targets(promp, robot, 10, seed=11):
        motion = plan(promp, robot, [CartesianViaPoint(phase, position=target)])
        _assert_executable(motion)


def test_the_motion_meets_its_goal_and_rests_at_both_ends(free, loop):
    _assert_executable(free)
    q = free.states(np.array([free.profile.time_of_phase([free.goal_phases[0]])[0]]), 0)[0][0]
    np.testing.assert_allclose(free.robot.frame_position(q), loop.position, atol=1e-6)


def test_without_rest_the_ends_may_move(hook, panda, loop):
    moving = plan(hook, panda, [loop], rest=False)
    traj = moving.sample(RATE)
    assert np.abs(traj.qdd[0]).max() > 1e-3  # the learned mean is not at rest: Psi'(0) w != 0
    assert moving.check(RATE).limits.within


def test_an_obstacle_on_the_mean_path_is_avoided_by_the_margin(hook, panda, loop, free):
    t = free.times(RATE)
    q = free.states(t, 0)[0]
    centre = panda.frame_position(q[int(0.75 * len(q))])
    obstacle = Sphere(centre, 0.03)
    assert free.replaced(obstacles=(obstacle,)).check(RATE).clearance.min_distance < 0.0
    avoided = plan(hook, panda, [loop], obstacles=[obstacle], margin=0.02)
    clearance = avoided.check(RATE).clearance
    assert clearance.obstacle_distances[0] >= 0.02
    assert avoided.mahalanobis > free.mahalanobis  # the detour costs likelihood
    _assert_executable(avoided)
    # Spheres that cover the exact check's hulls and rows that cover the chords between the
    # grid's phases: the exact check passes on the first solve, by the sequential QPs.
    assert avoided.rounds == 0 and avoided.stats["path"].solver == "sqp"


@pytest.mark.parametrize("kind", ["Box", "Capsule"])
def test_boxes_and_capsules_on_the_mean_path_are_avoided_too(hook, panda, loop, free, kind):
    q = free.sample(RATE).q
    c = panda.frame_position(q[int(0.75 * len(q))])
    obstacle = (
        Box(c, [0.02, 0.02, 0.02])
        if kind == "Box"
        else Capsule(c - [0.0, 0.03, 0.0], c + [0.0, 0.03, 0.0], 0.02)
    )
    assert free.replaced(obstacles=(obstacle,)).check(RATE).clearance.min_distance < 0.0
    avoided = plan(hook, panda, [loop], obstacles=[obstacle])
    assert avoided.check(RATE).clearance.obstacle_distances[0] >= avoided.margin
    assert avoided.rounds == 0


def test_an_obstacle_off_the_path_changes_nothing(hook, panda, loop, free):
    far = Sphere([0.0, 2.0, 2.0], 0.1)
    with_far = plan(hook, panda, [loop], obstacles=[far])
    np.testing.assert_allclose(
        with_far.weights, free.weights, atol=1e-6 * np.abs(free.weights).max()
    )
    assert with_far.profile.duration == pytest.approx(free.profile.duration, rel=1e-6)


def test_a_goal_pulling_the_hand_to_the_base_keeps_the_srdf_pairs_apart(hook, panda):
    base_goal = CartesianViaPoint(0.5, position=[0.25, 0.0, 0.12])  # 25 cm from the base axis
    motion = plan(hook, panda, [base_goal])
    clearance = motion.check(RATE).clearance
    assert clearance.min_distance >= motion.margin
    assert motion.goal_residuals()[0, 0] <= 1e-6


def test_start_makes_the_motion_start_there(hook, panda, loop):
    q0 = hook.mean([0.0])[0] + 0.05
    motion = plan(hook, panda, [loop], start=q0)
    np.testing.assert_allclose(motion.sample(RATE).q[0], q0, atol=1e-6)
    _assert_executable(motion)


def test_an_obstacle_covering_the_goal_raises_solver_error_saying_so(hook, panda, loop):
    with pytest.raises(SolverError, match="obstacle covers the goal") as info:
        plan(hook, panda, [loop], obstacles=[Sphere(loop.position, 0.05)])
    assert info.value.status == "infeasible"


def test_limits_too_tight_for_a_goal_time_raise_solver_error_saying_so(hook, panda, loop, free):
    early = CartesianViaPoint(loop.phase, position=loop.position, time=0.2)
    with pytest.raises(SolverError, match="too tight for its time") as info:
        plan(hook, panda, [early])
    assert "no earlier than" in str(info.value) and info.value.status == "infeasible"
    t_goal = float(free.profile.time_of_phase([loop.phase])[0]) * 1.3
    timed = plan(hook, panda, [CartesianViaPoint(loop.phase, position=loop.position, time=t_goal)])
    assert timed.profile.phase([t_goal])[0] == pytest.approx(loop.phase, abs=1e-6)


def test_a_free_phase_goal_is_met_within_its_bounds(hook, panda):
    q = hook.mean([0.55])[0]
    target = panda.frame_position(q) + [0.0, 0.02, 0.0]
    goal = CartesianViaPoint(0.5, position=target, phase_bounds=(0.4, 0.7))
    motion = plan(hook, panda, [goal])
    assert 0.4 <= motion.goal_phases[0] <= 0.7
    assert motion.goal_residuals()[0, 0] <= 1e-6


def test_a_start_outside_the_position_limits_raises(hook, panda, loop):
    q0 = hook.mean([0.0])[0]
    q0[3] = panda.limits.upper[3] + 0.1
    with pytest.raises(
        InvalidParameterError, match="start within the position limits.*panda_joint4"
    ):
        plan(hook, panda, [loop], start=q0)


def test_bad_input_gets_a_phasemp_error_and_changes_nothing(
    hook, panda, ur5, ur5_promp, loop, planar_promp
):
    mean_before = hook.mean_w_.copy()
    no_jerk = RobotLimits(
        ur5.joint_names,
        ur5.limits.lower,
        ur5.limits.upper,
        ur5.limits.velocity,
        np.ones(6),
        sources={"position": "t", "velocity": "t", "acceleration": "t"},
    )
    with pytest.raises(InvalidParameterError, match="expected jerk limits"):
        plan(ur5_promp, ur5, [], limits=no_jerk)
    with pytest.raises(InvalidParameterError, match="n_dims = robot.n_q = 6"):
        plan(hook, ur5, [loop])
    with pytest.raises(InvalidViaPointError, match="dimensions within 0..6"):
        plan(hook, panda, [JointViaPoint(0.5, np.zeros(8))])
    with pytest.raises(InvalidViaPointError, match="velocity goal"):
        plan(hook, panda, [JointViaPoint(0.5, np.zeros(7), derivative=1)])
    with pytest.raises(InvalidParameterError, match="margin"):
        plan(hook, panda, [loop], margin=-0.01)
    with pytest.raises(InvalidParameterError, match="obstacles as Sphere, Box or Capsule"):
        plan(hook, panda, [loop], obstacles=["a ball"])
    planar = build_planar_arm([0.3, 0.3])  # no acceleration or jerk limits
    with pytest.raises(InvalidParameterError, match="expected acceleration, jerk limits"):
        new_motion(planar_promp, planar)
    with pytest.raises(InvalidParameterError, match=r"non-positive|positive velocity"):
        panda.limits.replaced(velocity=0.0)
    np.testing.assert_array_equal(hook.mean_w_, mean_before)
