"""Tests of link spheres, joint frames (kinematics/collision.py), the exact check (clearance.py)."""

import numpy as np
import pinocchio as pin
import pytest

from phasemp.kinematics.clearance import CollisionChecker
from phasemp.kinematics.collision import joint_frames, joint_placements, link_spheres, placed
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


def test_link_spheres_hold_every_vertex_of_their_bodies(robot):
    spheres = link_spheres(robot)
    assert spheres.centers.shape == (spheres.radii.size, 3) and np.all(spheres.radii > 0)
    for obj in robot.collision_model.geometryObjects:
        if not hasattr(obj.geometry, "vertices"):
            continue
        M = obj.placement
        v = np.asarray(obj.geometry.vertices()) @ M.rotation.T + M.translation
        mine = spheres.joints == obj.parentJoint
        d = (
            np.linalg.norm(v[:, None, :] - spheres.centers[mine][None], axis=2)
            - spheres.radii[mine]
        )
        assert d.min(axis=1).max() <= 1e-9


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
