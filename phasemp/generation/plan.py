"""Planning a motion a robot executes: one call, or its steps one by one on a :class:`Motion`.

docs/design.md, "Motions a robot executes". ``plan(model, robot, goals, ...)`` is exactly::

    motion = new_motion(model, robot, goals, limits=..., obstacles=..., start=..., rest=...)
    motion = condition_goals(motion)   # Gaussian conditioning: joint goals, rest, start, then
                                       # the iterated Cartesian update (the warm start)
    motion = refine_path(motion)       # exact goals, position limits, clearance (IPOPT)
    motion = refine_timing(motion)     # profile under velocity, acceleration, jerk limits
    motion = verify(motion)            # 1 kHz check of limits and exact distances; refines

Each step takes a motion and returns a new one.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike

from phasemp.errors import InvalidParameterError, InvalidViaPointError, SolverError
from phasemp.generation.motion import Motion
from phasemp.generation.path import refine_path
from phasemp.generation.timing import refine_timing
from phasemp.generation.timing_nlp_data import timing_prior
from phasemp.kinematics.limits import RobotLimits
from phasemp.kinematics.obstacles import Obstacle, checked_obstacles
from phasemp.kinematics.robot import RobotModel
from phasemp.kinematics.task_space import condition_on_cartesian
from phasemp.learning.phase import BetaPhase
from phasemp.learning.promp import ProMP
from phasemp.threads import one_blas_thread
from phasemp.via_points import CartesianViaPoint, JointViaPoint, ViaPoint

__all__ = ["condition_goals", "new_motion", "plan", "verify"]

_HARD = 1e-12  # variance of the rest and start conditions, in [rad^2] (or [rad^2/phase^2])


def new_motion(
    promp: ProMP,
    robot: RobotModel,
    goals: ViaPoint | Iterable[ViaPoint] = (),
    *,
    limits: RobotLimits | None = None,
    obstacles: Obstacle | Iterable[Obstacle] = (),
    start: ArrayLike | None = None,
    rest: bool = True,
    margin: float = 0.02,
) -> Motion:
    """A motion request, checked: the learned ProMP's mean, the learned mean timing.

    Args:
        promp: A fitted joint-space ProMP over the robot's joints, in [rad].
        robot: The robot.
        goals: Joint (position) and Cartesian via-points, each at a fixed phase, a free phase
            within bounds or a time (see :mod:`phasemp.via_points`).
        limits: The limits to keep; defaults to ``robot.limits``. Must have velocity,
            acceleration and jerk limits.
        obstacles: Spheres, boxes and capsules in the world frame.
        start: Configuration the motion must start at, shape (n_q,), in [rad].
        rest: Start and end with zero velocity and acceleration.
        margin: Clearance from obstacles and between the robot's own pairs, in [m] (>= 0).

    Returns:
        The motion before any step.

    Raises:
        InvalidParameterError: A ProMP of another dimension than the robot, missing or bad
            limits, a start of the wrong shape or outside the position limits, a bad margin,
            or something that is not an obstacle.
        InvalidViaPointError: Goals that are not via-points, velocity goals, or goals of
            another dimension.
        UnknownNameError: A goal's frame the robot does not have.
    """
    _ = promp.n_weights  # NotFittedError for a model not fitted yet
    if promp.n_dims_ != robot.n_q:
        raise InvalidParameterError(
            f"expected a joint-space ProMP with n_dims = robot.n_q = {robot.n_q} "
            f"({robot.name}), got n_dims = {promp.n_dims_}"
        )
    checked = (robot.limits if limits is None else limits).check_joints(robot.n_q).require()
    goal_list = _checked_goals(robot, goals)
    if not (np.isfinite(margin) and margin >= 0.0):
        raise InvalidParameterError(f"expected a margin >= 0 in [m], got {margin!r}")
    q0 = None if start is None else _checked_start(robot, checked, start)
    mean, _ = timing_prior(promp)
    a, b = promp.shape_
    profile = BetaPhase(a, b, 0.0, float(mean[0]) - promp.t_ref_, promp.t_ref_)
    return Motion(
        promp,
        robot,
        tuple(goal_list),
        checked,
        promp.mean_w_,
        profile,
        np.array([g.phase for g in goal_list], dtype=float),
        checked_obstacles(obstacles),
        float(margin),
        q0,
        bool(rest),
    )


def condition_goals(motion: Motion) -> Motion:
    """The motion conditioned on its goals: a Gaussian warm start for the exact program.

    The ProMP is conditioned on the joint goals, the rest conditions (``dPsi/dphase w = 0`` at
    phases 0 and 1) and the start, then on the Cartesian goals by the iterated Cartesian update
    (:func:`~phasemp.kinematics.task_space.condition_on_cartesian`), each at its phase (a free
    one at its initial guess).

    Returns:
        A new motion: its weights the conditioned mean, ``conditioned`` the conditioned ProMP.
    """
    promp, n_q = motion.promp, motion.robot.n_q
    rows, targets = [], []
    joint = [g.placed(g.phase) for g in motion.goals if isinstance(g, JointViaPoint)]
    basis = promp.basis
    if motion.rest:
        rows.append(
            basis.design_matrix(basis.features([0.0, 1.0], 1), n_q).reshape(-1, promp.n_weights)
        )
        targets.append(np.zeros(2 * n_q))
    if motion.start is not None:
        rows.append(promp.design_matrix([0.0])[0])
        targets.append(motion.start)
    out = promp.condition(joint) if joint else promp
    if rows:
        H = np.vstack(rows)
        out = out.condition_linear(H, np.concatenate(targets), _HARD * np.eye(H.shape[0]))
    cartesian = [g.placed(g.phase) for g in motion.goals if isinstance(g, CartesianViaPoint)]
    if cartesian:
        out, _ = condition_on_cartesian(out, motion.robot, cartesian)
    return motion.replaced(weights=out.mean_w_, conditioned=out)


@one_blas_thread
def verify(motion: Motion, *, rate: float = 1000.0, max_rounds: int = 4) -> Motion:
    """The motion checked at ``rate`` and refined until its limits and clearances hold.

    Where a position limit is exceeded between the path's grid points the path is solved again
    on a grid twice as fine with the limits moved in by the excess; where the exact distance of
    a pair is below its margin, the link spheres' clearance is raised by the shortfall (plus a
    tenth of the margin) and the path solved again on a twice finer grid (a small obstacle can
    slip between the grid's phases) with every sphere and SRDF pair; the timing is then solved
    again. A motion the exact check finds in collision is never returned.

    Args:
        motion: A planned motion (after :func:`refine_timing`).
        rate: Samples per second of the check, in [Hz].
        max_rounds: Largest number of refinements.

    Returns:
        A new motion that passes the check, ``rounds`` the refinements it took.

    Raises:
        SolverError: The check still fails after ``max_rounds`` refinements; the message names
            the pair and the time (or the joint and the limit).
    """
    inflation, grid, position_margin = 0.0, 30, 0.0
    for rounds in range(max_rounds + 1):
        check = motion.check(rate)
        if check.ok:
            return motion.replaced(rounds=rounds)
        if rounds == max_rounds:
            break
        if not check.limits.within and check.limits.worst[0] == "position":
            excess = float(check.limits.ratios[0].max() - 1.0)
            half = 0.5 * float((motion.limits.upper - motion.limits.lower).min())
            position_margin += excess * half + 1e-6
        if check.clearance is not None and not check.clearance.clear:
            worst = check.clearance.worst
            shortfall = check.clearance.pair_margins[worst] - check.clearance.pair_distances[worst]
            inflation += shortfall + 0.1 * motion.margin
        grid = min(2 * grid, 240)
        motion = refine_path(
            motion,
            grid=grid,
            inflation=inflation,
            pair_horizon=np.inf,
            position_margin=position_margin,
        )
        motion = refine_timing(motion, rate=rate)
    raise SolverError(_failure(check, motion, max_rounds), status="collision")


@one_blas_thread
def plan(
    promp: ProMP,
    robot: RobotModel,
    goals: ViaPoint | Iterable[ViaPoint] = (),
    *,
    limits: RobotLimits | None = None,
    obstacles: Obstacle | Iterable[Obstacle] = (),
    start: ArrayLike | None = None,
    rest: bool = True,
    margin: float = 0.02,
    rate: float = 1000.0,
) -> Motion:
    """A motion of ``robot`` from a learned ProMP that meets ``goals`` within its limits.

    Runs :func:`new_motion`, :func:`condition_goals`, :func:`refine_path`,
    :func:`refine_timing` and :func:`verify` with their defaults; see each for what it does and
    raises. The result keeps every position, velocity, acceleration and jerk limit and the
    clearance ``margin`` at every sample at ``rate``, by the exact derivatives and distances.

    Returns:
        The motion (see :class:`~phasemp.generation.motion.Motion`).
    """
    motion = new_motion(
        promp,
        robot,
        goals,
        limits=limits,
        obstacles=obstacles,
        start=start,
        rest=rest,
        margin=margin,
    )
    return verify(refine_timing(refine_path(condition_goals(motion)), rate=rate), rate=rate)


def _checked_goals(robot: RobotModel, goals: ViaPoint | Iterable[ViaPoint]) -> list[ViaPoint]:
    items: Sequence[object] = (
        [goals] if isinstance(goals, (JointViaPoint, CartesianViaPoint)) else list(goals)
    )  # noqa: E501
    out: list[ViaPoint] = []
    for goal in items:
        if isinstance(goal, JointViaPoint):
            if goal.derivative != 0:
                raise InvalidViaPointError(
                    "expected position goals (derivative 0): a velocity goal depends on the "
                    "timing plan chooses; condition the ProMP on it with ProMP.condition"
                )
            goal.dimensions(robot.n_q)  # raises for goals of another dimension
        elif isinstance(goal, CartesianViaPoint):
            robot.frame_id(goal.frame)
        else:
            raise InvalidViaPointError(
                f"expected goals as JointViaPoint or CartesianViaPoint, got {type(goal).__name__}"
            )
        out.append(goal)
    return out


def _checked_start(robot: RobotModel, limits: RobotLimits, start: ArrayLike) -> np.ndarray:
    q0 = np.asarray(start, dtype=float)
    if q0.shape != (robot.n_q,) or not np.all(np.isfinite(q0)):
        raise InvalidParameterError(
            f"expected start of shape (n_q,) = ({robot.n_q},), finite, got shape {q0.shape}"
        )
    outside = np.flatnonzero((q0 < limits.lower) | (q0 > limits.upper))
    if outside.size:
        j = int(outside[0])
        raise InvalidParameterError(
            f"expected a start within the position limits, got joint {robot.joint_names[j]!r} "
            f"at {q0[j]:.6g} rad outside [{limits.lower[j]:.6g}, {limits.upper[j]:.6g}] rad"
        )
    return q0


def _failure(check: object, motion: Motion, rounds: int) -> str:
    from phasemp.generation.motion import MotionCheck

    assert isinstance(check, MotionCheck)
    clearance = check.clearance
    if clearance is not None and not clearance.clear:
        a, b = clearance.closest_pair or ("?", "?")
        return (
            f"no motion keeps the margin {motion.margin} m after {rounds} refinements: "
            f"{a} and {b} are {clearance.min_distance:.4g} m apart at t = "
            f"{clearance.closest_time:.4g} s"
        )
    quantity, joint, ratio = check.limits.worst
    return (
        f"no motion keeps its limits after {rounds} refinements: the {quantity} of joint "
        f"{motion.robot.joint_names[joint]!r} reaches {ratio:.6g} times its limit"
    )
