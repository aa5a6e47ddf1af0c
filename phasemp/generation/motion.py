"""Motion: the one record a planning pipeline passes from step to step.

docs/design.md, "Motions a robot executes". A :class:`Motion` holds what it came from (the
learned ProMP, the robot, the goals, the limits, the obstacles) and what the steps chose (the
weights, the phase profile, each goal's phase) with the solvers' statistics. The motion is
``q(t) = Psi(phase(t)) w`` with ``t = 0`` at its start; its time derivatives are exact (the chain
rule through the phase profile, up to the jerk). :meth:`Motion.check` resamples it at a
controller's rate against its limits and obstacles; :meth:`Motion.sample` exports the samples.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from types import MappingProxyType
from typing import Any

import numpy as np
import pinocchio as pin

from phasemp.errors import InvalidParameterError
from phasemp.generation.solver_cache import cached
from phasemp.generation.solver_stats import SolverStats
from phasemp.generation.trajectory import JointTrajectory
from phasemp.kinematics.clearance import ClearanceReport, CollisionChecker
from phasemp.kinematics.limits import DERIVATIVE_NAMES, RobotLimits
from phasemp.kinematics.obstacles import Obstacle
from phasemp.kinematics.robot import RobotModel
from phasemp.learning.covariance import covariance_factor
from phasemp.learning.phase import BetaPhase
from phasemp.learning.promp import ProMP
from phasemp.via_points import CartesianViaPoint, JointViaPoint, ViaPoint

__all__ = ["LimitCheck", "Motion", "MotionCheck"]

QUANTITIES = ("position", *DERIVATIVE_NAMES)


@dataclass(frozen=True)
class LimitCheck:
    """The worst ratio of a motion to its limits, per quantity and joint.

    Attributes:
        ratios: Shape (4, n_q): row 0 the largest ``|q - middle| / half range`` of the position
            limits (1 at a limit), rows 1-3 the largest ``|qd| / velocity``, ``|qdd| /
            acceleration`` and ``|qddd| / jerk`` over the samples.
        rate: Samples per second of the check, in [Hz].
    """

    ratios: np.ndarray
    rate: float

    @property
    def worst(self) -> tuple[str, int, float]:
        """The quantity, joint index and ratio of the largest ratio."""
        k, j = np.unravel_index(int(np.argmax(self.ratios)), self.ratios.shape)
        return QUANTITIES[k], int(j), float(self.ratios[k, j])

    @property
    def within(self) -> bool:
        """Whether every ratio is at most 1 (to 1e-9)."""
        return bool(self.ratios.max() <= 1.0 + 1e-9)


@dataclass(frozen=True)
class MotionCheck:
    """A motion checked at a controller's rate: limits by exact derivatives, clearance.

    Attributes:
        limits: The worst ratios to the limits.
        clearance: Exact distances to the obstacles and between the SRDF's pairs, or ``None``
            when the motion has neither.
    """

    limits: LimitCheck
    clearance: ClearanceReport | None

    @property
    def ok(self) -> bool:
        """Whether every limit holds and every pair keeps its margin at every sample."""
        return self.limits.within and (self.clearance is None or self.clearance.clear)


@dataclass(frozen=True, eq=False)
class Motion:
    """A motion of a robot from a learned ProMP, with what it must meet and what was chosen.

    Attributes:
        promp: The learned joint-space ProMP the motion comes from (its prior), in [rad].
        robot: The robot.
        goals: The joint and Cartesian via-points the motion meets, as given.
        limits: The joint limits the motion is checked against.
        weights: The motion's weights, shape (n_weights,), dimension-major.
        profile: The phase profile: onset ``delta1`` [s] after the start, ``duration`` [s],
            shape ``(a, b)``.
        goal_phases: The phase at which each goal is met, shape (n_goals,).
        obstacles: Obstacles in the world frame.
        margin: Clearance kept from obstacles and between the robot's own pairs, in [m].
        start: The configuration the motion starts at, shape (n_q,), in [rad], or ``None``.
        rest: Whether the motion starts and ends at rest (zero velocity and acceleration).
        conditioned: The ProMP conditioned on the goals (a distribution around the motion), or
            ``None`` before conditioning.
        stats: Solver statistics by step name (``"path"``, ``"timing"``, ...).
        rounds: How many times verification refined the motion.
    """

    promp: ProMP
    robot: RobotModel
    goals: tuple[ViaPoint, ...]
    limits: RobotLimits
    weights: np.ndarray
    profile: BetaPhase
    goal_phases: np.ndarray
    obstacles: tuple[Obstacle, ...] = ()
    margin: float = 0.02
    start: np.ndarray | None = None
    rest: bool = True
    conditioned: ProMP | None = None
    stats: Mapping[str, SolverStats] = field(default_factory=dict)
    rounds: int = 0

    def __post_init__(self) -> None:
        for name in ("weights", "goal_phases", "start"):
            value = getattr(self, name)
            if value is not None:
                array = np.array(value, dtype=float)
                array.flags.writeable = False
                object.__setattr__(self, name, array)
        object.__setattr__(self, "stats", MappingProxyType(dict(self.stats)))

    def __reduce__(self) -> tuple[type[Motion], tuple[Any, ...]]:
        """Pickle as the fields (the robot by reference), without what is cached from them."""
        values = [getattr(self, f.name) for f in fields(self)]
        return Motion, tuple(dict(v) if isinstance(v, MappingProxyType) else v for v in values)

    def replaced(self, **changes: Any) -> Motion:
        """A new motion with some fields changed (this one is unchanged)."""
        return replace(self, **changes)

    @property
    def duration(self) -> float:
        """Time from the start to the end of the motion, in [s] (onset plus movement)."""
        return float(self.profile.t_end)

    @property
    def mahalanobis(self) -> float:
        """``(w - mean_w)^T cov_w^-1 (w - mean_w)`` of the weights under the learned ProMP."""
        L = covariance_factor(self.promp.cov_w_)
        z = np.linalg.lstsq(L, self.weights - self.promp.mean_w_, rcond=None)[0]
        return float(z @ z)

    def states(self, t: np.ndarray, max_derivative: int = 3) -> list[np.ndarray]:
        """Positions and time derivatives at times ``t`` (n,) [s]: a list of (n, n_q) arrays."""
        return self._model.mean_and_derivatives(t, max_derivative, self.profile)

    def times(self, rate: float = 1000.0) -> np.ndarray:
        """Sample times from 0 at ``rate`` [Hz], the last one at or just past the end, (n,) [s]."""
        if not (np.isfinite(rate) and rate > 0.0):
            raise InvalidParameterError(f"expected a rate > 0 in [Hz], got {rate!r}")
        n = int(math.ceil(self.duration * rate - 1e-9)) + 1
        return np.arange(n) / float(rate)

    def sample(self, rate: float = 1000.0) -> JointTrajectory:
        """The motion sampled at ``rate`` [Hz] by its exact derivatives (needs no ProMP).

        Returns:
            A :class:`~phasemp.generation.trajectory.JointTrajectory` from t = 0 to the end.
        """
        t = self.times(rate)
        q, qd, qdd, qddd = self.states(t)
        return JointTrajectory(self.robot.joint_names, t, q, qd, qdd, qddd)

    def check(self, rate: float = 1000.0) -> MotionCheck:
        """The motion checked at ``rate`` [Hz] against its limits and for clearance.

        Returns:
            The worst ratio to each limit per joint and derivative, and the exact clearance
            report (obstacles and the SRDF's pairs) when there is something to check.

        Raises:
            InvalidParameterError: A rate that is not positive, or limits without velocity,
                acceleration or jerk.
        """
        t, states = self._sampled(rate)
        clearance = None
        if self.obstacles or self._self_pairs:
            checker = cached(
                ("clearance", self.robot, _content(self.obstacles)),
                lambda: CollisionChecker(self.robot, self.obstacles),
            )
            margins = self.self_margins()
            clearance = checker.check(t, states[0], states[1], self.margin, margins)
        return MotionCheck(self._ratios(states, rate), clearance)

    def check_limits(self, rate: float = 1000.0) -> LimitCheck:
        """The worst ratios to the limits at ``rate`` [Hz] (as :meth:`check`), no clearance."""
        return self._ratios(self._sampled(rate)[1], rate)

    def _sampled(self, rate: float) -> tuple[np.ndarray, list[np.ndarray]]:
        """Times and states at ``rate``, kept for the last rate asked.

        The timing step checks the limits of the motion it returns; verification then checks
        that same motion, without sampling it again.
        """
        kept = self._samples.get(float(rate))
        if kept is None:
            t = self.times(rate)
            kept = (t, self.states(t))
            self._samples.clear()
            self._samples[float(rate)] = kept
        return kept

    @cached_property
    def _samples(self) -> dict[float, tuple[np.ndarray, list[np.ndarray]]]:
        return {}

    def _ratios(self, states: list[np.ndarray], rate: float) -> LimitCheck:
        self.limits.require()
        half = 0.5 * (self.limits.upper - self.limits.lower)
        middle = 0.5 * (self.limits.upper + self.limits.lower)
        ratios = [np.abs(states[0] - middle).max(axis=0) / half]
        for k in (1, 2, 3):
            ratios.append(np.abs(states[k]).max(axis=0) / self.limits.of_derivative(k))
        return LimitCheck(np.array(ratios), float(rate))

    def goal_residuals(self) -> np.ndarray:
        """Each goal's error at its phase, shape (n_goals, 2).

        Column 0 is the position error [m] (norm over the constrained axes) or the largest
        joint error [rad]; column 1 the orientation error [rad].
        """
        out = np.zeros((len(self.goals), 2))
        for i, (goal, phase) in enumerate(zip(self.goals, self.goal_phases, strict=True)):
            q = self._model.mean(phase=[float(phase)])[0]
            if isinstance(goal, JointViaPoint):
                dims = list(goal.dimensions(self.robot.n_q))
                out[i, 0] = float(np.abs(q[dims] - goal.value).max())
                continue
            assert isinstance(goal, CartesianViaPoint)
            T = self.robot.forward_kinematics(q, goal.frame)
            if goal.position is not None:
                out[i, 0] = np.linalg.norm((goal.position - T[:3, 3])[list(goal.position_axes)])
            if goal.rotation is not None:
                error = pin.log3(goal.rotation @ T[:3, :3].T)
                out[i, 1] = np.linalg.norm(error[list(goal.orientation_axes)])
        return out

    def self_margins(self) -> np.ndarray:
        """The clearance each self-collision pair keeps, (n_pairs,) [m], in ``collision_model``.

        The margin, or half the pair's smallest distance on the learned mean where the
        demonstrations bring it nearer than twice the margin (links close by construction).
        """
        if not self._self_pairs:
            return np.zeros(0)
        return np.minimum(self.margin, 0.5 * self._learned_self_distances())

    def _learned_self_distances(self) -> np.ndarray:
        """Smallest exact distance of each self-collision pair on the learned mean, (n,) [m].

        A pair the demonstrations themselves bring within the margin (links that sit close by
        construction) keeps half that distance instead of the margin. The learned mean is
        sampled on the learned reference timing, so the distances depend on what the ProMP
        holds, not on which motion asked first (nor on which copy of the ProMP: a worker
        process receives a copy with every task).
        """
        promp = self.promp

        def measure() -> np.ndarray:
            prior = self.replaced(
                weights=promp.mean_w_, profile=promp.reference_timing_, obstacles=()
            )
            checker = CollisionChecker(self.robot, ())
            t = prior.times(200.0)
            q, qd = prior.states(t, 1)
            # Distances are exact (at the samples evaluated) where they fall below 4 margins.
            return checker.check(t, q, qd, 4.0 * self.margin).pair_distances

        basis = (promp.basis.n_basis, promp.basis.width)
        key = (self.robot, basis, promp.mean_w_.tobytes(), promp.reference_timing_, self.margin)
        return cached(("learned clearance", *key), measure)

    @cached_property
    def _model(self) -> ProMP:
        """The learned ProMP with the motion's weights as its mean (for exact derivatives)."""
        return self.promp.with_weight_distribution(self.weights, self.promp.cov_w_)

    @property
    def _self_pairs(self) -> bool:
        geometry = self.robot.collision_model
        return geometry is not None and len(geometry.collisionPairs) > 0

    def __repr__(self) -> str:
        return (
            f"Motion(robot={self.robot.name!r}, goals={len(self.goals)}, "
            f"duration={self.duration:.3f} s, obstacles={len(self.obstacles)})"
        )


def _content(obstacles: tuple[Obstacle, ...]) -> tuple[tuple[Any, ...], ...]:
    """A key of obstacles by what they are, not by which objects (a worker gets copies)."""
    return tuple(
        (type(o).__name__, *(np.asarray(getattr(o, f.name)).tobytes() for f in fields(o)))
        for o in obstacles
    )
