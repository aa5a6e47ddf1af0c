import numpy as np
import pytest

from phasemp.errors import InvalidParameterError
from phasemp.learning import BetaPhase, LinearPhase
from phasemp.learning.phase import profile_phases

SHAPES = [(2.0, 2.0), (2.0, 1.0), (1.0, 1.0), (3.0, 1.5), (0.7, 2.5)]


@pytest.mark.parametrize(("a", "b"), SHAPES)
def test_time_of_phase_inverts_phase(a, b):
    profile = BetaPhase(a, b, delta1=0.12, delta2=-0.2, t_ref=1.3)
    phase = np.linspace(0.0, 1.0, 41)
    np.testing.assert_allclose(profile.phase(profile.time_of_phase(phase)), phase, atol=1e-10)
    t = np.linspace(profile.delta1, profile.t_end, 23)
    np.testing.assert_allclose(profile.time_of_phase(profile.phase(t)), t, atol=1e-8)


@pytest.mark.parametrize(("a", "b"), SHAPES)
def test_phase_time_derivatives_match_finite_differences(a, b):
    profile = BetaPhase(a, b, delta1=0.1, delta2=0.15, t_ref=1.0)
    t = np.linspace(profile.delta1 + 0.05, profile.t_end - 0.05, 30)
    eps = 1e-6
    vel = (profile.phase(t + eps) - profile.phase(t - eps)) / (2 * eps)
    np.testing.assert_allclose(profile.phase_velocity(t), vel, rtol=1e-6, atol=1e-8)
    acc = (profile.phase_velocity(t + eps) - profile.phase_velocity(t - eps)) / (2 * eps)
    np.testing.assert_allclose(profile.phase_acceleration(t), acc, rtol=1e-5, atol=1e-6)
    jerk = (profile.phase_acceleration(t + eps) - profile.phase_acceleration(t - eps)) / (2 * eps)
    np.testing.assert_allclose(profile.phase_jerk(t), jerk, rtol=1e-4, atol=1e-4)


def test_default_profile_is_the_cubic_smoothstep_and_saturates():
    profile = BetaPhase(t_ref=2.0)
    t = np.linspace(-1.0, 3.0, 81)
    s = np.clip(t / 2.0, 0.0, 1.0)
    np.testing.assert_allclose(profile.phase(t), 3 * s**2 - 2 * s**3, atol=1e-14)
    assert np.all(profile.phase_velocity(t[(t < 0) | (t > 2)]) == 0.0)
    assert profile.phase_velocity([0.0])[0] == pytest.approx(0.0, abs=1e-9)


def test_a2_b1_ends_at_full_speed():
    profile = BetaPhase(2.0, 1.0, t_ref=1.0)
    assert profile.phase_velocity([1.0 - 1e-9])[0] == pytest.approx(2.0, rel=1e-6)


def test_linear_phase_is_the_classic_normalisation():
    profile = LinearPhase(0.0, 1.6, t_ref=1.2)
    t = np.linspace(0.0, 1.6, 17)
    np.testing.assert_allclose(profile.phase(t), t / 1.6, atol=1e-14)
    assert profile.delta2 == pytest.approx(0.4)


def test_profile_round_trips_through_its_array():
    profile = BetaPhase(2.5, 1.5, 0.1, -0.05, 0.9)
    assert BetaPhase.from_array(profile.to_array()) == profile


@pytest.mark.parametrize(
    "kwargs",
    [{"a": 0.0}, {"b": -1.0}, {"t_ref": 0.0}, {"delta1": 1.0, "t_ref": 0.5}, {"a": np.nan}],
)
def test_bad_profiles_raise(kwargs):
    with pytest.raises(InvalidParameterError):
        BetaPhase(**kwargs)


def test_time_of_phase_rejects_phases_outside_the_unit_interval():
    with pytest.raises(InvalidParameterError, match=r"in \[0, 1\]"):
        BetaPhase().time_of_phase([0.5, 1.2])


@pytest.mark.parametrize("per_row", [False, True])
def test_profile_phases_are_each_profiles_phases_exactly(per_row):
    rng = np.random.default_rng(21)
    shapes = [(2.0, 2.0), (1.5, 1.5), (1.0, 1.0), (2.0, 1.0), (2.7, 1.3)]
    profiles = [
        BetaPhase(*shapes[i % len(shapes)], rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), 1.1)
        for i in range(12)
    ]
    t = rng.uniform(-0.5, 2.0, (12, 40)) if per_row else np.linspace(-0.5, 2.0, 40)
    rows = np.broadcast_to(t, (12, 40))
    expected = np.array([p.phase(row) for p, row in zip(profiles, rows, strict=True)])
    np.testing.assert_array_equal(profile_phases(profiles, t), expected)
