"""A robot's collision geometry as spheres per body, and its joint frames for many configurations.

docs/design.md, "Motions a robot executes". :func:`link_spheres` fits a few spheres to each
body (all geometries on one joint) along the principal axis of its collision meshes' vertices,
in the joint's frame: a nonlinear program keeps their centres (through the CasADi kinematics)
clear of obstacles and of each other, for the body pairs the SRDF leaves enabled. The exact
check is :mod:`phasemp.kinematics.clearance`. :func:`joint_frames` gives the placements of all
joints for a batch of configurations at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from phasemp.kinematics.robot import RobotModel

__all__ = ["LinkSpheres", "joint_frames", "link_spheres"]


@dataclass(frozen=True, eq=False)
class LinkSpheres:
    """Spheres covering the robot's collision geometry, grouped by the joint that moves them.

    Attributes:
        joints: Index of each sphere's joint in ``robot.model`` (0: fixed to the world), (n_s,).
        centers: Centre of each sphere in its joint's frame, shape (n_s, 3), in [m].
        radii: Radius of each sphere, shape (n_s,), in [m].
        pairs: Sphere index pairs of the self-collision pairs the SRDF enables, shape (n_p, 2).
    """

    joints: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    pairs: np.ndarray


def link_spheres(robot: RobotModel, per_body: int = 4) -> LinkSpheres:
    """Spheres covering each body's collision geometry as the exact check sees it.

    Each geometry is taken as the polytope the exact check measures or one that contains it
    (a mesh: its convex hull, :func:`convex_hull`; a box: itself; another primitive: its local
    bounding box). A body's polytopes (all geometries on one joint, in its frame) are cut into
    up to ``per_body`` slabs along the principal axis of their vertices, each about as long as
    the body's largest distance from that axis; each slab, widened by a quarter slab on either
    side, gets the smallest sphere about its bounding-box centre that holds the polytopes'
    vertices inside it and the points where their edges cross its two planes. A convex body's
    slice is the convex hull of those points, so the spheres hold every point of the polytopes,
    not only their vertices: a distance through the spheres never exceeds the exact one.

    Args:
        robot: The robot; its ``collision_model`` and collision pairs (from its SRDF).
        per_body: Largest number of spheres per body (>= 1).

    Returns:
        The spheres.
    """
    geometry = robot.collision_model
    polytopes: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
    for obj in [] if geometry is None else geometry.geometryObjects:
        local, edges = _polytope(obj.geometry)
        M = obj.placement
        placed_points = local @ M.rotation.T + M.translation
        polytopes.setdefault(int(obj.parentJoint), []).append((placed_points, edges))
    joints, centers, radii = [], [], []
    for joint, parts in sorted(polytopes.items()):
        for c, r in _fit(parts, per_body):
            joints.append(joint)
            centers.append(c)
            radii.append(r)
    j = np.array(joints, dtype=int)
    return LinkSpheres(
        j,
        np.array(centers).reshape(-1, 3),
        np.array(radii),
        _sphere_pairs(geometry, j),
    )


def _sphere_pairs(geometry: pin.GeometryModel | None, joints: np.ndarray) -> np.ndarray:
    """Sphere index pairs (n_p, 2) of the body pairs the SRDF leaves enabled."""
    pairs = set()
    if geometry is not None:
        owner = [int(g.parentJoint) for g in geometry.geometryObjects]
        for p in geometry.collisionPairs:
            a, b = sorted((owner[p.first], owner[p.second]))
            if a != b:
                pairs.add((a, b))
    out = [
        (s, u)
        for a, b in sorted(pairs)
        for s in np.flatnonzero(joints == a)
        for u in np.flatnonzero(joints == b)
    ]
    return np.array(out, dtype=int).reshape(-1, 2)


def convex_hull(points: np.ndarray) -> coal.ConvexBase:
    """The convex hull of points (n, 3) as a coal shape (qhull through coal).

    Internal API of :mod:`phasemp.kinematics`: the exact check measures these hulls, and
    :func:`link_spheres` covers them.
    """
    vertices = coal.StdVec_Vec3s()
    vertices.extend(list(points))
    return coal.Convex.convexHull(vertices, False, "Qt")


def _polytope(shape: coal.CollisionGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) [m] and edges (m, 2) of a polytope holding a shape, in its frame."""
    if isinstance(shape, coal.BVHModelBase):
        shape = convex_hull(np.asarray(shape.vertices(), dtype=float))
    if isinstance(shape, coal.ConvexBase):
        points = np.asarray(shape.points(), dtype=float)
        edges = [(i, k) for i in range(len(points)) for k in shape.neighbors(i) if i < k]
        return points, np.array(edges, dtype=int).reshape(-1, 2)
    if isinstance(shape, coal.Box):
        low, high = -np.asarray(shape.halfSide), np.asarray(shape.halfSide)
    else:
        shape.computeLocalAABB()
        low, high = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
    corners = np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T
    edges = [
        (i, k)
        for i in range(8)
        for k in range(i + 1, 8)
        if np.abs(corners[i] - corners[k]).sum() == 1
    ]
    return np.where(corners == 1, high, low), np.array(edges, dtype=int)


def _fit(
    parts: list[tuple[np.ndarray, np.ndarray]], per_body: int
) -> list[tuple[np.ndarray, float]]:
    """Up to ``per_body`` spheres holding the polytopes ``parts`` (vertices, edges) by slabs."""
    cloud = np.vstack([v for v, _ in parts])
    middle = 0.5 * (cloud.min(axis=0) + cloud.max(axis=0))
    _, _, vt = np.linalg.svd(cloud - middle, full_matrices=False)
    axis = vt[0]
    along = (cloud - middle) @ axis
    across = np.linalg.norm((cloud - middle) - np.outer(along, axis), axis=1).max()
    k = int(np.clip(np.ceil(float(np.ptp(along)) / max(across, 1e-9)), 1, per_body))
    edges = np.linspace(along.min(), along.max(), k + 1)
    pad = 0.25 * (edges[1] - edges[0])
    out = []
    for lo, hi in zip(edges[:-1] - pad, edges[1:] + pad, strict=True):
        near = np.vstack([_slice_points(v, e, (v - middle) @ axis, lo, hi) for v, e in parts])
        if not near.size:
            continue
        center = 0.5 * (near.min(axis=0) + near.max(axis=0))
        out.append((center, float(np.linalg.norm(near - center, axis=1).max())))
    return out


def _slice_points(
    vertices: np.ndarray, edges: np.ndarray, along: np.ndarray, lo: float, hi: float
) -> np.ndarray:
    """Points whose convex hull is a polytope's slice ``lo <= along <= hi``: (m, 3) [m].

    The vertices inside the slab and the points where edges cross its two planes.
    """
    inside = vertices[(along >= lo) & (along <= hi)]
    a, b = along[edges[:, 0]], along[edges[:, 1]]
    crossings = [inside]
    for plane in (lo, hi):
        cut = (a - plane) * (b - plane) < 0.0
        s = ((plane - a[cut]) / (b[cut] - a[cut]))[:, None]
        crossings.append(
            vertices[edges[cut, 0]] + s * (vertices[edges[cut, 1]] - vertices[edges[cut, 0]])
        )
    return np.vstack(crossings)


def joint_frames(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """Placements of every joint of ``robot.model`` in the world for a batch of configurations.

    Args:
        robot: The robot (1-DoF revolute or prismatic joints).
        q: Configurations, shape (n, n_q), in [rad] (or [m]).

    Returns:
        ``T_world_joint``, shape (n, model.njoints, 4, 4); joint 0 is the world (from
        :func:`joint_placements`).
    """
    rotations, positions = joint_placements(robot, q)
    out = np.zeros((q.shape[0], robot.model.njoints, 4, 4))
    out[:, :, :3, :3] = rotations.transpose(3, 0, 1, 2)
    out[:, :, :3, 3] = positions.transpose(2, 0, 1)
    out[:, :, 3, 3] = 1.0
    return out


def joint_placements(robot: RobotModel, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations and positions of every joint in the world, the configurations on the last axis.

    Vectorised over the batch, each joint's rotation its parent's times a constant, turned
    about the joint's axis column by column; the batch last, so that every step works on whole
    rows of samples (Pinocchio's forwardKinematics one configuration at a time in a Python
    loop, reading the placements back, was measured at about 6 us per configuration on the
    Panda; this at about 0.3 us for 8000 configurations).

    Args:
        robot: The robot (1-DoF revolute or prismatic joints).
        q: Configurations, shape (n, n_q), in [rad] (or [m]).

    Returns:
        ``R_world_joint``, shape (model.njoints, 3, 3, n), and ``p_world_joint``, shape
        (model.njoints, 3, n) in [m]; joint 0 is the world.
    """
    model = robot.model
    n = q.shape[0]
    rotations = np.empty((model.njoints, 3, 3, n))
    positions = np.empty((model.njoints, 3, n))
    rotations[0], positions[0] = np.eye(3)[:, :, None], 0.0
    for j in range(1, model.njoints):
        placement, parent = model.jointPlacements[j], model.parents[j]
        axis, revolute = _joint_axis(model.joints[j])
        x = q[:, model.idx_qs[j]]
        R_parent = rotations[parent]
        positions[j] = _times(R_parent, placement.translation) + positions[parent]
        if revolute:
            basis = _axis_basis(axis)  # columns u, v, axis: the joint turns about the third one
            fixed = placement.rotation if basis is None else placement.rotation @ basis
            R = _turned(_times(R_parent, fixed), np.cos(x), np.sin(x))
            rotations[j] = R if basis is None else _times(R, basis.T)
        else:
            rotations[j] = _times(R_parent, placement.rotation)
            positions[j] += _times(rotations[j], axis) * x
    return rotations, positions


def placed(
    rotations: np.ndarray, positions: np.ndarray, placement: pin.SE3
) -> tuple[np.ndarray, np.ndarray]:
    """World placements of something fixed on a joint, from the joint's batched placements.

    Args:
        rotations: The joint's rotations, shape (3, 3, n) (:func:`joint_placements`).
        positions: The joint's positions, shape (3, n), in [m].
        placement: Its placement in the joint's frame.

    Returns:
        Rotations (3, 3, n) and positions (3, n) [m] in the world.
    """
    p = _times(rotations, placement.translation) + positions
    return _times(rotations, placement.rotation), p


def _times(R: np.ndarray, M: np.ndarray) -> np.ndarray:
    """``R_k @ M`` for rotations R (3, 3, n) and a constant M (3, 3) or (3,): (3, 3, n), (3, n)."""
    columns = [R[:, 0] * m[0] + R[:, 1] * m[1] + R[:, 2] * m[2] for m in np.atleast_2d(M.T)]
    return np.stack(columns, axis=1) if M.ndim == 2 else columns[0]


def _turned(R: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``R_k @ Rz(angle_k)`` for rotations R (3, 3, n), cosines and sines (n,)."""
    out = np.empty_like(R)
    first, second = R[:, 0], R[:, 1]
    out[:, 0] = c * first + s * second
    out[:, 1] = c * second - s * first
    out[:, 2] = R[:, 2]
    return out


def _joint_axis(joint: pin.JointModel) -> tuple[np.ndarray, bool]:
    kind = joint.shortname().removeprefix("JointModel")
    unit = {"X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0)}
    if kind in ("RX", "RY", "RZ", "PX", "PY", "PZ"):
        return np.array(unit[kind[1]]), kind[0] == "R"
    axis = np.asarray(joint.extract().axis, dtype=float)
    return axis / np.linalg.norm(axis), kind.startswith("Revolute")


def _axis_basis(axis: np.ndarray) -> np.ndarray | None:
    """A right-handed orthonormal basis (3, 3) whose third column is the unit ``axis``.

    ``None`` for the z axis (the identity: nothing to change).
    """
    if axis[0] == 0.0 and axis[1] == 0.0 and axis[2] == 1.0:
        return None
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    u = np.cross(helper, axis)
    u /= np.linalg.norm(u)
    return np.column_stack([u, np.cross(axis, u), axis])
