"""The exact clearance check of a sampled motion: Pinocchio's geometry, coal's distances.

docs/design.md, "Motions a robot executes". :class:`CollisionChecker` holds Pinocchio's
collision geometry of the robot with every mesh replaced by its convex hull (a hull contains its
mesh, so a distance is never over-estimated; coal's GJK takes about 1 us per pair against 16-51
us for the meshes, measured on the Panda and the UR5), the obstacles added on the world joint,
and as pairs the SRDF's self-collision pairs plus every robot-obstacle pair.

A motion sampled at its controller's rate is checked at every sample without computing every
distance: a bounding ball per geometry gives a lower bound of each pair's distance at every
sample, and where that bound is below the margin the exact coal distance ``d`` at a sample also
certifies the next ``(d - margin) / (V dt)`` samples, ``V`` a bound on how fast any point of the
two bodies approaches the other (from the joint speeds and the distances of the geometry from
the joint axes, inflated by 10%): conservative advancement.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from phasemp.kinematics.advancement import WindowMax, certified_samples
from phasemp.kinematics.collision import convex_hull, joint_placements, placed
from phasemp.kinematics.obstacles import Obstacle
from phasemp.kinematics.robot import RobotModel

__all__ = ["ClearanceReport", "CollisionChecker"]

_SAFETY = 1.1  # the approach-speed bound is inflated by this factor


@dataclass(frozen=True)
class ClearanceReport:
    """How near a motion comes to obstacles and to itself.

    Attributes:
        min_distance: Smallest distance found over all pairs and samples, in [m] (exact coal
            distances; ``inf`` without pairs).
        closest_pair: Names of the two geometries of ``min_distance`` (an obstacle is named
            ``obstacle_<k>``), or ``None``.
        closest_time: Time of ``min_distance``, in [s], or ``None``.
        obstacle_distances: Smallest distance of the robot to each obstacle, shape
            (n_obstacles,), in [m].

    Distances of pairs that stay farther than the margin plus the checker's horizon are lower
    bounds (from bounding balls), not computed exactly.
        margin: The clearance asked for, in [m].
        n_exact: Number of exact (coal) distances computed.
        pair_distances: Smallest distance of each pair, shape (n_pairs,), in [m] (pairs in the
            checker's order: the SRDF's, then robot-obstacle).
        pair_margins: The clearance each pair had to keep, shape (n_pairs,), in [m].
    """

    min_distance: float
    closest_pair: tuple[str, str] | None
    closest_time: float | None
    obstacle_distances: np.ndarray
    margin: float
    n_exact: int
    pair_distances: np.ndarray
    pair_margins: np.ndarray

    @property
    def clear(self) -> bool:
        """Whether every pair keeps at least its margin at every sample."""
        return bool(np.all(self.pair_distances >= self.pair_margins))

    @property
    def worst(self) -> int:
        """Index of the pair with the smallest distance over its margin (-1 without pairs)."""
        if not self.pair_distances.size:
            return -1
        return int(np.argmin(self.pair_distances - self.pair_margins))


class CollisionChecker:
    """Exact distances between a robot's convex collision geometry, itself and obstacles.

    Args:
        robot: The robot; its ``collision_model`` (and collision pairs from its SRDF).
        obstacles: Obstacles in the world frame.
        horizon: Distance beyond the margin up to which robot-obstacle distances are computed
            exactly (farther ones, and self-collision pairs beyond their margin, are only
            bounded), in [m].
    """

    def __init__(
        self, robot: RobotModel, obstacles: Sequence[Obstacle] = (), horizon: float = 0.1
    ) -> None:
        self.robot, self.horizon = robot, float(horizon)
        self.geometry = pin.GeometryModel()
        source = robot.collision_model
        self.n_robot = 0 if source is None else source.ngeoms
        for obj in [] if source is None else source.geometryObjects:
            shape = obj.geometry
            if isinstance(shape, coal.BVHModelBase):  # a new hull; the robot's mesh untouched
                shape = convex_hull(np.asarray(shape.vertices(), dtype=float))
            self.geometry.addGeometryObject(
                pin.GeometryObject(obj.name, obj.parentJoint, obj.placement, shape)
            )
        for k, obstacle in enumerate(obstacles):
            shape, placement = obstacle.coal_shape()
            self.geometry.addGeometryObject(
                pin.GeometryObject(f"obstacle_{k}", 0, placement, shape)
            )
        self.obstacles = tuple(obstacles)
        pairs = [] if source is None else [(p.first, p.second) for p in source.collisionPairs]
        self.n_self = len(pairs)
        pairs += [(g, self.n_robot + k) for k in range(len(obstacles)) for g in range(self.n_robot)]
        for a, b in pairs:
            self.geometry.addCollisionPair(pin.CollisionPair(a, b))
        self.pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        self._setup_arrays()

    def _setup_arrays(self) -> None:
        """Per geometry: its ball in its joint's frame; per (geometry, joint): the chain."""
        objects = self.geometry.geometryObjects
        model = self.robot.model
        self._request = coal.DistanceRequest()
        balls = np.array([_ball(o) for o in objects]).reshape(-1, 4)
        self._joints = np.array([o.parentJoint for o in objects], dtype=int)
        centres = [o.placement.act(np.array(c)) for o, c in zip(objects, balls[:, :3], strict=True)]
        self._ball_centres = np.array(centres).reshape(-1, 3)  # in the frame of their joint
        self._radii = balls[:, 3]
        self._placement = [o.placement for o in objects]
        # per joint: the geometries it moves, whether it turns, its velocity index
        self._movers = [
            (
                j,
                np.flatnonzero([j in list(model.supports[int(b)]) for b in self._joints]),
                "JointModelP" not in model.joints[j].shortname(),
                model.idx_vs[j],
            )
            for j in range(1, model.njoints)
        ]

    def check(
        self,
        t: np.ndarray,
        q: np.ndarray,
        qd: np.ndarray,
        margin: float,
        self_margins: np.ndarray | None = None,
    ) -> ClearanceReport:
        """Clearance of a sampled motion.

        Args:
            t: Sample times, shape (n,), in [s], uniformly spaced.
            q: Configurations, shape (n, n_q), in [rad].
            qd: Joint velocities, shape (n, n_q), in [rad/s] (bound the motion between samples).
            margin: Clearance to keep, in [m] (>= 0).
            self_margins: Clearance of each self-collision pair, shape (n_self_pairs,), in [m];
                defaults to ``margin``.

        Returns:
            The report; a pair's distance is below its margin exactly when some sample is too
            near.
        """
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        frames = joint_placements(self.robot, q)
        centres = self._centres(frames)
        radii = self._radii[a] + self._radii[b]
        squares = _squares(centres[a] - centres[b])  # (n_pairs, n) squared centre distances
        dt = float(t[1] - t[0]) if t.size > 1 else 1.0
        margins = np.full(self.pairs.shape[0], float(margin))
        if self_margins is not None:
            margins[: self.n_self] = self_margins
        horizons = np.where(np.arange(margins.size) >= self.n_self, self.horizon, 0.0)
        # where a ball bound |c_a - c_b| - r_a - r_b cannot decide (compared squared: >= 0)
        near = squares < ((margins + horizons + radii) ** 2)[:, None]
        samples = squares.argmin(axis=1)
        distances = np.sqrt(squares[np.arange(samples.size), samples]) - radii
        undecided = np.flatnonzero(near.any(axis=1))
        speeds = self._speeds(frames, centres, qd, np.union1d(a[undecided], b[undecided]))
        n_exact = 0
        for i in undecided:
            speed = _SAFETY * (speeds[a[i]] + speeds[b[i]])
            distances[i], samples[i], count = self._advance(
                int(i), frames, np.flatnonzero(near[i]), speed, (float(margins[i]), dt)
            )
            n_exact += count
        return self._report(t, distances, samples, margins, float(margin), n_exact)

    def _report(
        self,
        t: np.ndarray,
        distances: np.ndarray,
        samples: np.ndarray,
        margins: np.ndarray,
        margin: float,
        n_exact: int,
    ) -> ClearanceReport:
        per_obstacle = np.full(len(self.obstacles), np.inf)
        owners = self.pairs[self.n_self :, 1] - self.n_robot
        np.minimum.at(per_obstacle, owners, distances[self.n_self :])
        if not margins.size:
            return ClearanceReport(np.inf, None, None, per_obstacle, margin, 0, distances, margins)
        i = int(np.argmin(distances))
        names = [o.name for o in self.geometry.geometryObjects]
        a, b = self.pairs[i]
        return ClearanceReport(
            float(distances[i]),
            (names[a], names[b]),
            float(t[samples[i]]),
            per_obstacle,
            margin,
            n_exact,
            distances,
            margins,
        )

    def _centres(self, frames: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
        """World ball centres of every geometry, shape (n_geoms, 3, n), in [m].

        Args:
            frames: Joint rotations (njoints, 3, 3, n) and positions (njoints, 3, n), in [m]
                (:func:`joint_placements`).
        """
        R, p = frames
        out = np.empty((self._joints.size, 3, p.shape[2]))
        for g, (j, c) in enumerate(zip(self._joints, self._ball_centres, strict=True)):
            out[g] = R[j, :, 0] * c[0] + R[j, :, 1] * c[1] + R[j, :, 2] * c[2] + p[j]
        return out

    def _speeds(
        self,
        frames: tuple[np.ndarray, np.ndarray],
        centres: np.ndarray,
        qd: np.ndarray,
        geometries: np.ndarray,
    ) -> np.ndarray:
        """Bounds (n_geoms, n) [m/s] on the speed of any point of each geometry asked for.

        ``sum_j |qd_j| (|c - o_j| + r)`` over the revolute joints ``j`` moving the geometry
        (``|qd_j|`` over the prismatic ones), ``c`` its ball's centre, ``r`` the ball's radius
        and ``o_j`` the joint's origin in the world: a point ``x`` of the ball moves at most at
        ``sum_j |qd_j| |x - o_j|``, and ``|x - o_j| <= |c - o_j| + r``.

        Args:
            frames: Joint rotations and positions (:func:`joint_placements`).
            centres: World ball centres, shape (n_geoms, 3, n), in [m].
            qd: Joint velocities, shape (n, n_v), in [rad/s].
            geometries: Indices of the geometries whose bound is needed (the other rows are 0).
        """
        origins = frames[1]
        out = np.zeros((self._joints.size, qd.shape[0]))
        for j, moved, revolute, v in self._movers:
            moved = np.intersect1d(moved, geometries)
            if not moved.size:
                continue
            rate = np.abs(qd[:, v])
            if revolute:
                lever = np.sqrt(_squares(centres[moved] - origins[j])) + self._radii[moved, None]
                out[moved] += rate * lever
            else:
                out[moved] += rate
        return out

    def _advance(
        self,
        pair: int,
        frames: tuple[np.ndarray, np.ndarray],
        near: np.ndarray,
        speed: np.ndarray,
        margin_dt: tuple[float, float],
    ) -> tuple[float, int, int]:
        """One pair's smallest exact distance over its ``near`` samples: (d [m], sample, n_exact).

        Conservative advancement: where the distance is below the margin the same bound skips
        the samples that cannot get back above it (a violation is certain there, its depth is
        not needed to the sample).
        Each distance is a fresh coal call (Pinocchio's ``computeDistance`` warm-starts GJK from
        the previous call, which moves a distance by up to about 4e-8 m with the call history).
        """
        margin, dt = margin_dt
        a, b = (int(g) for g in self.pairs[pair])
        objects = self.geometry.geometryObjects
        shape_a, shape_b = objects[a].geometry, objects[b].geometry
        Ra, pa = self._placements(frames, near, a)
        Rb, pb = self._placements(frames, near, b)
        samples, speeds = near.tolist(), WindowMax(speed)  # this loop is scalar: Python lists
        best, k_best, count, i = math.inf, -1, 0, 0
        while i < len(samples):
            k = samples[i]
            result = coal.DistanceResult()
            Ta, Tb = coal.Transform3s(Ra[i], pa[i]), coal.Transform3s(Rb[i], pb[i])
            coal.distance(shape_a, Ta, shape_b, Tb, self._request, result)
            d = float(result.min_distance)
            count += 1
            if d < best:
                best, k_best = d, k
            i = bisect.bisect_left(samples, k + certified_samples(abs(d - margin), speeds, k, dt))
        return best, k_best, count

    def _placements(
        self, frames: tuple[np.ndarray, np.ndarray], samples: np.ndarray, g: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (m, 3, 3) and positions (m, 3) [m] of geometry ``g`` at the samples.

        Views with the samples first (coal copies each one it is given).
        """
        j = self._joints[g]
        R, p = placed(frames[0][j][:, :, samples], frames[1][j][:, samples], self._placement[g])
        return R.transpose(2, 0, 1), p.T


def _squares(vectors: np.ndarray) -> np.ndarray:
    """Squared Euclidean norms of (m, 3, n) vectors (coordinates on axis 1): shape (m, n)."""
    x, y, z = vectors[:, 0], vectors[:, 1], vectors[:, 2]
    return np.asarray(x * x + y * y + z * z)


def _ball(obj: pin.GeometryObject) -> tuple[float, float, float, float]:
    """A ball holding a geometry: centre in the geometry's frame (3,) [m] and radius [m]."""
    shape = obj.geometry
    shape.computeLocalAABB()
    centre = np.asarray(shape.aabb_center, dtype=float)
    return (*centre, float(shape.aabb_radius))
