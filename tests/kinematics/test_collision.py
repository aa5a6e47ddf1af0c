"""Tests of link spheres, joint frames (kinematics/collision.py), the exact check (clearance.py)."""

import numpy as np
import pinocchio as pin
import pytest

from phasemp.kinematics.clearance import CollisionChecker
from phasemp.kinematics.collision import (
    convex_hull,
    joint_frames,
    joint_placements,
    link_spheres,
    placed,
)
from phasemp.kinematics.obstacles import Sphere
from phasemp.robots import load_robot


@pytest.fixture(scope="module", params=["panda", "ur5"])
def robot(request):
    return load_robot(request.param)


def test_joint_frames_match_pinocchio(robot, configurations):
    q = configurations(robot, 5, seed=2)
    frames = joint_frames(robot, q)
    data = robot.model.createData()
    for k in range(5):
        pin.forwardKinematics(robot.model, data, q[k])
        for j in range(robot.model.njoints):
            np.testing.assert_allclose(frames[k, j], data.oMi[j].homogeneous, atol=1e-12)


def test_placed_geometries_match_pinocchio(robot, configurations):
    q = configurations(robot, 4, seed=7)
    rotations, positions = joint_placements(robot, q)
    geometry = robot.collision_model
    data, gdata = robot.model.createData(), pin.GeometryData(geometry)
    for g, obj in enumerate(geometry.geometryObjects):
        R, p = placed(rotations[obj.parentJoint], positions[obj.parentJoint], obj.placement)
        for k in range(4):
            pin.updateGeometryPlacements(robot.model, data, geometry, gdata, q[k])
            np.testing.assert_allclose(R[:, :, k], gdata.oMg[g].rotation, atol=1e-12)
            np.testing.assert_allclose(p[:, k], gdata.oMg[g].translation, atol=1e-12)


def test_link_spheres_hold_every_point_of_the_hulls_the_exact_check_measures(robot):
    """Points on the hulls' edges and inside them, not only the vertices, lie in a sphere."""
    spheres = link_spheres(robot)
    assert spheres.centers.shape == (spheres.radii.size, 3) and np.all(spheres.radii > 0)
    rng = np.random.default_rng(4)
    checked = 0
    for g, obj in enumerate(robot.collision_model.geometryObjects):
        if not hasattr(obj.geometry, "vertices"):
            continue
        hull = convex_hull(np.asarray(obj.geometry.vertices(), dtype=float))
        v = np.asarray(hull.points())
        edges = np.array([(i, k) for i in range(len(v)) for k in hull.neighbors(i) if i < k])
        t = rng.uniform(size=(edges.shape[0], 8, 1))
        on_edges = (v[edges[:, 0], None] * t + v[edges[:, 1], None] * (1 - t)).reshape(-1, 3)
        inside = rng.dirichlet(np.full(len(v), 0.05), size=500) @ v  # near faces and edges
        M = obj.placement
        points = np.vstack([v, on_edges, inside]) @ M.rotation.T + M.translation
        mine = spheres.geometries == g
        d = (
            np.linalg.norm(points[:, None, :] - spheres.centers[mine][None], axis=2)
            - spheres.radii[mine]
        )
        assert d.min(axis=1).max() <= 1e-9, obj.name
        checked += 1
    assert checked > 0


def test_sphere_pairs_are_exactly_the_srdf_pairs_of_their_geometries(robot):
    spheres = link_spheres(robot)
    geometry = robot.collision_model
    objects = geometry.geometryObjects
    expected = set()
    for k, p in enumerate(geometry.collisionPairs):
        if objects[p.first].parentJoint == objects[p.second].parentJoint:
            continue
        for s in np.flatnonzero(spheres.geometries == p.first):
            for u in np.flatnonzero(spheres.geometries == p.second):
                expected.add((int(s), int(u), k))
    owned = zip(spheres.pairs, spheres.pair_owners, strict=True)
    found = {(int(s), int(u), int(k)) for (s, u), k in owned}
    assert found == expected and len(found) == spheres.pairs.shape[0]


def test_the_exact_check_finds_the_minimum_of_every_sample(robot, configurations):
    """Conservative advancement against computing every pair at every sample."""
    rng = np.random.default_rng(3)
    q0, q1 = configurations(robot, 2, seed=5)
    s = np.linspace(0.0, 1.0, 400)
    q = q0 + np.outer(s, q1 - q0)
    qd = np.tile((q1 - q0) / 0.4, (400, 1))  # 0.4 s from q0 to q1
    t = s * 0.4
    middle = robot.frame_position(q[200])
    checker = CollisionChecker(robot, [Sphere(middle + rng.normal(0, 0.02, 3), 0.05)])
    report = checker.check(t, q, qd, 0.02)
    data = robot.model.createData()
    gdata = pin.GeometryData(checker.geometry)
    brute = np.full(checker.pairs.shape[0], np.inf)
    for k in range(400):
        pin.updateGeometryPlacements(robot.model, data, checker.geometry, gdata, q[k])
        for i in range(checker.pairs.shape[0]):
            brute[i] = min(brute[i], pin.computeDistance(checker.geometry, gdata, i).min_distance)
    # Every pair's verdict against its margin is the brute force's (a distance is exact where
    # it was computed, a lower bound from the balls elsewhere, above the margin).
    np.testing.assert_array_equal(report.pair_distances < 0.02, brute < 0.02)
    assert report.clear == bool(np.all(brute >= 0.02))
    assert report.obstacle_distances[0] < 0.02 and brute[checker.n_self :].min() < 0.02
