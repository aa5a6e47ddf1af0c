"""The exact clearance check of a sampled motion: Pinocchio's geometry, coal's distances.

docs/design.md, "Motions a robot executes". :class:`CollisionChecker` holds Pinocchio's
collision geometry of the robot with every mesh replaced by its convex hull (a hull contains its
mesh, so a distance is never over-estimated; coal's GJK takes about 1 us per pair against 16-51
us for the meshes, measured on the Panda and the UR5), the obstacles added on the world joint,
and as pairs the SRDF's self-collision pairs plus every robot-obstacle pair.

A motion sampled at its controller's rate is checked at every sample without computing every
distance. A bounding ball per geometry, placed at the middle sample of each block of 16 samples,
bounds each pair's distance from below over the block (less what the pair can close in half a
block). Where that bound cannot decide, the exact coal distance ``d`` at a sample also certifies
the next ``|d - margin| / (V dt)`` samples, ``V`` a bound on how fast any point of the two
bodies approaches the other (from the joint speeds and the distances of the geometry from the
joint axes, inflated by 10%; only the joints that move one body and not the other count):
conservative advancement. Only the blocks' middle samples and the samples coal is asked about
are placed, and an obstacle's pairs are measured in increasing order of their bounds, each only
while it could still be the obstacle's nearest.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from phasemp.kinematics.advancement import WindowMax, certified_samples
from phasemp.kinematics.collision import convex_hull, joint_axis, joint_placements
from phasemp.kinematics.obstacles import Obstacle
from phasemp.kinematics.robot import RobotModel

__all__ = ["ClearanceReport", "CollisionChecker"]

_SAFETY = 1.1  # the approach-speed bound is inflated by this factor
_BLOCK = 16  # samples per block of the broad phase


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
            (n_obstacles,), in [m] (exact where it is below the margin plus the checker's
            horizon).
        margin: The clearance asked for, in [m].
        n_exact: Number of exact (coal) distances computed.
        pair_distances: Smallest distance of each pair, shape (n_pairs,), in [m] (pairs in the
            checker's order: the SRDF's, then robot-obstacle).
        pair_margins: The clearance each pair had to keep, shape (n_pairs,), in [m].

    A pair's distance is the smallest exact one found at the samples coal was asked about,
    where its bounding balls come within its margin (an obstacle's pairs: its margin plus the
    horizon) and where it could be its obstacle's nearest pair; elsewhere it is a lower bound
    from the balls, above the margin. Either way it is below the margin exactly when some
    sample is too near.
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
        horizon: Distance beyond the margin up to which each obstacle's distance from the
            robot is computed exactly (of its pairs, those that cannot be its nearest one, or
            stay farther, and self-collision pairs beyond their margin, are only bounded), in
            [m].
    """

    def __init__(
        self, robot: RobotModel, obstacles: Sequence[Obstacle] = (), horizon: float = 0.1
    ) -> None:
        self.robot, self.horizon = robot, float(horizon)
        self.geometry = pin.GeometryModel()
        source = robot.collision_model
        self.n_robot = 0 if source is None else source.ngeoms
        balls = []  # per geometry: a ball holding it, in its joint's frame
        for obj in [] if source is None else source.geometryObjects:
            balls.append(_ball(obj))
            shape, placement = obj.geometry, obj.placement
            if isinstance(shape, coal.BVHModelBase):  # a new hull; the robot's mesh untouched
                # in its joint's frame: the geometry's world placement is its joint's
                M = placement
                shape = convex_hull(np.asarray(shape.vertices()) @ M.rotation.T + M.translation)
                placement = pin.SE3.Identity()
            self.geometry.addGeometryObject(
                pin.GeometryObject(obj.name, obj.parentJoint, placement, shape)
            )
        for k, obstacle in enumerate(obstacles):
            shape, placement = obstacle.coal_shape()
            obj = pin.GeometryObject(f"obstacle_{k}", 0, placement, shape)
            self.geometry.addGeometryObject(obj)
            balls.append(_ball(obj))
        self.obstacles = tuple(obstacles)
        pairs = [] if source is None else [(p.first, p.second) for p in source.collisionPairs]
        self.n_self = len(pairs)
        pairs += [(g, self.n_robot + k) for k in range(len(obstacles)) for g in range(self.n_robot)]
        for a, b in pairs:
            self.geometry.addCollisionPair(pin.CollisionPair(a, b))
        self.pairs = np.array(pairs, dtype=int).reshape(-1, 2)
        self._setup_arrays(np.array(balls).reshape(-1, 4))

    def _setup_arrays(self, balls: np.ndarray) -> None:
        """Per geometry its ball, joint and placement; the levers of the speed bounds.

        Args:
            balls: Per geometry a ball holding it: centre in its joint's frame and radius,
                shape (n_geoms, 4), in [m].
        """
        objects = self.geometry.geometryObjects
        model = self.robot.model
        self._request = coal.DistanceRequest()
        self._joints = np.array([o.parentJoint for o in objects], dtype=int)
        self._ball_centres, self._radii = balls[:, :3], balls[:, 3]
        self._placement = [o.placement for o in objects]
        self._levers, self._slides = _levers(model, self._joints, self._ball_centres, self._radii)
        self._moves = self._levers > 0.0  # (n_v, n_geoms): whether a joint moves a geometry
        turning = [  # (revolute joint, a geometry it moves, the joint's velocity index)
            (j, g, model.idx_vs[j])
            for j in range(1, model.njoints)
            if "JointModelP" not in model.joints[j].shortname()
            for g in range(self._joints.size)
            if j in list(model.supports[int(self._joints[g])])
        ]
        columns = np.array(turning, dtype=int).reshape(-1, 3).T
        self._turning = (columns[0], columns[1], columns[2])
        self._axes = np.array([joint_axis(model.joints[int(j)])[0] for j in columns[0]]).reshape(
            -1, 3
        )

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
        dt = float(t[1] - t[0]) if t.size > 1 else 1.0
        margins = np.full(self.pairs.shape[0], float(margin))
        if self_margins is not None:
            margins[: self.n_self] = self_margins
        horizons = np.where(np.arange(margins.size) >= self.n_self, self.horizon, 0.0)
        middles, centres, rates, levers = self._blocks(q, qd, dt)
        lower = self._lower_bounds(centres, _SAFETY * (rates @ levers).max(axis=1).T, dt)
        near = lower < (margins + horizons)[:, None]  # blocks where the ball bound cannot decide
        blocks = lower.argmin(axis=1)
        distances, samples = lower[np.arange(blocks.size), blocks], middles[blocks]
        undecided = np.flatnonzero(near.any(axis=1))
        undecided = undecided[np.argsort(distances[undecided], kind="stable")]
        n_exact = 0
        poses, nearest = _Poses(self, q), np.full(len(self.obstacles), np.inf)
        for i in undecided:  # in increasing order of their bounds
            owner = self.pairs[i, 1] - self.n_robot if i >= self.n_self else -1
            if owner >= 0 and distances[i] >= max(margins[i], nearest[owner]):
                continue  # clear of its margin, and not its obstacle's nearest: its bound stays
            bounds = np.where(near[i], np.inf, lower[i])  # lower bounds where not near
            speed = _SAFETY * self._approach(int(i), rates, levers)[: t.size]
            fine = np.flatnonzero(np.repeat(near[i], _BLOCK)[: t.size])
            exact, sample, count = self._advance(int(i), poses, fine, speed, (margins[i], dt))
            far = int(np.argmin(bounds))
            distances[i], samples[i] = (
                (exact, sample) if exact < bounds[far] else (bounds[far], middles[far])
            )
            if owner >= 0:
                nearest[owner] = min(nearest[owner], distances[i])
            n_exact += count
        return self._report(t, distances, samples, margins, float(margin), n_exact)

    def _approach(self, pair: int, rates: np.ndarray, levers: np.ndarray) -> np.ndarray:
        """A bound on how fast a pair's geometries approach each other, (n_blocks * _BLOCK,).

        The distance changes at the closest points' relative velocity along the line between
        them, on which a joint that moves both geometries has no component (a rotation or a
        slide of both keeps every distance): only the joints that move one and not the other
        count, each with the bound of its own geometry's points (all of a robot geometry's
        joints against an obstacle).

        Args:
            pair: The pair.
            rates: Joint speeds ``|qd|`` by blocks, shape (n_blocks, _BLOCK, n_v).
            levers: The blocks' levers, shape (n_blocks, n_v, n_geoms) (:meth:`_speeds`).

        Returns:
            The bound at every sample, in [m/s] (0 past the last sample).
        """
        a, b = self.pairs[pair]
        moves = self._moves
        only_a, only_b = moves[:, a] & ~moves[:, b], moves[:, b] & ~moves[:, a]
        weights = levers[:, :, a] * only_a + levers[:, :, b] * only_b
        return np.einsum("msv,mv->ms", rates, weights).ravel()

    def speed_bounds(self, t: np.ndarray, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """Bounds on the speed of any point of each geometry at each sample of a motion.

        The bounds of the broad phase of :meth:`check` (before its 10 % inflation).

        Args:
            t: Sample times, shape (n,), in [s], uniformly spaced.
            q: Configurations, shape (n, n_q), in [rad] (or [m]).
            qd: Joint velocities, shape (n, n_v), in [rad/s] (or [m/s]).

        Returns:
            The bounds, shape (n_geoms, n), in [m/s] (world-fixed geometries: 0).
        """
        dt = float(t[1] - t[0]) if t.size > 1 else 1.0
        _, _, rates, levers = self._blocks(q, qd, dt)
        speeds = rates @ levers
        return speeds.reshape(-1, speeds.shape[2])[: t.size].T

    def _blocks(
        self, q: np.ndarray, qd: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Middle samples of the blocks, the balls there and the speed bounds' factors.

        Returns:
            The blocks' middle samples (n_blocks,), the ball centres there (n_geoms, 3,
            n_blocks) [m], and the joint speeds (n_blocks, _BLOCK, n_v) and levers (n_blocks,
            n_v, n_geoms) [m] of the speed bounds (:meth:`_speeds`).
        """
        n_blocks = -(-q.shape[0] // _BLOCK)
        middles = np.minimum(np.arange(n_blocks) * _BLOCK + _BLOCK // 2, q.shape[0] - 1)
        frames = joint_placements(self.robot, q[middles])
        centres = self._centres(frames)
        return middles, centres, *self._speeds(q, qd, (*frames, centres), dt)

    def _lower_bounds(self, centres: np.ndarray, fastest: np.ndarray, dt: float) -> np.ndarray:
        """Lower bounds of every pair's distance over blocks of :data:`_BLOCK` samples.

        A block's bound is the distance of the two balls at its middle sample less what the
        pair can close over half a block at the block's largest speed bounds.

        Args:
            centres: World ball centres at the blocks' middle samples, (n_geoms, 3, n_blocks)
                [m] (block ``m`` holds samples ``m * _BLOCK`` to ``(m + 1) * _BLOCK - 1``).
            fastest: Each block's largest speed bound per geometry, (n_geoms, n_blocks) [m/s].
            dt: Time between samples, in [s].

        Returns:
            The bounds, shape (n_pairs, n_blocks), in [m].
        """
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        gaps = np.sqrt(_squares(centres[a] - centres[b]))
        gaps -= (self._radii[a] + self._radii[b])[:, None]
        return gaps - (fastest[a] + fastest[b]) * (_BLOCK // 2) * dt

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
        q: np.ndarray,
        qd: np.ndarray,
        middle: tuple[np.ndarray, np.ndarray, np.ndarray],
        dt: float,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Bounds on the speed of any point of each geometry, by blocks of :data:`_BLOCK`.

        ``sum_j |qd_j| L_jg`` over the joints ``j`` moving geometry ``g``: a point ``x`` moves
        at most at ``sum_j |qd_j| r_j(x)``, ``r_j`` its distance from joint ``j``'s axis (1 for
        a prismatic ``j``). Over a block, ``L_jg`` is the distance of the ball's centre from the
        axis at the block's middle plus its radius, plus what that distance can grow in half a
        block: it moves only with the joints after ``j``, at most at twice the geometry's speed
        bound through the chain's lengths (:func:`_levers`, which hold in every configuration
        and cap ``L_jg``). On the Panda the chain alone is 1.0-1.6 times the bound through each
        sample's distance from the joints' origins; this is at most that, at a tenth of its cost.

        Args:
            q: Configurations, shape (n, n_q), in [rad] (or [m]; prismatic joints on a chain
                lengthen it by their largest displacement).
            qd: Joint velocities, shape (n, n_v), in [rad/s] (or [m/s]).
            middle: Joint rotations (njoints, 3, 3, n_blocks), joint origins (njoints, 3,
                n_blocks) and ball centres (n_geoms, 3, n_blocks) in the world at the blocks'
                middle samples, in [m].
            dt: Time between samples, in [s].

        Returns:
            ``|qd|`` by blocks, shape (n_blocks, _BLOCK, n_v) (0 past the last sample), and
            each block's ``L``, shape (n_blocks, n_v, n_geoms) in [m] (1 for a prismatic
            joint's own geometries): their product is the bound, (n_blocks, _BLOCK, n_geoms)
            in [m/s].
        """
        levers = self._levers
        if self._slides.size:
            levers = levers + self._slides @ np.abs(q).max(axis=0)
        n_blocks = middle[2].shape[2]
        rates = np.zeros((n_blocks * _BLOCK, qd.shape[1]))
        rates[: qd.shape[0]] = np.abs(qd)
        rates = rates.reshape(n_blocks, _BLOCK, -1)
        drift = (2.0 * (_BLOCK // 2) * dt) * (rates @ levers).max(axis=1)  # (n_blocks, n_geoms)
        joints, geometries, v = self._turning
        R, u = middle[0][joints], self._axes[:, :, None]  # the axes in the world:
        axes = R[:, :, 0] * u[:, 0:1] + R[:, :, 1] * u[:, 1:2] + R[:, :, 2] * u[:, 2:3]
        arms = middle[2][geometries] - middle[1][joints]  # (n_turning, 3, n_blocks)
        at_middle = np.sqrt((_squares(arms) - np.sum(axes * arms, axis=1) ** 2).clip(0.0))
        at_middle += self._radii[geometries, None] + drift[:, geometries].T
        block_levers = np.repeat(levers[None], n_blocks, axis=0)
        block_levers[:, v, geometries] = np.minimum(levers[v, geometries][:, None], at_middle).T
        return rates, block_levers

    def _advance(
        self,
        pair: int,
        poses: _Poses,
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
        place_a, place_b = poses.transform(a), poses.transform(b)
        samples, speeds = near.tolist(), WindowMax(speed)  # this loop is scalar: Python lists
        best, k_best, count, i = math.inf, -1, 0, 0
        while i < len(samples):
            k = samples[i]
            result = coal.DistanceResult()
            coal.distance(shape_a, place_a(k), shape_b, place_b(k), self._request, result)
            d = float(result.min_distance)
            count += 1
            if d < best:
                best, k_best = d, k
            i = bisect.bisect_left(samples, k + certified_samples(abs(d - margin), speeds, k, dt))
        return best, k_best, count


class _Poses:
    """World placements of geometries at single samples, as coal transforms.

    Pinocchio's forward kinematics at each sample asked (about 3 us on the Panda; the check
    asks a few hundred, where placing every sample of a motion the batched way costs 1 us a
    sample, thousands of them). A geometry with the identity placement (every hull: it is
    built in its joint's frame) takes its joint's placement as it is, one fixed to the world a
    constant transform, any other one its placement composed.

    Args:
        checker: Whose geometries (their joints and placements).
        q: The motion's configurations, shape (n, n_q), in [rad].
    """

    def __init__(self, checker: CollisionChecker, q: np.ndarray) -> None:
        self.model, self.q = checker.robot.model, q
        self.data = self.model.createData()
        self.joints, self.placements = checker._joints, checker._placement
        self.sample = -1  # the sample self.data holds

    def transform(self, g: int) -> Callable[[int], coal.Transform3s]:
        """Geometry ``g``'s world placement at a sample, as a function of the sample's index."""
        j, M = int(self.joints[g]), self.placements[g]
        if j == 0:
            fixed = coal.Transform3s(M.rotation, M.translation)
            return lambda k: fixed
        if M.isIdentity():
            M = None

        def at(k: int) -> coal.Transform3s:
            if k != self.sample:
                pin.forwardKinematics(self.model, self.data, self.q[k])
                self.sample = k
            T = self.data.oMi[j] if M is None else self.data.oMi[j] * M
            return coal.Transform3s(T.rotation, T.translation)

        return at


def _levers(
    model: pin.Model, joints: np.ndarray, centres: np.ndarray, radii: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds on how far each geometry's points lie from the origins of the joints moving it.

    Between a joint and the next on a chain the origins keep the length of the joint's
    placement (plus the joint's displacement if it slides); a geometry's points lie within
    ``|c| + r`` of its own joint, ``c`` its ball's centre in the joint's frame and ``r`` its
    radius. A prismatic joint moves every point at its own rate: its lever is 1.

    Args:
        model: The robot's kinematic model (1-DoF joints).
        joints: Each geometry's joint, shape (n_geoms,).
        centres: Ball centres in their joints' frames, shape (n_geoms, 3), in [m].
        radii: Ball radii, shape (n_geoms,), in [m].

    Returns:
        The fixed part of the levers, shape (n_v, n_geoms) in [m] (0 where the joint does not
        move the geometry), and per (velocity, geometry, configuration index) a 1 where a
        prismatic joint of that configuration index lies on the chain between, shape
        (n_v, n_geoms, n_q), or an empty array when no prismatic joint does.
    """
    levers = np.zeros((model.nv, joints.size))
    slides = np.zeros((model.nv, joints.size, model.nq))
    for g, own in enumerate(int(j) for j in joints):
        reach, i = float(np.linalg.norm(centres[g])) + float(radii[g]), own
        passed: list[int] = []  # configuration indices of the prismatic joints passed
        while i > 0:  # from the geometry's joint towards the root
            prismatic = "JointModelP" in model.joints[i].shortname()
            levers[model.idx_vs[i], g] = 1.0 if prismatic else reach
            slides[model.idx_vs[i], g, passed] = 0.0 if prismatic else 1.0
            reach += float(np.linalg.norm(model.jointPlacements[i].translation))
            passed += [model.idx_qs[i]] if prismatic else []
            i = int(model.parents[i])
    return levers, slides if slides.any() else np.zeros((0, 0, 0))


def _squares(vectors: np.ndarray) -> np.ndarray:
    """Squared Euclidean norms of (m, 3, n) vectors (coordinates on axis 1): shape (m, n)."""
    x, y, z = vectors[:, 0], vectors[:, 1], vectors[:, 2]
    return np.asarray(x * x + y * y + z * z)


def _ball(obj: pin.GeometryObject) -> tuple[float, float, float, float]:
    """A ball holding a geometry: centre in its joint's frame (3,) [m] and radius [m]."""
    shape = obj.geometry
    shape.computeLocalAABB()
    centre = obj.placement.act(np.asarray(shape.aabb_center, dtype=float))
    return (*centre, float(shape.aabb_radius))
