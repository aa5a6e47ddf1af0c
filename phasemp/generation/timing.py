"""The timing step of planning: the phase profile under velocity, acceleration and jerk limits.

docs/design.md, "Timing and constraints". :func:`refine_timing` takes a :class:`Motion` whose
path (weights) is chosen and returns it with the profile (duration, onset, shape) that
minimises ``duration_weight * D / D_mean + timing_weight * 0.5 |theta - mean|^2_{cov^-1}``
(``theta = D``, or ``(D, a, b)`` with a free shape, against the learned timing) under the limits
on a grid and the goals' times (:mod:`phasemp.generation.timing_nlp`). With the shape fixed,
each joint's limits in the program are first divided by how much higher the path peaks between
the grid's points than on them (the same for every duration: :func:`between_grid_ratios`), so
that one solve keeps them everywhere. The limits are then checked at the controller's rate by
the exact derivatives; where a sample still exceeds one, the program's limits are tightened by
that ratio and it is solved again, so the returned motion keeps every limit at every sample of
the check.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from phasemp.errors import InvalidParameterError, SolverError
from phasemp.generation.motion import Motion
from phasemp.generation.solver_stats import SolverStats
from phasemp.generation.timing_nlp import TimingStructure, timing_solver
from phasemp.generation.timing_nlp_data import (
    between_grid_ratios,
    fastest_duration,
    problem_data,
)
from phasemp.learning.phase import BetaPhase
from phasemp.threads import one_blas_thread

__all__ = ["refine_timing"]

_ROUNDS = 8  # tightenings of the limits before giving up


@one_blas_thread
def refine_timing(
    motion: Motion,
    *,
    grid: int = 100,
    shape: str = "auto",
    shape_bounds: tuple[float, float] = (2.0, 8.0),
    max_onset: float = 0.0,
    duration_weight: float = 1.0,
    timing_weight: float = 1.0,
    rate: float = 1000.0,
    solver_options: Mapping[str, Any] | None = None,
) -> Motion:
    """The motion with the phase profile its limits allow, checked at ``rate``.

    Args:
        motion: The motion; its weights and goal phases are kept.
        grid: Number of normalised times of the constraints (>= 10).
        shape: ``"learned"`` keeps the ProMP's profile shape; ``"free"`` optimises (a, b)
            within ``shape_bounds``; ``"auto"`` keeps the learned shape when it suits the
            motion (a, b >= 2 for a motion at rest at its ends, a, b in {1} or >= 2 otherwise)
            and frees it otherwise (a classic ProMP's linear profile is never at rest).
        shape_bounds: Bounds of a and b with a free shape (the phase acceleration at the ends
            is finite only for a, b = 1 or >= 2, hence the default lower bound 2).
        max_onset: Latest admissible onset after the start, in [s] (0: it moves at once).
        duration_weight: Weight of the duration term (>= 0).
        timing_weight: Weight of the deviation from the learned timing (>= 0); 0 gives the
            fastest motion the limits allow.
        rate: Samples per second of the check, in [Hz].
        solver_options: Extra ``casadi.nlpsol`` options (hashable values).

    Returns:
        A new motion with the profile (``stats["timing"]`` IPOPT's).

    Raises:
        InvalidParameterError: Bad settings, missing velocity, acceleration or jerk limits, or
            a rest-to-rest motion with a learned shape that is not at rest at its ends.
        SolverError: No timing meets the limits and the goals' times (a goal time earlier than
            the limits allow is named, with the earliest time they allow).
    """
    limits = motion.limits.require()
    free = _checked(motion, grid, shape, shape_bounds, max_onset, (duration_weight, timing_weight))
    lo, hi = (float(v) for v in shape_bounds)
    timed = [i for i, g in enumerate(motion.goals) if g.time is not None]
    st = TimingStructure(
        motion.robot.n_q, int(grid), free, len(timed), tuple(sorted((solver_options or {}).items()))
    )
    a0, b0 = (
        (float(np.clip(v, lo, hi)) for v in motion.promp.shape_) if free else motion.promp.shape_
    )
    inverse = 1.0 / np.array([limits.of_derivative(k) for k in (1, 2, 3)])
    if not free:  # what the motion reaches between the grid's points, ahead of the check
        inverse = inverse * between_grid_ratios(motion, (a0, b0), st.grid) * (1.0 + 1e-5)
    for _ in range(_ROUNDS):
        values, x0, lower, upper = problem_data(
            motion, st, (a0, b0), inverse, (duration_weight, timing_weight), timed
        )
        if not free:
            _check_goal_times(motion, timed, values, x0["u"], max_onset)
        lower.update(a=lo, b=lo, t0=0.0)
        upper.update(a=hi, b=hi, t0=max_onset)
        out = _solve(motion, st, values, x0, lower, upper, (a0, b0))
        ratios = out.check_limits(rate).ratios[1:]
        worst = ratios.max(axis=1)  # per derivative
        if np.all(worst <= 1.0):
            return out
        inverse = inverse * np.maximum(worst, 1.0)[:, None] * (1.0 + 1e-6)
    raise SolverError(
        f"the timing keeps exceeding the limits between its grid points after {_ROUNDS} "
        f"tightenings (worst ratio {float(worst.max()):.6g}); refine the grid",
        status="limits",
    )


def _solve(
    motion: Motion,
    st: TimingStructure,
    values: dict[str, Any],
    x0: dict[str, Any],
    lower: dict[str, Any],
    upper: dict[str, Any],
    shape0: tuple[float, float],
) -> Motion:
    with timing_solver(st) as (solver, xl, pl, n_g, n_limits):
        lbg, ubg = np.zeros(n_g), np.zeros(n_g)
        lbg[:n_limits], ubg[:n_limits] = -1.0, 1.0
        start = time.perf_counter()
        sol = solver(
            x0=xl.pack(x0),
            lbx=xl.pack(lower, -np.inf),
            ubx=xl.pack(upper, np.inf),
            lbg=lbg,
            ubg=ubg,
            p=pl.pack(values),
        )
        stats = SolverStats.from_casadi(solver, time.perf_counter() - start)
    if not stats.success:
        raise SolverError(
            f"no timing meets the limits and the goals' times: IPOPT returned {stats.status} "
            f"after {stats.iterations} iterations (goal times that need more speed than the "
            "limits allow?)",
            status=stats.status,
        )
    xs = np.asarray(sol["x"]).ravel()
    D, t0 = float(xl.get(xs, "D")[0]), max(float(xl.get(xs, "t0")[0]), 0.0)
    # IPOPT may end a hair outside its bounds (bound relaxation): clip into them.
    a, b = (
        (float(np.clip(xl.get(xs, k)[0], lower[k], upper[k])) for k in "ab")
        if st.free_shape
        else shape0
    )
    t_ref = motion.promp.t_ref_
    profile = BetaPhase(a, b, t0, t0 + D - t_ref, t_ref)
    return motion.replaced(profile=profile, stats={**motion.stats, "timing": stats})


def _check_goal_times(
    motion: Motion, timed: list[int], values: dict[str, Any], u: np.ndarray, max_onset: float
) -> None:
    """With the learned shape, a goal time earlier than the fastest timing allows is infeasible.

    Raises:
        SolverError: Naming the goal, its time and the earliest time the limits allow.
    """
    fastest = fastest_duration(values)
    for k, i in enumerate(timed):
        earliest = fastest * float(u[k])
        time_i = float(motion.goals[i].time)  # type: ignore[arg-type]
        if time_i < earliest * (1.0 - 1e-9):
            raise SolverError(
                f"goal {i} must be passed {time_i:.4g} s after the start, at phase "
                f"{float(motion.goal_phases[i]):.4g}; the limits let the motion reach that phase "
                f"no earlier than {earliest:.4g} s: the limits are too tight for its time",
                status="infeasible",
            )


def _checked(
    motion: Motion,
    grid: int,
    shape: str,
    shape_bounds: tuple[float, float],
    max_onset: float,
    weights: tuple[float, float],
) -> bool:
    """Check the settings; whether the shape is free."""
    if shape not in ("learned", "free", "auto"):
        raise InvalidParameterError(f"expected shape 'learned', 'free' or 'auto', got {shape!r}")
    a, b = motion.promp.shape_
    if shape == "auto":
        fits = min(a, b) >= 2.0 if motion.rest else all(v == 1.0 or v >= 2.0 for v in (a, b))
        shape = "learned" if fits else "free"
    lo, hi = (float(v) for v in shape_bounds)
    if int(grid) != grid or grid < 10 or not 1.0 <= lo <= hi or not max_onset >= 0.0:
        raise InvalidParameterError(
            "expected an integer grid >= 10, 1 <= shape_bounds[0] <= shape_bounds[1] and "
            f"max_onset >= 0, got {grid!r}, {shape_bounds}, {max_onset}"
        )
    if not min(weights) >= 0.0:
        raise InvalidParameterError(f"expected cost weights >= 0, got {weights}")
    if shape == "learned" and any(v < 1.0 or 1.0 < v < 2.0 for v in (a, b)):
        raise InvalidParameterError(
            f"the learned profile shape (a, b) = {(a, b)} has an infinite phase velocity or "
            "acceleration at an end, so no duration meets finite limits; use shape='free'"
        )
    if shape == "learned" and motion.rest and min(a, b) < 2.0:
        raise InvalidParameterError(
            f"a motion at rest at both ends needs a profile with a, b >= 2 (zero phase velocity "
            f"at the ends); the learned shape is (a, b) = {(a, b)}: use shape='free'"
        )
    if shape == "free" and motion.rest and lo < 2.0:
        raise InvalidParameterError(
            f"a motion at rest at both ends needs shape_bounds[0] >= 2, got {shape_bounds}"
        )
    return shape == "free"
