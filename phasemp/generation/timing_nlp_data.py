"""The numbers of the timing program of :func:`~phasemp.generation.timing.refine_timing`.

The program itself is symbolic (:mod:`phasemp.generation.timing_nlp`); this module computes what
fills it, keyed by the names of its blocks: the grid's feature derivatives and beta density for
the initial shape, the limit ratios, the timing prior, the goal times, a feasible initial guess
and the variable bounds.

Internal API of :mod:`phasemp.generation` (not re-exported): :func:`between_grid_ratios`,
:func:`grid_terms`, :func:`problem_data`, :func:`timing_prior`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import special

from phasemp.generation.motion import Motion
from phasemp.generation.timing_nlp import EDGE, TimingStructure
from phasemp.learning.phase import BetaPhase
from phasemp.learning.promp import ProMP

__all__ = ["between_grid_ratios", "grid_terms", "problem_data", "timing_prior"]


def timing_prior(promp: ProMP) -> tuple[np.ndarray, np.ndarray]:
    """Empirical distribution of the training profiles' ``(duration, a, b)``.

    A regulariser is added to the empirical covariance: a variance of (5% of the mean duration)^2
    on the duration and 0.25 on each shape parameter (every profile of a set shares its shape, so
    the shape's own spread is zero).

    Returns:
        Mean, shape (3,), ``[s, 1, 1]``, and covariance, shape (3, 3).
    """
    theta = np.array([[p.duration, p.a, p.b] for p in promp.profiles_])
    mean = theta.mean(axis=0)
    cov = np.cov(theta.T, bias=True) if len(theta) > 1 else np.zeros((3, 3))
    return mean, cov + np.diag([(0.05 * mean[0]) ** 2, 0.25, 0.25])


def grid_terms(
    motion: Motion, shape: tuple[float, float], grid: int, inverse: np.ndarray
) -> dict[str, np.ndarray]:
    """Numbers of the grid for the initial shape and the motion's weights.

    Args:
        motion: The motion (its weights and basis).
        shape: Initial profile shape ``(a, b)``.
        grid: Number of grid points.
        inverse: Inverse limits, shape (3, n_q): velocity, acceleration, jerk, in [s/rad],
            [s^2/rad], [s^3/rad].

    Returns:
        ``V1``-``V3``: ``Psi^(k) w`` at the grid's phases, (grid, n_q); ``f``, ``fp``, ``fpp``:
        the beta density and its derivatives at the uniform s grid, (grid,); ``dphase``: phase
        steps, (grid - 2,); ``v_max``, ``a_max``, ``j_max``: the largest ratios for a unit
        duration per grid point, (grid,).
    """
    s = np.linspace(0.0, 1.0, grid)
    phase, (V1, V2, V3), (f, fp, fpp), (vel, acc, jerk) = _in_unit_time(motion, shape, s)
    return {
        "V1": V1,
        "V2": V2,
        "V3": V3,
        "f": f,
        "fp": fp,
        "fpp": fpp,
        "dphase": np.diff(phase)[: grid - 2],
        "v_max": np.abs(vel * inverse[0]).max(axis=1),
        "a_max": np.abs(acc * inverse[1]).max(axis=1),
        "j_max": np.abs(jerk * inverse[2]).max(axis=1),
    }


def problem_data(
    motion: Motion,
    st: TimingStructure,
    shape: tuple[float, float],
    inverse: np.ndarray,
    cost_weights: tuple[float, float],
    timed: list[int],
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Parameter values, initial guess and variable bounds (without a, b and max t0) by name.

    Args:
        motion: The motion (weights, goal phases and times, learned ProMP).
        st: Structure of the program.
        shape: Initial profile shape ``(a, b)``.
        inverse: Inverse limits, shape (3, n_q) (see :func:`grid_terms`).
        cost_weights: ``(duration_weight, timing_weight)``.
        timed: Indices of the goals with a time.

    Returns:
        Dicts by block name of the parameter values, the initial guess, and the lower and
        upper bounds of the variables.
    """
    a0, b0 = shape
    n_theta = 3 if st.free_shape else 1
    mean, cov = (
        m[:n_theta] if m.ndim == 1 else m[:n_theta, :n_theta] for m in timing_prior(motion.promp)
    )
    phases = np.array([motion.goal_phases[i] for i in timed], dtype=float)
    times = [motion.goals[i].time for i in timed]
    values: dict[str, Any] = {"a": a0, "b": b0, "phase_goal": phases, "t_goal": times}
    values.update(mu=mean, prec=np.linalg.inv(cov), d_ref=mean[0])
    values.update(w_duration=cost_weights[0], w_timing=cost_weights[1])
    values.update(inv_v=inverse[0], inv_a=inverse[1], inv_j=inverse[2])
    values.update(grid_terms(motion, shape, st.grid, inverse))
    d_free = mean[0] - cost_weights[0] * cov[0, 0] / (cost_weights[1] * mean[0] + 1e-300)
    d0 = max(1.01 * fastest_duration(values), d_free)
    u0 = np.clip(special.betaincinv(a0, b0, phases), EDGE, 1.0)
    x0 = {"D": d0, "a": a0, "b": b0, "u": u0, "s": np.linspace(0, 1, st.grid)[1:-1]}
    u_lo, u_hi = (EDGE, 1.0) if st.free_shape else (u0, u0)
    lower = {"D": 1e-3 * mean[0], "u": u_lo, "s": EDGE}
    upper = {"D": 1e3 * mean[0], "u": u_hi, "s": 1.0 - EDGE}
    return values, x0, lower, upper


def between_grid_ratios(motion: Motion, shape: tuple[float, float], grid: int) -> np.ndarray:
    """How much higher each joint's speed, acceleration and jerk peak than on the grid.

    With the shape fixed, the duration scales the k-th derivative of the whole motion by
    ``D^-k``, so the ratio of a joint's largest magnitude over all of ``s`` in [0, 1] to its
    largest on the program's grid holds for every duration: the program's limits divided by
    it hold at every sample of any check. The largest magnitude is found on a grid four times
    finer, then on 65 points across the two cells around each of its maxima (a step of
    1/12672 of the motion on the default grid; against 65539 uniform points the hook task's
    peaks fall short by at most 5e-7 relative, with 33 points by 2.2e-6, on the finer grid
    alone by 5e-4).

    Args:
        motion: The motion (its weights and basis).
        shape: The profile shape ``(a, b)``.
        grid: Number of grid points of the program (uniform in s).

    Returns:
        The ratios, shape (3, n_q), >= 1: velocity, acceleration, jerk.
    """
    fine = 4
    s = np.linspace(0.0, 1.0, fine * (grid - 1) + 1)
    coarse = np.abs(np.stack(_in_unit_time(motion, shape, s)[3]))  # (3, n, n_q)
    peak = coarse.max(axis=1)
    step = s[1]
    best = coarse.argmax(axis=1).ravel()  # (3 * n_q,)
    local = np.clip(s[best][:, None] + np.linspace(-step, step, 65), 0.0, 1.0)
    values = np.stack(_in_unit_time(motion, shape, local.ravel())[3])  # (3, m, n_q)
    values = np.abs(values).reshape(3, len(best), 65, -1)
    k, j = np.divmod(np.arange(len(best)), coarse.shape[2])
    refined = values[k, np.arange(len(best)), :, j].max(axis=1).reshape(peak.shape)
    on_grid = coarse[:, ::fine].max(axis=1)
    return np.maximum(np.maximum(peak, refined) / np.maximum(on_grid, 1e-300), 1.0)


def _in_unit_time(
    motion: Motion, shape: tuple[float, float], s: np.ndarray
) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """The motion over the normalised time ``s`` (n,) of a unit duration.

    Returns:
        The phases (n,); ``Psi^(k) w`` for k = 1, 2, 3, each (n, n_q); the beta density and
        its two derivatives, each (n,); the velocity, acceleration and jerk per unit duration,
        each (n, n_q).
    """
    unit = BetaPhase(shape[0], shape[1], 0.0, 0.0, 1.0)  # s is the time of this profile
    phase = unit.phase(s)
    feats = motion.promp.basis.features_and_derivatives(phase, max_derivative=3)
    W = motion.weights.reshape(motion.robot.n_q, -1).T
    V1, V2, V3 = (F @ W for F in feats[1:])
    f, fp, fpp = unit.phase_velocity(s), unit.phase_acceleration(s), unit.phase_jerk(s)
    vel = V1 * f[:, None]
    acc = V2 * (f**2)[:, None] + V1 * fp[:, None]
    jerk = V3 * (f**3)[:, None] + 3.0 * V2 * (f * fp)[:, None] + V1 * fpp[:, None]
    return phase, [V1, V2, V3], [f, fp, fpp], [vel, acc, jerk]


def fastest_duration(values: dict[str, Any]) -> float:
    """The shortest duration the limits allow for the initial shape, in [s]."""
    speed = float(values["v_max"].max())
    return max(
        speed, float(np.sqrt(values["a_max"].max())), float(np.cbrt(values["j_max"].max())), 1e-6
    )
