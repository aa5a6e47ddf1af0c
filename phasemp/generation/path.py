"""The path step of planning: weights that meet the goals exactly, clear of obstacles (IPOPT).

docs/design.md, "Motions a robot executes". :func:`refine_path` takes a :class:`Motion`
(usually conditioned, whose weights are the warm start) and returns it with the most likely
weights under the learned ProMP that meet every goal exactly at its phase (free phases chosen
within their bounds), hold the rest and start conditions, stay within the position limits and
keep the link spheres clear of the obstacles and of each other on a phase grid
(:mod:`phasemp.generation.path_nlp`). The goals' covariances are not used: goals are met.
Self-collision pairs enter the program only where the warm start comes within ``pair_horizon``
of them (the exact check afterwards adds the others if it needs to).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from phasemp.errors import InvalidParameterError, SolverError
from phasemp.generation.motion import Motion
from phasemp.generation.path_line import path_layout
from phasemp.generation.path_nlp import (
    OBSTACLE_SIZES,
    PathProgram,
    PathStructure,
    path_solver,
    target_rows,
)
from phasemp.generation.path_selection import near_obstacles, near_pairs
from phasemp.generation.path_sqp import sqp_path
from phasemp.generation.solver_cache import cached
from phasemp.generation.solver_stats import SolverStats
from phasemp.kinematics.collision import link_spheres
from phasemp.kinematics.obstacles import Box, Capsule, Obstacle, Sphere
from phasemp.learning.covariance import covariance_factor
from phasemp.learning.promp import ProMP
from phasemp.threads import one_blas_thread
from phasemp.via_points import CartesianViaPoint, JointViaPoint

__all__ = ["refine_path"]

_SOLVER_NAMES = {"ipopt": "IPOPT", "sqp": "the SQP (DAQP)"}


@one_blas_thread
def refine_path(
    motion: Motion,
    *,
    grid: int = 30,
    inflation: float = 0.0,
    pair_horizon: float = 0.1,
    position_margin: float = 0.0,
    solver_options: Mapping[str, Any] | None = None,
) -> Motion:
    """The motion with the most likely weights meeting its goals, limits and clearances exactly.

    Args:
        motion: The motion; its weights and goal phases are the initial guess.
        grid: Number of uniform phases of the position limits and the clearances (>= 2).
        inflation: Clearance added to ``motion.margin`` for the link spheres, in [m] (>= 0):
            what verification adds when the exact check finds the spheres too optimistic.
        pair_horizon: Self-collision sphere pairs nearer than this on the warm start's grid
            (beyond their clearance) enter the program, in [m].
        position_margin: Distance kept from the position limits on the grid, in [rad] (>= 0):
            what verification adds when a limit is exceeded between the grid's phases.
        solver_options: Extra ``casadi.nlpsol`` options (hashable values).

    Returns:
        A new motion with the weights and goal phases chosen (``stats["path"]`` IPOPT's).

    Raises:
        InvalidParameterError: A grid below 2 or a negative inflation.
        SolverError: A goal's target inside an obstacle (or nearer than the margin), or IPOPT
            finding no path (a target out of reach, limits or obstacles that exclude every
            path); the message says which, ``status`` is IPOPT's return status.
    """
    if int(grid) != grid or grid < 2 or not (np.isfinite(inflation) and inflation >= 0.0):
        raise InvalidParameterError(
            f"expected an integer grid >= 2 and an inflation >= 0 in [m], got {grid!r}, "
            f"{inflation!r}"
        )
    _check_goals_clear(motion)
    robot, promp = motion.robot, motion.promp
    spheres = cached(("link spheres", robot), lambda: link_spheres(robot))
    clearance = motion.margin + float(inflation)
    pair_clearances = motion.self_margins()[spheres.pair_owners] + float(inflation)
    model = promp.with_weight_distribution(motion.weights, promp.cov_w_)
    warm = model.mean(np.linspace(0.0, 1.0, int(grid)))  # (grid, n_q) [rad]
    pairs = near_pairs(motion, spheres, warm, pair_clearances, pair_horizon)
    st = PathStructure(
        promp.basis.n_basis,
        promp.basis.width,
        int(grid),
        tuple(_goal_key(motion, goal) for goal in motion.goals),
        motion.rest,
        motion.start is not None,
        near_obstacles(motion, spheres, warm, clearance, pair_horizon),
        tuple(
            (float(j), *c, r)
            for j, c, r in zip(spheres.joints, spheres.centers, spheres.radii, strict=True)
        ),
        tuple(pair for _, pair in pairs),
        tuple(sorted((solver_options or {}).items())),
    )
    L = covariance_factor(promp.cov_w_)
    singular = np.linalg.svd(L, compute_uv=False)
    fixed = all(g.phase_bounds is None for g in motion.goals)
    st = replace(
        st, sqp=bool(st.obstacles or st.pairs) and fixed and singular.min() > 1e-12 * singular.max()
    )
    L_inv = np.linalg.pinv(L)
    p = np.concatenate(
        [
            promp.mean_w_,
            (L_inv.T @ L_inv).ravel(order="F"),
            _targets(motion).ravel(order="F"),
            np.zeros(robot.n_q) if motion.start is None else motion.start,
            _obstacle_data(motion.obstacles, clearance),
            pair_clearances[[k for k, _ in pairs]],
        ]
    )
    lbx, ubx, x0 = _variables(motion, st, (model, warm))
    with path_solver(robot, st) as (program, sizes):
        lbg, ubg = _constraint_bounds(motion, sizes, int(grid), float(position_margin))
        x, g, stats = _solve(program, (st, sizes), (x0, lbx, ubx, lbg, ubg, p), motion, L)
    feasible = bool(np.all(np.maximum(g - ubg, lbg - g) <= 1e-8))
    # An iteration limit with every constraint met leaves a valid path, not proven most likely:
    # the status says so, and verification checks the path as any other.
    if not stats.success and not (feasible and stats.status == "Maximum_Iterations_Exceeded"):
        why = _worst_group(g, lbg, ubg, sizes)
        raise SolverError(
            f"no path meets the goals: {_SOLVER_NAMES[stats.solver]} returned {stats.status} after "
            f"{stats.iterations} iterations; the most violated constraints are {why}",
            status=stats.status,
        )
    n_w, n_g = promp.n_weights, len(motion.goals)
    w = x[:n_w]
    phases = np.clip(x[n_w : n_w + n_g], 0.0, 1.0)
    return motion.replaced(weights=w, goal_phases=phases, stats={**motion.stats, "path": stats})


def _solve(
    program: PathProgram,
    structure: tuple[PathStructure, dict[str, int]],
    data: tuple[np.ndarray, ...],
    motion: Motion,
    L: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, SolverStats]:
    """The program solved: by SQP with clearance rows, else (or where the SQP fails) by IPOPT.

    The SQP (:mod:`phasemp.generation.path_sqp`) works in whitened weights (an invertible
    factor ``L`` of ``cov_w``) and on goals at fixed phases (a free phase's steps, which cost
    nothing in the objective, zigzagged in its trust region); ``st.sqp`` says whether it
    applies. A point where it finds that no step reduces the largest
    violation is reported with IPOPT's status for it (``Infeasible_Problem_Detected``).

    Returns:
        The variables, the constraints there and the statistics.
    """
    st, sizes = structure
    x0, lbx, ubx, lbg, ubg, p = data
    start = time.perf_counter()
    if st.sqp:
        n_q = motion.robot.n_q
        keep = program.keep
        rest = np.arange(sizes["goals"], sizes["goals"] + sizes["rest"])  # rest, start, ties
        rows = (keep, np.isin(keep, rest))
        layout = path_layout(n_q, st.n_basis, st.width, st.goals, st.grid, rows)
        functions = program.functions.bind(p)
        bounds = (lbx, ubx, lbg, ubg)
        result = sqp_path(functions, layout, x0, bounds, (motion.promp.mean_w_, L))
        if result.converged or result.status == "infeasible":
            g = functions.constraints(result.x)
            seconds = time.perf_counter() - start
            status = "Solve_Succeeded" if result.converged else "Infeasible_Problem_Detected"
            stats = SolverStats(status, result.steps, seconds, result.converged, "sqp")
            return result.x, g, stats
    solver = program.ipopt
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg, p=p)
    stats = SolverStats.from_casadi(solver, time.perf_counter() - start)
    return np.asarray(sol["x"]).ravel(), np.asarray(sol["g"]).ravel(), stats


def _goal_key(motion: Motion, goal: JointViaPoint | CartesianViaPoint) -> tuple[Any, ...]:
    if isinstance(goal, JointViaPoint):
        return ("joint", goal.dimensions(motion.robot.n_q))
    pos = goal.position_axes if goal.position is not None else ()
    rot = goal.orientation_axes if goal.rotation is not None else ()
    return ("cartesian", motion.robot.frame_id(goal.frame), pos, rot)


def _targets(motion: Motion) -> np.ndarray:
    out = np.zeros((target_rows(motion.robot.n_q), len(motion.goals)))
    for i, goal in enumerate(motion.goals):
        if isinstance(goal, JointViaPoint):
            out[: goal.value.size, i] = goal.value
            continue
        if goal.position is not None:
            out[:3, i] = goal.position
        if goal.rotation is not None:
            out[3:12, i] = goal.rotation.ravel(order="F")
    return out


def _obstacle_data(obstacles: tuple[Obstacle, ...], clearance: float) -> np.ndarray:
    parts: list[np.ndarray] = []
    for o in obstacles:
        if isinstance(o, Sphere):
            parts.append(np.r_[o.center, o.radius + clearance])
        elif isinstance(o, Box):
            assert o.rotation is not None
            parts.append(np.r_[o.center, o.rotation.ravel(order="F"), o.half_extents, clearance])
        else:
            assert isinstance(o, Capsule)
            parts.append(np.r_[o.start, o.end, o.radius + clearance])
        assert parts[-1].size == OBSTACLE_SIZES[type(o).__name__]
    return np.concatenate(parts) if parts else np.zeros(0)


def _variables(
    motion: Motion, st: PathStructure, warm: tuple[ProMP, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Bounds and initial guess of ``[w, phases, q at Cartesian goals, q on the grid]``.

    ``warm`` holds the ProMP with the motion's weights as its mean and its configurations on
    the grid, (grid, n_q) [rad].
    """
    n_w = motion.promp.n_weights
    lo = np.array([g.phase_bounds[0] if g.phase_bounds else g.phase for g in motion.goals])
    hi = np.array([g.phase_bounds[1] if g.phase_bounds else g.phase for g in motion.goals])
    phases = np.clip(motion.goal_phases, lo, hi)
    model, q_warm = warm
    cart = [
        p for g, p in zip(motion.goals, phases, strict=True) if isinstance(g, CartesianViaPoint)
    ]
    q_goals = model.mean(np.array(cart)).ravel() if cart else np.zeros(0)
    clearance = bool(st.obstacles or st.pairs)
    q_grid = q_warm.ravel() if clearance else np.zeros(0)
    n_q_vars = q_goals.size + q_grid.size
    lower = np.r_[np.full(n_w, -np.inf), lo, np.full(n_q_vars, -np.inf)]
    upper = np.r_[np.full(n_w, np.inf), hi, np.full(n_q_vars, np.inf)]
    return lower, upper, np.r_[motion.weights, phases, q_goals, q_grid]


def _constraint_bounds(
    motion: Motion, sizes: dict[str, int], grid: int, position_margin: float
) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the groups in order: goals, rest (equalities), limits, obstacles, pairs (>= 0)."""
    lower, upper = [], []
    for name, size in sizes.items():
        if name == "limits":
            lower.append(np.tile(motion.limits.lower + position_margin, grid))
            upper.append(np.tile(motion.limits.upper - position_margin, grid))
        elif name in ("obstacles", "pairs"):
            lower.append(np.zeros(size))
            upper.append(np.full(size, np.inf))
        else:
            lower.append(np.zeros(size))
            upper.append(np.zeros(size))
    return np.concatenate(lower), np.concatenate(upper)


def _worst_group(g: np.ndarray, lbg: np.ndarray, ubg: np.ndarray, sizes: dict[str, int]) -> str:
    """Which constraint group the failed solution violates most, and by how much."""
    over = np.maximum(g - ubg, lbg - g)
    parts, k = [], 0
    names = {"goals": "the goals", "rest": "rest and start", "limits": "the position limits"}
    names.update(obstacles="the obstacle clearances", pairs="the self-collision clearances")
    for name, size in sizes.items():
        if size:
            parts.append((float(over[k : k + size].max()), names[name]))
        k += size
    worst = max(parts)
    return f"{worst[1]} (by {worst[0]:.3g} in their units: m, rad or m^2)"


def _check_goals_clear(motion: Motion) -> None:
    """A Cartesian goal's target position inside an obstacle (within the margin) cannot be met.

    Raises:
        SolverError: Naming the goal, the obstacle and the distance (status "infeasible").
    """
    for i, goal in enumerate(motion.goals):
        if not isinstance(goal, CartesianViaPoint) or goal.position is None:
            continue
        if goal.position_axes != (0, 1, 2):
            continue
        for k, obstacle in enumerate(motion.obstacles):
            d = float(obstacle.distance(goal.position))
            if d < motion.margin:
                raise SolverError(
                    f"goal {i}'s target {goal.position.tolist()} m is {d:.3g} m from obstacle "
                    f"{k} ({type(obstacle).__name__}), within the margin {motion.margin} m: the "
                    "obstacle covers the goal",
                    status="infeasible",
                )
