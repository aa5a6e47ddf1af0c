"""Tests of link spheres, joint frames (kinematics/collision.py), the exact check (clearance.py)."""

import coal
import numpy as np
import pinocchio as pin
import pytest

from phasemp.kinematics.clearance import CollisionChecker
from phasemp.kinematics.collision import (
    convex_hull,
    joint_frames,
    link_spheres,
)
from phasemp.kinematics.obstacles import Sphere
from phasemp.kinematics.robot import RobotModel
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


SLIDER = """<?xml version="1.0"?>
<robot name="slider">
  <link name="base"><collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <link name="arm">
    <collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.05 0.05"/></geometry></collision>
  </link>
  <link name="slide">
    <collision><origin xyz="0.1 0 0" rpy="0.3 0 0"/><geometry><box size="0.2 0.04 0.04"/></geometry>
    </collision>
  </link>
  <link name="tool">
    <collision><origin xyz="0 0 0.1"/><geometry><box size="0.03 0.03 0.2"/></geometry></collision>
  </link>
  <joint name="turn" type="revolute">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1" effort="10"/>
  </joint>
  <joint name="reach" type="prismatic">
    <parent link="arm"/><child link="slide"/><origin xyz="0.3 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="0.4" velocity="0.5" effort="10"/>
  </joint>
  <joint name="tilt" type="revolute">
    <parent link="slide"/><child link="tool"/><origin xyz="0.2 0 0"/><axis xyz="0 0.6 0.8"/>
    <limit lower="-2" upper="2" velocity="1" effort="10"/>
  </joint>
</robot>
"""


@pytest.fixture(scope="module", params=["panda", "ur5", "slider"])
def any_robot(request, tmp_path_factory):
    """The registry's arms and a revolute-prismatic-revolute chain of boxes."""
    if request.param != "slider":
        return load_robot(request.param)
    path = tmp_path_factory.mktemp("slider") / "slider.urdf"
    path.write_text(SLIDER)
    return RobotModel.from_urdf(path, ee_frame="tool")


def test_speed_bounds_hold_for_every_point_of_every_geometry(any_robot):
    """The bound against the speeds of every vertex, by central differences in time.

    A point's speed is convex in the point, so a convex geometry's fastest point is a vertex.
    Motions of all joints at once, and of each joint alone from near its upper limits (a
    prismatic joint then stretches the chain as far as it goes): there the bound of a turning
    joint is its rate times a distance from the joint's origin, near the true one.
    """
    robot = any_robot
    lo, hi = robot.lower_position_limits, robot.upper_position_limits
    rng = np.random.default_rng(7)
    rest = lo + rng.uniform(0.8, 0.95, robot.n_q) * (hi - lo)
    motions = [(np.ones(robot.n_q), lo + 0.5 * (hi - lo), 0.45)]
    motions += [(np.eye(robot.n_q)[j], rest, 0.04) for j in range(robot.n_q)]
    checker = CollisionChecker(robot, [Sphere(np.array([0.3, 0.0, 0.3]), 0.05)])
    ratios = []
    for moved, centre, amplitude in motions:
        phase, rate = rng.uniform(0, 2 * np.pi, robot.n_q), rng.uniform(2.0, 6.0, robot.n_q)

        def motion(t, moved=moved, centre=centre, amplitude=amplitude, phase=phase, rate=rate):
            angle = np.outer(t, rate) + phase
            q = centre + moved * amplitude * np.sin(angle) * (hi - lo)
            return q, moved * amplitude * np.cos(angle) * rate * (hi - lo)

        t = np.arange(100) / 1000.0
        bounds = checker.speed_bounds(t, *motion(t))
        fastest = _vertex_speeds(robot, checker.geometry, motion, t[::9])
        assert np.all(fastest <= bounds[:, ::9] * (1 + 1e-6) + 1e-9)
        moving = fastest > 1e-3
        ratios.append(np.median(bounds[:, ::9][moving] / fastest[moving]))
    # not so loose that it certifies nothing: one joint at a time, within a factor of 2
    assert max(ratios[1:]) < 2.0, ratios


def _vertex_speeds(robot, geometry, motion, t, h=1e-6):
    """Largest speed of a vertex of each geometry at times t (n,): (n_geoms, n) [m/s]."""
    data, gdata = robot.model.createData(), pin.GeometryData(geometry)

    def vertices(time):
        pin.updateGeometryPlacements(robot.model, data, geometry, gdata, motion(time)[0][0])
        return [
            _vertices(o.geometry) @ M.rotation.T + M.translation
            for o, M in zip(geometry.geometryObjects, gdata.oMg, strict=True)
        ]

    out = np.zeros((len(geometry.geometryObjects), t.size))
    for k, time in enumerate(t):
        ahead, behind = vertices(np.array([time + h])), vertices(np.array([time - h]))
        for g, (p, m) in enumerate(zip(ahead, behind, strict=True)):
            out[g, k] = np.linalg.norm(p - m, axis=1).max() / (2 * h)
    return out


def _vertices(shape):
    if isinstance(shape, coal.Box):
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return corners * np.asarray(shape.halfSide)
    if isinstance(shape, coal.Sphere):
        return np.zeros((1, 3))  # world-fixed here: only its centre is asked to keep still
    return np.asarray(shape.points(), dtype=float)


def test_an_obstacle_within_the_horizon_gets_an_exact_distance_of_its_nearest_pair(robot):
    """Of an obstacle's pairs only those that could be its nearest are measured exactly: the
    obstacle's distance is still an exact distance at a sample, never below the true one."""
    q0, q1 = robot.random_configuration(11, n_steps=2)
    s = np.linspace(0.0, 1.0, 300)
    q = q0 + np.outer(s, q1 - q0)
    qd, t = np.tile((q1 - q0) / 0.3, (300, 1)), s * 0.3
    tip = robot.frame_position(q[150])
    out = np.array([tip[0], tip[1], 0.0]) / np.linalg.norm(tip[:2])
    for reach in np.arange(0.08, 0.5, 0.02):  # outwards from the tip until clear of the margin
        checker = CollisionChecker(robot, [Sphere(tip + reach * out, 0.05)])
        exact = _obstacle_distances(robot, checker, q)
        if exact.min() > 0.04:
            break
    true = exact.min()
    assert true < 0.1  # within the horizon
    report = checker.check(t, q, qd, 0.02, np.zeros(checker.n_self))
    found = report.obstacle_distances[0]
    assert true - 1e-7 <= found < 0.12
    assert np.abs(exact - found).min() < 1e-7  # an exact distance, not a ball's bound
    alone = CollisionChecker(robot).check(t, q, qd, 0.02, np.zeros(checker.n_self))
    assert report.n_exact - alone.n_exact < exact.size // 10  # the obstacle's own share


def _obstacle_distances(robot, checker, q):
    """Exact distance of every robot-obstacle pair at every sample: (n, n_pairs) [m]."""
    data, gdata = robot.model.createData(), pin.GeometryData(checker.geometry)
    out = np.empty((q.shape[0], checker.pairs.shape[0] - checker.n_self))
    for k in range(q.shape[0]):
        pin.updateGeometryPlacements(robot.model, data, checker.geometry, gdata, q[k])
        for i in range(checker.n_self, checker.pairs.shape[0]):
            out[k, i - checker.n_self] = pin.computeDistance(
                checker.geometry, gdata, i
            ).min_distance
    return out


def test_a_pairs_distance_changes_no_faster_than_its_approach_bound(any_robot):
    """Only the joints that move one body of a pair and not the other count in its bound."""
    robot = any_robot
    lo, hi = robot.lower_position_limits, robot.upper_position_limits
    rng = np.random.default_rng(5)
    phase, rate = rng.uniform(0, 2 * np.pi, robot.n_q), rng.uniform(3.0, 8.0, robot.n_q)
    t = np.arange(200) / 1000.0
    angle = np.outer(t, rate) + phase
    q = lo + (0.5 + 0.4 * np.sin(angle)) * (hi - lo)
    qd = 0.4 * np.cos(angle) * rate * (hi - lo)
    checker = CollisionChecker(robot, [Sphere(np.array([0.3, 0.0, 0.3]), 0.05)])
    data, gdata = robot.model.createData(), pin.GeometryData(checker.geometry)
    d = np.empty((200, checker.pairs.shape[0]))
    for k in range(200):
        pin.updateGeometryPlacements(robot.model, data, checker.geometry, gdata, q[k])
        for i in range(checker.pairs.shape[0]):
            d[k, i] = pin.computeDistance(checker.geometry, gdata, i).min_distance
    _, _, rates, levers = checker._blocks(q, qd, 1e-3)
    both = 0
    for i in range(checker.pairs.shape[0]):
        bound = checker._approach(i, rates, levers)[:200]
        apart = (d[:-1, i] > 0) & (d[1:, i] > 0)  # a depth of penetration is another thing
        change = np.abs(np.diff(d[:, i]))[apart] / 1e-3
        assert np.all(change <= np.maximum(bound[:-1], bound[1:])[apart] * 1.05 + 1e-6), i
        both += i < checker.n_self and change.size > 0
    assert both > 0 or checker.n_self == 0
