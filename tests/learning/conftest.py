"""Shared data for the learning tests: demonstrations from the model's own family and others."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import special

from phasemp.demonstration import Demonstration
from phasemp.learning import GaussianBasis


def _model_family(
    rng: np.random.Generator, n_demos: int = 12, t_ref: float = 1.0, noise: float = 0.0
) -> tuple[list[Demonstration], np.ndarray, np.ndarray]:
    """Noiseless rest-to-rest movements y = Phi(I_22((t - d1) / D)) W with random shifts.

    Returns the demonstrations, the generating onsets delta1 and end shifts delta2 (centred so
    the mean end is at t_ref).
    """
    basis = GaussianBasis()
    W = np.outer(np.linspace(0.0, 1.0, 9), [0.3, 0.2]) + 0.03 * rng.normal(size=(9, 2))
    d1 = rng.uniform(0.1, 0.3, n_demos)
    d2 = rng.uniform(-0.2, 0.2, n_demos)
    d2 -= d2.mean()
    demos = []
    for i in range(n_demos):
        t = np.arange(0.0, t_ref + d2[i] + 0.3, 0.01)
        s = np.clip((t - d1[i]) / (t_ref + d2[i] - d1[i]), 0.0, 1.0)
        y = basis.features(special.betainc(2.0, 2.0, s)) @ W
        demos.append(Demonstration(t, y + noise * rng.normal(size=y.shape)))
    return demos, d1, d2


def _periodic_segments(rng: np.random.Generator, n_demos: int = 12) -> list[Demonstration]:
    """Segments cut at random points from a fast periodic motion: never at rest at the ends."""
    demos = []
    for _ in range(n_demos):
        start, duration = rng.uniform(0.0, 2.0), rng.uniform(0.8, 1.4)
        t = np.arange(0.0, duration, 0.01)
        phase = 2.0 * np.pi * 1.3 * (start + t)
        y = np.c_[np.sin(phase), 0.5 * np.cos(phase + 0.3)]
        demos.append(Demonstration(t, y + 1e-3 * rng.normal(size=y.shape)))
    return demos


def _spatial_only(rng: np.random.Generator, n_demos: int = 12) -> list[Demonstration]:
    """Movements that share one timing exactly and differ only in space."""
    t = np.arange(0.0, 1.2, 0.01)
    s = t / t[-1]
    u = 10 * s**3 - 15 * s**4 + 6 * s**5
    demos = []
    for _ in range(n_demos):
        target = np.array([0.3, 0.2]) + 0.05 * rng.normal(size=2)
        bulge = rng.normal(0.0, 0.03) * np.sin(np.pi * u)[:, None] * np.array([-0.5, 1.0])
        y = np.outer(u, target) + bulge + 5e-4 * rng.normal(size=(len(t), 2))
        demos.append(Demonstration(t, y))
    return demos


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def model_family():
    return _model_family


@pytest.fixture
def periodic_segments():
    return _periodic_segments


@pytest.fixture
def spatial_only():
    return _spatial_only


def _reaching_like(
    rng: np.random.Generator,
    n_demos: int = 12,
    *,
    asymmetric: bool = True,
    overshoot: float = 0.0,
    rests: tuple[float, float] = (0.0, 0.4),
    n_dims: int = 2,
) -> list[Demonstration]:
    """Rest-to-rest movements towards one target whose timing varies as a person's does.

    Per demonstration: a rest of random length before and after (``rests``, in [s]), a
    duration in [0.6, 1.2] s, a speed profile I_{a,b} with a and b drawn independently in
    [1.4, 3.6] (asymmetric) or a = b = 2, in half of them an overshoot of up to ``overshoot``
    of the path that settles by the last sample, a few millimetres of spatial variability and
    0.5 mm of noise.
    """
    target = np.linspace(0.3, -0.2, n_dims)
    perp = np.roll(target, 1) * np.array([-1.0] + [1.0] * (n_dims - 1))
    demos = []
    for _ in range(n_demos):
        before, after = rng.uniform(*rests, size=2)
        duration = rng.uniform(0.6, 1.2)
        a, b = rng.uniform(1.4, 3.6, size=2) if asymmetric else (2.0, 2.0)
        t = np.arange(0.0, before + duration + after, 0.01)
        u = special.betainc(a, b, np.clip((t - before) / duration, 0.0, 1.0))
        if overshoot and rng.uniform() < 0.5:
            r = np.clip((t - before - 0.8 * duration) / (t[-1] - before - 0.8 * duration), 0, 1)
            u = u + overshoot * rng.uniform() * np.sin(np.pi * r) ** 2
        bulge = rng.uniform(0.02, 0.04) * np.sin(np.pi * np.clip(u, 0.0, 1.0))
        y = np.outer(u, target + 0.003 * rng.normal(size=n_dims)) + np.outer(bulge, perp)
        demos.append(Demonstration(t, y + 5e-4 * rng.normal(size=y.shape)))
    return demos


def _time_scaled(rng: np.random.Generator, n_demos: int = 10) -> list[Demonstration]:
    """Copies of one movement played at speeds 0.7-1.4, with equal rests of 0.2 s around it."""
    demos = []
    for _ in range(n_demos):
        duration = 0.9 * rng.uniform(0.7, 1.4)
        t = np.arange(0.0, duration + 0.4, 0.01)
        s = np.clip((t - 0.2) / duration, 0.0, 1.0)
        u = s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
        y = np.c_[0.3 * u, 0.1 * np.sin(np.pi * u)]
        demos.append(Demonstration(t, y + 5e-4 * rng.normal(size=y.shape)))
    return demos


def arm_cut(rng: np.random.Generator, n_demos: int = 34, n_dims: int = 7) -> list[Demonstration]:
    """Joint recordings cut out of a longer movement, never at rest at either end, in [rad].

    A cubic path per joint travelled with a minimum-jerk progress of a skewed normalised time,
    each recording (40-50 samples at 100 Hz) starting 5-25 % into a movement of 0.6-0.9 s;
    0.03 rad of spatial variability, 1 mrad of noise (like the 7-DoF set of issue 12).
    """
    coefficients = rng.normal(0.0, 0.6, (4, n_dims))
    demos = []
    for _ in range(n_demos):
        t = np.arange(int(rng.integers(40, 51))) / 100.0
        duration = rng.uniform(0.6, 0.9)
        s = np.clip((t + rng.uniform(0.05, 0.25) * duration) / duration, 0.0, 1.0)
        s = s ** np.exp(rng.uniform(np.log(0.8), np.log(1.25)))
        u = s**3 * (10.0 - 15.0 * s + 6.0 * s**2)
        path = coefficients + rng.normal(0.0, 0.03, coefficients.shape)
        y = np.stack([u**k for k in range(4)], axis=1) @ path
        demos.append(Demonstration(t, y + 1e-3 * rng.normal(size=y.shape)))
    return demos


#: The sets issue 12 asks every property for: name -> (generator, settings of its ProMPs).
SETS = {
    "asymmetric": (lambda rng: _reaching_like(rng), {}),
    "overshoot": (lambda rng: _reaching_like(rng, overshoot=0.04), {}),
    "random_rests": (lambda rng: _reaching_like(rng, asymmetric=False, rests=(0.0, 0.6)), {}),
    "time_scaled": (_time_scaled, {}),
    "periodic_segments": (_periodic_segments, {}),
    "spatial_only": (_spatial_only, {}),
    "few_many_weights": (lambda rng: _reaching_like(rng, 4), {"n_basis": 12}),
    "arm_cut": (arm_cut, {}),
}


@pytest.fixture(scope="session")
def demo_sets() -> dict[str, tuple[list[Demonstration], dict]]:
    """Every set of :data:`SETS`, drawn with its own seed."""
    return {
        name: (make(np.random.default_rng(100 + i)), kwargs)
        for i, (name, (make, kwargs)) in enumerate(SETS.items())
    }


@pytest.fixture
def reaching_like():
    return _reaching_like
