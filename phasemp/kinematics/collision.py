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
    """Spheres covering the robot's collision geometries, each moved by its geometry's joint.

    Attributes:
        joints: Index of each sphere's joint in ``robot.model`` (0: fixed to the world), (n_s,).
        centers: Centre of each sphere in its joint's frame, shape (n_s, 3), in [m].
        radii: Radius of each sphere, shape (n_s,), in [m].
        geometries: Index of the collision geometry each sphere covers, (n_s,).
        pairs: Sphere index pairs of the self-collision pairs the SRDF enables, shape (n_p, 2):
            every sphere of one geometry of a pair with every sphere of the other.
        pair_owners: Index of each sphere pair's collision pair in ``collision_model``, (n_p,).
    """

    joints: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    geometries: np.ndarray
    pairs: np.ndarray
    pair_owners: np.ndarray


def link_spheres(robot: RobotModel, per_geometry: int = 4) -> LinkSpheres:
    """Spheres covering each collision geometry as the exact check sees it.

    Each geometry is taken as the polytope the exact check measures or one that contains it
    (a mesh: its convex hull, :func:`convex_hull`; a box: itself; another primitive: its local
    bounding box), in its joint's frame. It is cut into up to ``per_geometry`` slabs along the
    principal axis of its vertices, each about as long as its largest distance from that axis;
    each slab, widened by a quarter slab on either side, gets the smallest sphere about its
    bounding-box centre that holds the vertices inside it and the points where edges cross its
    two planes. A convex body's slice is the convex hull of those points, so the spheres hold
    every point of the polytope, not only its vertices: a distance through the spheres never
    exceeds the exact one. Spheres per geometry (not per body) keep the SRDF's pairs exactly:
    a pair of a link with a finger does not pair the link with the hand on the finger's joint.

    Args:
        robot: The robot; its ``collision_model`` and collision pairs (from its SRDF).
        per_geometry: Largest number of spheres per geometry (>= 1).

    Returns:
        The spheres.
    """
    geometry = robot.collision_model
    joints, centers, radii, owners = [], [], [], []
    for g, obj in enumerate([] if geometry is None else geometry.geometryObjects):
        local, edges = _polytope(obj.geometry)
        M = obj.placement
        for c, r in _fit(local @ M.rotation.T + M.translation, edges, per_geometry):
            joints.append(int(obj.parentJoint))
            centers.append(c)
            radii.append(r)
            owners.append(g)
    pairs, pair_owners = _sphere_pairs(geometry, np.array(owners, dtype=int))
    return LinkSpheres(
        np.array(joints, dtype=int),
        np.array(centers).reshape(-1, 3),
        np.array(radii),
        np.array(owners, dtype=int),
        pairs,
        pair_owners,
    )


def _sphere_pairs(
    geometry: pin.GeometryModel | None, owners: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Sphere pairs (n_p, 2) of the SRDF's geometry pairs on two joints, and their pair (n_p,)."""
    out, index = [], []
    if geometry is None:
        return np.zeros((0, 2), dtype=int), np.zeros(0, dtype=int)
    objects = geometry.geometryObjects
    for k, p in enumerate(geometry.collisionPairs):
        if objects[p.first].parentJoint == objects[p.second].parentJoint:
            continue
        for s in np.flatnonzero(owners == p.first):
            for u in np.flatnonzero(owners == p.second):
                out.append((int(s), int(u)))
                index.append(k)
    return np.array(out, dtype=int).reshape(-1, 2), np.array(index, dtype=int)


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
    vertices: np.ndarray, edges: np.ndarray, per_geometry: int
) -> list[tuple[np.ndarray, float]]:
    """Up to ``per_geometry`` spheres holding a polytope (vertices (n, 3) [m], edges), by slabs."""
    middle = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    _, _, vt = np.linalg.svd(vertices - middle, full_matrices=False)
    along = (vertices - middle) @ vt[0]
    across = np.linalg.norm((vertices - middle) - np.outer(along, vt[0]), axis=1).max()
    k = int(np.clip(np.ceil(float(np.ptp(along)) / max(across, 1e-9)), 1, per_geometry))
    bounds = np.linspace(along.min(), along.max(), k + 1)
    pad = 0.25 * (bounds[1] - bounds[0])
    out = []
    for lo, hi in zip(bounds[:-1] - pad, bounds[1:] + pad, strict=True):
        near = _slice_points(vertices, edges, along, lo, hi)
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
        axis, revolute = joint_axis(model.joints[j])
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


def joint_axis(joint: pin.JointModel) -> tuple[np.ndarray, bool]:
    """A 1-DoF joint's unit axis (3,) in its own frame, and whether it turns (else it slides).

    Internal API of :mod:`phasemp.kinematics`: the batched placements and the clearance
    check's speed bounds use it.
    """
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
