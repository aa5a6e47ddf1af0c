"""The path program of :func:`~phasemp.generation.path.refine_path`, built in CasADi.

Over the weights ``w`` and the goals' phases it minimises the Mahalanobis distance
``(w - mean_w)^T cov_w^-1 (w - mean_w)`` to the learned ProMP subject to: joint goals
``Psi(phase_i) w = value`` and Cartesian goals through the symbolic forward kinematics (the
orientation through the skew part of ``E = R* R^T``, regular at the solution), the rest
conditions ``dPsi/dphase(0) w = dPsi/dphase(1) w = 0``, the start ``Psi(0) w = q_start``, the
position limits on a phase grid, and on that grid the clearance of the link spheres from each
obstacle and between the sphere pairs the SRDF enables. Obstacle data, targets and margins are
parameters, so one solver serves every call of the same structure
(:mod:`phasemp.generation.solver_cache`).

Internal API of :mod:`phasemp.generation` (not re-exported): :class:`PathStructure`,
:func:`path_solver`.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import casadi
import numpy as np

from phasemp.generation.path_functions import PathFunctions
from phasemp.generation.solver_cache import borrowed
from phasemp.generation.symbolic_basis import symbolic_features
from phasemp.kinematics.robot import RobotModel
from phasemp.kinematics.symbolic import fk_function, points_function
from phasemp.learning.basis import GaussianBasis

__all__ = [
    "OBSTACLE_SIZES",
    "PathProgram",
    "PathStructure",
    "path_solver",
    "target_rows",
    "tie_rows",
]

# Parameters per obstacle kind: sphere (centre, radius + clearance), box (centre, vec(R),
# half extents, clearance), capsule (start, end, radius + clearance).
OBSTACLE_SIZES = {"Sphere": 4, "Box": 16, "Capsule": 7}


def target_rows(n_q: int) -> int:
    """Rows of a goal's target parameters: position (3) and vec(rotation) (9), or a joint value."""
    return max(12, n_q)


@dataclass(frozen=True)
class PathStructure:
    """What changes the shape of the path program (with the robot, the solver's key).

    Attributes:
        n_basis: Basis functions per joint.
        width: Their width.
        grid: Number of phases of the grid (limits and clearance).
        goals: Per goal: ("joint", dims) or ("cartesian", frame id, position axes, orientation
            axes), the axes empty when that part is free.
        rest: Whether the rest conditions hold.
        start: Whether the start configuration is fixed.
        obstacles: Per obstacle its kind ("Sphere", "Box", "Capsule") and the indices of the
            spheres kept clear of it (those that come near it).
        spheres: Link spheres as (joint, centre x, y, z, radius) rows.
        pairs: Sphere index pairs kept apart.
        options: Extra IPOPT options, sorted.
        sqp: Whether the program is solved by sequential QPs (clearance rows, goals at fixed
            phases, an invertible ``cov_w``); IPOPT is then the fallback (with the exact
            Hessian: a limited-memory one built in 1.5 s against 3.7 s on the Panda with a
            sphere, but failed in step computation where the SQP had failed).
    """

    n_basis: int
    width: float
    grid: int
    goals: tuple[tuple[Any, ...], ...]
    rest: bool
    start: bool
    obstacles: tuple[tuple[str, tuple[int, ...]], ...]
    spheres: tuple[tuple[float, ...], ...]
    pairs: tuple[tuple[int, int], ...]
    options: tuple[tuple[str, Any], ...]
    sqp: bool = False


def tie_rows(n_q: int, st: PathStructure) -> np.ndarray:
    """Indices of the rows of ``g`` that tie a configuration variable to ``Psi w``.

    The Cartesian goals' configurations (first in each Cartesian goal's rows) and the grid's
    (last in the rest group, with clearance constraints): the rows
    :func:`~phasemp.generation.path_sqp.sqp_path` eliminates.
    """
    out: list[int] = []
    k = 0
    for goal in st.goals:
        if goal[0] == "joint":
            k += len(goal[1])
            continue
        out.extend(range(k, k + n_q))
        k += n_q + len(goal[2]) + len(goal[3])
    k += 2 * n_q * st.rest + n_q * st.start
    if st.obstacles or st.pairs:
        out.extend(range(k, k + n_q * st.grid))
    return np.array(out, dtype=int)


class PathProgram:
    """The path program of a structure: its IPOPT solver and its constraint functions.

    Each is built when first asked for: the sequential QPs need only ``g`` and its Jacobian
    (built in about a third of the time IPOPT's symbolic Hessian takes), IPOPT is then only
    their fallback.

    Args:
        nlp: CasADi's ``{"x", "p", "f", "g"}``.
        options: ``casadi.nlpsol`` options.
        keep: The rows of ``g`` the sequential QPs step on (not the ties, :func:`tie_rows`).
    """

    def __init__(
        self, nlp: dict[str, casadi.SX], options: dict[str, Any], keep: np.ndarray
    ) -> None:
        self._nlp, self._options, self.keep = nlp, options, keep

    @cached_property
    def ipopt(self) -> casadi.Function:
        """The IPOPT solver, ``casadi.nlpsol``."""
        return casadi.nlpsol("refine_path", "ipopt", self._nlp, self._options)

    @cached_property
    def functions(self) -> PathFunctions:
        """``g`` and the Jacobian of the kept rows, evaluated into buffers bound once."""
        x, p, g = self._nlp["x"], self._nlp["p"], self._nlp["g"]
        values = casadi.Function("path_g", [x, p], [g])
        jacobian = casadi.Function("path_jac_g", [x, p], [g, casadi.jacobian(g, x)])
        return PathFunctions((values, jacobian), self.keep)


def path_solver(
    robot: RobotModel, st: PathStructure
) -> AbstractContextManager[tuple[PathProgram, dict[str, int]]]:
    """The program of a structure and the sizes of its constraint groups, in order.

    The program is borrowed for a with-block, one thread at a time
    (:func:`~phasemp.generation.solver_cache.borrowed`).

    Variables ``x = [w (n_q n_basis), phases (n_goals), q at the Cartesian goals (n_q each),
    q on the grid (n_q each, only with clearance constraints)]``: the kinematics see only their
    own configuration, so the Hessian stays a small block per configuration (posed on ``w``
    alone, a Hessian evaluation took 7 ms on the Panda, 30 ms per IPOPT iteration); parameters
    ``p = [mean_w, vec(cov_w^-1), goal targets (:func:`target_rows` per goal: position,
    vec(rotation), or the joint value), q_start (n_q), obstacle data, the clearance of each
    sphere pair]``.
    """
    return borrowed(("path", robot, st), lambda: _build(robot, st))


def _build(robot: RobotModel, st: PathStructure) -> tuple[PathProgram, dict[str, int]]:
    n_q, nb = robot.n_q, st.n_basis
    n_w, n_g = n_q * nb, len(st.goals)
    w, phase = casadi.SX.sym("w", n_w), casadi.SX.sym("phase", n_g)
    mean, P = casadi.SX.sym("mean", n_w), casadi.SX.sym("P", n_w, n_w)
    targets = casadi.SX.sym("targets", target_rows(n_q), n_g)
    q_start = casadi.SX.sym("q_start", n_q)
    obstacle_p = casadi.SX.sym("obstacles", sum(OBSTACLE_SIZES[k] for k, _ in st.obstacles))
    pair_clearance = casadi.SX.sym("pair_clearance", len(st.pairs))
    Wt = casadi.reshape(w, nb, n_q)  # (n_basis, n_q): column d holds joint d's weights
    groups: dict[str, list[casadi.SX]] = {"goals": [], "rest": [], "limits": []}
    groups.update(obstacles=[], pairs=[])
    n_cart = sum(goal[0] == "cartesian" for goal in st.goals)
    Qg = casadi.SX.sym("q_goals", n_q, n_cart)
    _goal_rows(robot, st, Wt, phase, targets, Qg, groups["goals"])
    basis = GaussianBasis(nb, st.width)
    if st.rest:
        groups["rest"].append(
            casadi.vec(casadi.mtimes(casadi.DM(basis.features([0.0, 1.0], 1)), Wt))
        )
    if st.start:
        groups["rest"].append(casadi.mtimes(casadi.DM(basis.features([0.0])), Wt).T - q_start)
    Q = casadi.mtimes(casadi.DM(basis.features(np.linspace(0.0, 1.0, st.grid))), Wt)  # (grid, n_q)
    groups["limits"].append(casadi.vec(Q.T))
    clearance = bool(st.obstacles or st.pairs)
    Qc = casadi.SX.sym("q_grid", n_q, st.grid if clearance else 0)
    if clearance:
        groups["rest"].append(casadi.vec(Qc - Q.T))
    _clearance_rows(robot, st, Qc, obstacle_p, pair_clearance, groups)
    g = [casadi.vertcat(*rows) for rows in groups.values() if rows]
    sizes = {k: int(sum(r.shape[0] for r in rows)) for k, rows in groups.items()}
    d = w - mean
    opts: dict[str, Any] = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    opts.update({"ipopt.tol": 1e-9, "ipopt.constr_viol_tol": 1e-10, "ipopt.max_iter": 500})
    opts["ipopt.mu_strategy"] = "adaptive"
    opts.update(dict(st.options))
    nlp = {
        "x": casadi.vertcat(w, phase, casadi.vec(Qg), casadi.vec(Qc)),
        "p": casadi.vertcat(
            mean, casadi.vec(P), casadi.vec(targets), q_start, obstacle_p, pair_clearance
        ),
        "f": casadi.dot(d, casadi.mtimes(P, d)),
        "g": casadi.vertcat(*g),
    }
    keep = np.setdiff1d(np.arange(sum(sizes.values())), tie_rows(n_q, st))
    return PathProgram(nlp, opts, keep), sizes


def _goal_rows(
    robot: RobotModel,
    st: PathStructure,
    Wt: casadi.SX,
    phase: casadi.SX,
    targets: casadi.SX,
    Qg: casadi.SX,
    rows: list[casadi.SX],
) -> None:
    """Equalities of the goals at their (variable) phases; Cartesian ones through ``Qg``."""
    if not st.goals:
        return
    phi = symbolic_features(np.linspace(0.0, 1.0, st.n_basis), st.width, phase)  # (n_g, nb)
    fks: dict[int, casadi.Function] = {}
    k = 0
    for i, goal in enumerate(st.goals):
        q_i = casadi.mtimes(phi[i, :], Wt).T  # (n_q, 1)
        if goal[0] == "joint":
            dims = list(goal[1])
            rows.append(q_i[dims] - targets[: len(dims), i])
            continue
        rows.append(Qg[:, k] - q_i)
        q_i, k = Qg[:, k], k + 1
        _, fid, pos_axes, rot_axes = goal
        if fid not in fks:
            fks[fid] = fk_function(robot, robot.model.frames[fid].name)
        position, R = fks[fid](q_i)
        if pos_axes:
            rows.append((position - targets[:3, i])[list(pos_axes)])
        if rot_axes:
            E = casadi.mtimes(casadi.reshape(targets[3:, i], 3, 3), R.T)
            skew = casadi.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]) / 2.0
            rows.append(skew[list(rot_axes)])


def _clearance_rows(
    robot: RobotModel,
    st: PathStructure,
    Q: casadi.SX,
    obstacle_p: casadi.SX,
    pair_clearance: casadi.SX,
    groups: dict[str, list[casadi.SX]],
) -> None:
    """Squared distances minus squared clearances (>= 0) of the spheres along the grid's chords.

    ``Q`` holds the grid's configurations as columns, (n_q, grid). The squared distance ``f``
    to a convex set is convex with a 2-Lipschitz gradient, so on the chord from ``a`` to ``b``
    ``f >= min(f(a), f(b)) - |b - a|^2 / 4`` (equality for a sphere passed tangentially): a row
    ``f(c_j) - r^2 - (|c_j - c_(j-1)|^2 + |c_(j+1) - c_j|^2) / 4 >= 0`` at every grid point
    keeps the centre clear along the chords between them, not only at the grid's phases. A
    pair of spheres is the same for their difference against the origin.
    """
    if not (st.obstacles or st.pairs):
        return
    spheres = np.array(st.spheres, dtype=float).reshape(-1, 5)
    centres_of = points_function(robot, spheres[:, 0].astype(int), spheres[:, 1:4])
    radii = spheres[:, 4]
    C = [centres_of(Q[:, j]) for j in range(st.grid)]  # each (3, n_spheres)
    for j in range(st.grid):
        offset = 0
        for kind, near in st.obstacles:
            data = obstacle_p[offset : offset + OBSTACLE_SIZES[kind]]
            offset += OBSTACLE_SIZES[kind]
            for s in near:
                room = _chords(st.grid, j, lambda k, s=s: C[k][:, s])
                groups["obstacles"].append(_obstacle_gap(kind, data, C[j][:, s], radii[s]) - room)
        for i, (a, b) in enumerate(st.pairs):
            room = _chords(st.grid, j, lambda k, a=a, b=b: C[k][:, a] - C[k][:, b])
            gap = C[j][:, a] - C[j][:, b]
            reach = radii[a] + radii[b] + pair_clearance[i]
            groups["pairs"].append(casadi.dot(gap, gap) - reach**2 - room)


def _chords(grid: int, j: int, point: Any) -> casadi.SX:
    """A quarter of the squared chords from grid point ``j`` to its neighbours."""
    out = casadi.SX(0.0)
    for k in (j - 1, j + 1):
        if 0 <= k < grid:
            chord = point(k) - point(j)
            out += casadi.dot(chord, chord) / 4.0
    return out


def _obstacle_gap(kind: str, data: casadi.SX, c: casadi.SX, r: float) -> casadi.SX:
    """Squared distance of a sphere centre ``c`` to an obstacle minus its squared clearance."""
    if kind == "Sphere":
        gap = c - data[:3]
        return casadi.dot(gap, gap) - (r + data[3]) ** 2
    if kind == "Box":
        R = casadi.reshape(data[3:12], 3, 3)
        local = casadi.mtimes(R.T, c - data[:3])
        excess = casadi.fmax(casadi.fabs(local) - data[12:15], 0.0)
        return casadi.dot(excess, excess) - (r + data[15]) ** 2
    a, b = data[:3], data[3:6]
    axis = b - a
    s = casadi.fmin(
        casadi.fmax(casadi.dot(c - a, axis) / casadi.fmax(casadi.dot(axis, axis), 1e-12), 0.0), 1.0
    )
    gap = c - (a + s * axis)
    return casadi.dot(gap, gap) - (r + data[6]) ** 2
