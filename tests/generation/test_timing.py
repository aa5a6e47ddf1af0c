"""Tests of the timing step (phasemp/generation/timing.py): profiles under limits, with jerk."""

from __future__ import annotations

import numpy as np
import pytest

from phasemp.errors import InvalidParameterError
from phasemp.generation import condition_goals, new_motion, refine_path, refine_timing, timing
from phasemp.generation.timing_nlp_data import _in_unit_time, between_grid_ratios, timing_prior
from phasemp.learning import BetaPhase

RATE = 1000.0


@pytest.fixture(scope="module")
def path(hook, panda):
    """The learned mean made rest to rest (no goal): a path to time."""
    return refine_path(condition_goals(new_motion(hook, panda)))


def _ratios(motion):
    return motion.check_limits(RATE).ratios[1:]  # velocity, acceleration, jerk, (3, n_q)


def test_the_fastest_timing_keeps_every_limit_at_1khz_and_touches_one(path):
    fastest = refine_timing(path, timing_weight=0.0)
    ratios = _ratios(fastest)
    assert ratios.max() <= 1.0 and ratios.max() >= 0.99
    assert fastest.stats["timing"].success


def test_the_learned_shape_duration_is_the_shortest_the_limits_allow(path):
    """qd scales as 1/D, qdd as 1/D^2 and qddd as 1/D^3: the shortest D from a unit motion."""
    fastest = refine_timing(path, timing_weight=0.0, grid=400)
    a, b = path.promp.shape_
    unit = path.replaced(profile=BetaPhase(a, b, 0.0, 1.0 - path.promp.t_ref_, path.promp.t_ref_))
    ratios = unit.check_limits(20000.0).ratios[1:].max(axis=1)
    expected = max(ratios[0], np.sqrt(ratios[1]), np.cbrt(ratios[2]))
    assert fastest.profile.duration == pytest.approx(expected, rel=1e-3)
    assert (fastest.profile.a, fastest.profile.b) == (a, b)


def test_the_peaks_between_the_grids_points_are_found_ahead_of_the_check(path):
    """The ratios against 65539 points, and the fastest motion timed by one solve that keeps
    every limit and touches one to 1e-4 (not merely within them by a second solve's margin)."""
    shape = tuple(path.promp.shape_)
    ratios = between_grid_ratios(path, shape, 100)
    dense = np.linspace(0.0, 1.0, 99 * 662 + 1)  # the grid of 100 points, every 662nd
    peaks = np.abs(np.stack(_in_unit_time(path, shape, dense)[3])).max(axis=1)
    on_grid = np.abs(np.stack(_in_unit_time(path, shape, dense[::662])[3])).max(axis=1)
    assert np.all(ratios >= 1.0) and ratios.max() > 1.001  # the grid misses something
    np.testing.assert_allclose(ratios, np.maximum(peaks / on_grid, 1.0), rtol=1e-6)
    solves = []
    with pytest.MonkeyPatch.context() as patch:
        solve = timing._solve
        patch.setattr(timing, "_solve", lambda *a: solves.append(1) or solve(*a))
        fastest = refine_timing(path, timing_weight=0.0)
    assert len(solves) == 1
    worst = _ratios(fastest).max()
    assert 1.0 - 1e-4 <= worst <= 1.0


def test_tight_jerk_limits_bind_and_hold(path):
    limits = path.limits.replaced(jerk=np.full(7, 20.0), source="test")
    slow = refine_timing(path.replaced(limits=limits), timing_weight=0.0)
    ratios = _ratios(slow)
    assert ratios[2].max() == pytest.approx(1.0, abs=2e-3)  # the jerk limits bind
    assert ratios.max() <= 1.0
    assert slow.profile.duration > refine_timing(path, timing_weight=0.0).profile.duration


def test_scaled_limits_give_a_slower_motion_within_them(path):
    full = refine_timing(path, timing_weight=0.0)
    scaled = path.replaced(limits=path.limits.scaled(velocity=0.5, acceleration=0.3, jerk=0.3))
    slow = refine_timing(scaled, timing_weight=0.0)
    assert slow.profile.duration > full.profile.duration
    assert _ratios(slow).max() <= 1.0


def test_a_free_shape_is_no_slower_and_stays_at_rest(path):
    learned = refine_timing(path, timing_weight=0.0)
    free = refine_timing(path, timing_weight=0.0, shape="free")
    assert free.profile.duration <= learned.profile.duration * (1.0 + 1e-6)
    assert 2.0 - 1e-9 <= min(free.profile.a, free.profile.b)
    traj = free.sample(RATE)
    assert np.abs(traj.qd[[0, -1]]).max() <= 1e-9 and np.abs(traj.qdd[[0, -1]]).max() <= 1e-9
    assert _ratios(free).max() <= 1.0


def test_without_active_limits_the_learned_timing_sets_the_duration(path):
    """D minimises D / mean + 0.5 (D - mean)^2 / var: D = mean - var / mean."""
    mean, cov = timing_prior(path.promp)
    timed = refine_timing(path)
    assert timed.profile.duration == pytest.approx(mean[0] - cov[0, 0] / mean[0], rel=1e-6)


def test_bad_settings_raise(path):
    for kwargs in ({"shape": "round"}, {"grid": 3}, {"max_onset": -1.0}, {"timing_weight": -1}):
        with pytest.raises(InvalidParameterError):
            refine_timing(path, **kwargs)
    with pytest.raises(InvalidParameterError, match="shape_bounds"):
        refine_timing(path, shape="free", shape_bounds=(1.0, 4.0))
