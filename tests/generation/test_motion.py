"""Motion.check against a straightforward evaluation of every sample, one at a time."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from phasemp.generation import new_motion
from phasemp.kinematics.clearance import CollisionChecker
from phasemp.kinematics.obstacles import Capsule, Sphere

RATE = 250.0  # [Hz]: few samples, every one evaluated on its own below


def test_check_reports_every_violation_a_per_sample_evaluation_finds(panda, hook):
    """A motion too fast for its limits that runs through obstacles on its mean path."""
    q_mean = hook.mean(np.linspace(0.0, 1.0, 50))
    hand = [panda.frame_position(q_mean[k]) for k in (20, 35)]
    obstacles = [Sphere(hand[0] + [0.01, -0.02, 0.0], 0.04), Capsule(hand[1], hand[1] + 0.1, 0.02)]
    limits = panda.limits.scaled(velocity=0.4, acceleration=0.3, jerk=0.3)
    motion = new_motion(hook, panda, obstacles=obstacles, limits=limits)
    check = motion.check(RATE)
    t = motion.times(RATE)
    model = hook.with_weight_distribution(motion.weights, hook.cov_w_)
    states = [
        np.array([model.mean(t=[tk], derivative=k, timing=motion.profile)[0] for tk in t])
        for k in range(4)
    ]
    half, middle = 0.5 * (limits.upper - limits.lower), 0.5 * (limits.upper + limits.lower)
    brute = [np.abs(states[0] - middle).max(axis=0) / half]
    brute += [np.abs(states[k]).max(axis=0) / limits.of_derivative(k) for k in (1, 2, 3)]
    np.testing.assert_allclose(check.limits.ratios, np.array(brute), rtol=1e-12, atol=1e-12)
    assert not check.limits.within

    report = check.clearance
    checker = CollisionChecker(panda, obstacles)
    np.testing.assert_array_equal(checker.pairs.shape, (report.pair_distances.size, 2))
    data, gdata = panda.model.createData(), pin.GeometryData(checker.geometry)
    exact = np.empty((t.size, checker.pairs.shape[0]))
    for k in range(t.size):
        pin.updateGeometryPlacements(panda.model, data, checker.geometry, gdata, states[0][k])
        for i in range(checker.pairs.shape[0]):
            exact[k, i] = pin.computeDistance(checker.geometry, gdata, i).min_distance
    smallest = exact.min(axis=0)
    margins = report.pair_margins
    # The verdict of every pair is the per-sample one; where a pair comes within its margin,
    # its reported distance and time are an exact distance at one of the samples.
    np.testing.assert_array_equal(report.pair_distances < margins, smallest < margins)
    near = np.flatnonzero(smallest < margins)
    assert near.size >= 2 and np.any(near >= checker.n_self)  # both obstacles, hit
    assert np.all(report.pair_distances[near] >= smallest[near] - 1e-7)
    assert np.all(np.abs(exact[:, near] - report.pair_distances[near]).min(axis=0) < 1e-7)
    k = int(round(report.closest_time * RATE))
    assert abs(exact[k].min() - report.min_distance) < 1e-7
    assert not report.clear
