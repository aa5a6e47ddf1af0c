"""Phase-profile refinement under joint limits: a CasADi nonlinear program (DESIGN.md point 11).

The motion ``q(t) = Psi(phase(t)) w`` starts at the onset ``t0`` and lasts ``D``; its phase is
``phase = I_{a,b}(s)`` over the normalised time ``s = (t - t0) / D`` (DESIGN.md point 2). On a
grid ``s_j`` the time derivatives follow from the chain rule with the beta density ``f``:
``qd = dPsi/dphase w f(s) / D`` and ``qdd = (d2Psi/dphase2 w f(s)^2 + dPsi/dphase w f'(s)) / D^2``.
The grid's phases are fixed (a uniform s grid under the initial shape), so the features there
are numbers; with the shape fixed so are ``f`` and ``f'`` (scipy, exact), with a free shape the
grid's times ``s_j`` become variables tied to the phases by Simpson's rule and ``f`` a CasADi
expression of ``(a, b, s_j)``. Via-point phases under a free shape use 16-point Gauss-Legendre
quadrature of ``I_{a,b}``. One IPOPT solver is built per problem structure and cached; the data
(weights, limits, timing prior, via-points) enter as parameters.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi
import numpy as np
from numpy.typing import ArrayLike
from scipy import special

from phasemp.errors import InvalidParameterError, InvalidViaPointError, SolverError
from phasemp.kinematics.robot import RobotModel
from phasemp.learning.phase import BetaPhase
from phasemp.learning.promp import ProMP
from phasemp.learning.via_points import JointViaPoint

__all__ = [
    "FreePhaseViaPoint",
    "SolverStats",
    "TimedTrajectory",
    "refine_timing",
    "symbolic_features",
    "timing_prior",
]

_EDGE = 1e-9  # grid ends and via-point times stay this far inside (0, 1): log(s) stays finite
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_GL_X, _GL_W = 0.5 * (_GL_X + 1.0), 0.5 * _GL_W  # Gauss-Legendre nodes and weights on [0, 1]


@dataclass(frozen=True)
class SolverStats:
    """What a solver reported.

    Attributes:
        status: The solver's own status string (IPOPT's ``return_status``, OSQP's ``status``).
        iterations: Number of iterations.
        solve_time: Wall time of the solve (problem construction excluded), in [s].
        success: Whether the solver reported success.
    """

    status: str
    iterations: int
    solve_time: float
    success: bool


@dataclass(frozen=True)
class FreePhaseViaPoint:
    """A joint-space position via-point whose phase the timing program chooses.

    Attributes:
        via_point: The via-point (``derivative`` 0); its phase is the initial guess.
        phase_bounds: Interval of admissible phases, within [0, 1].
        time: Time at which the movement must pass through it, in [s] from the start of the
            motion, or ``None`` to leave it free.
    """

    via_point: JointViaPoint
    phase_bounds: tuple[float, float] = (0.0, 1.0)
    time: float | None = None


@dataclass(frozen=True, eq=False)
class TimedTrajectory:
    """A motion with its timing, sampled in time.

    Attributes:
        t: Times, shape (n,), in [s] (t = 0 is when the program was asked to start; the motion
            runs from the onset ``profile.delta1`` to ``profile.t_end``).
        q: Joint positions, shape (n, n_q), in [rad].
        qd: Joint velocities, shape (n, n_q), in [rad/s].
        qdd: Joint accelerations, shape (n, n_q), in [rad/s^2].
        profile: The phase profile (``delta1`` is the onset, ``duration`` the duration).
        weights: Weights of the motion, shape (n_weights,), dimension-major.
        via_phases: Phases chosen for the free-phase via-points, shape (n_free,).
        stats: The solver's statistics.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    profile: BetaPhase
    weights: np.ndarray
    via_phases: np.ndarray
    stats: SolverStats

    def resampled(self, promp: ProMP, t: ArrayLike) -> TimedTrajectory:
        """The same motion at other times ``t``, shape (n,), in [s] (``promp`` gives the basis)."""
        t_arr = np.atleast_1d(np.asarray(t, dtype=float))
        q, qd, qdd = (
            promp.design_matrix(t=t_arr, derivative=k, timing=self.profile) @ self.weights
            for k in range(3)
        )
        return replace(self, t=t_arr, q=q, qd=qd, qdd=qdd)


def symbolic_features(centers: ArrayLike, width: float, phase: casadi.SX) -> casadi.SX:
    """Normalised Gaussian features (paper Eq. 2) at symbolic phases, as CasADi SX.

    Args:
        centers: Feature centres, shape (n_basis,), in units of phase.
        width: Standard deviation of each bell, in units of phase.
        phase: Phases, SX of shape (n, 1), in [0, 1].

    Returns:
        ``Phi``, SX of shape (n, n_basis).
    """
    c = np.asarray(centers, dtype=float)
    d = casadi.repmat(phase, 1, c.size) - casadi.repmat(casadi.DM(c).T, phase.shape[0], 1)
    b = casadi.exp(-(d**2) / (2.0 * width**2))
    return b / casadi.repmat(casadi.sum2(b), 1, c.size)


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


@dataclass(frozen=True)
class _Structure:
    """Everything that changes the shape of the program (the key of the solver cache)."""

    n_q: int
    n_basis: int
    width: float
    grid: int
    free_shape: bool
    n_via_times: int
    free_dims: tuple[tuple[int, ...], ...]
    free_timed: tuple[bool, ...]
    options: tuple[tuple[str, Any], ...]


class _Vector:
    """Named symbolic blocks of one SX vector; numbers packed in the same column-major order."""

    def __init__(self) -> None:
        self.blocks: dict[str, tuple[int, int, int]] = {}
        self._parts: list[casadi.SX] = []
        self.size = 0

    def add(self, name: str, rows: int, cols: int = 1) -> casadi.SX:
        sym = casadi.SX.sym(name, rows, cols)
        self.blocks[name] = (self.size, rows, cols)
        self._parts.append(casadi.vec(sym))
        self.size += rows * cols
        return sym

    def sym(self) -> casadi.SX:
        return casadi.vertcat(*self._parts)

    def pack(self, values: Mapping[str, ArrayLike], fill: float = 0.0) -> np.ndarray:
        out = np.full(self.size, fill)
        for name, value in values.items():
            if name not in self.blocks:  # a block of the other vector (a, b) or an unused one
                continue
            start, rows, cols = self.blocks[name]
            block = np.broadcast_to(
                np.asarray(value, dtype=float).reshape(-1, order="F"), rows * cols
            )
            out[start : start + rows * cols] = block
        return out

    def get(self, vector: np.ndarray, name: str) -> np.ndarray:
        start, rows, cols = self.blocks[name]
        return np.asarray(vector[start : start + rows * cols]).ravel()


def _density(a: Any, b: Any, s: Any) -> Any:
    """Unnormalised beta density ``s^(a-1) (1-s)^(b-1)`` (numbers or SX, s inside (0, 1))."""
    return casadi.exp((a - 1.0) * casadi.log(s) + (b - 1.0) * casadi.log(1.0 - s))


def _beta_cdf(a: casadi.SX, b: casadi.SX, u: casadi.SX) -> casadi.SX:
    """``I_{a,b}(u)`` for u of shape (k, 1) in (0, 1], by 16-point Gauss-Legendre quadrature."""
    nodes = casadi.mtimes(u, casadi.DM(_GL_X).T)  # (k, 16)
    total = casadi.dot(_density(a, b, casadi.DM(_GL_X)), casadi.DM(_GL_W))
    return u * casadi.mtimes(_density(a, b, nodes), casadi.DM(_GL_W)) / total


@functools.lru_cache(maxsize=32)
def _solver(st: _Structure) -> tuple[casadi.Function, _Vector, _Vector, int, int]:
    """The IPOPT solver of one structure, its variable and parameter layouts, n_g, n_limits."""
    x, p = _Vector(), _Vector()
    D, t0 = x.add("D", 1), x.add("t0", 1)
    a, b = (x.add(k, 1) for k in "ab") if st.free_shape else (p.add(k, 1) for k in "ab")
    u, phase_free = x.add("u", st.n_via_times), x.add("phase_free", len(st.free_dims))
    u_free = x.add("u_free", sum(st.free_timed))
    g, equalities, via_cost = _limit_constraints(st, x, p, D, a, b, phase_free)
    n_limits = int(casadi.vertcat(*g).shape[0])
    g.extend(equalities)
    g.append(t0 + D * u - p.add("t_via", st.n_via_times))
    if st.free_shape:
        g.append(_beta_cdf(a, b, u) - p.add("phase_via", st.n_via_times))
    timed = [i for i, flag in enumerate(st.free_timed) if flag]
    if timed:
        g.append(t0 + D * u_free - p.add("t_free", len(timed)))
        g.append(_beta_cdf(a, b, u_free) - phase_free[timed])
    theta = casadi.vertcat(D, a, b) if st.free_shape else D
    dt = theta - p.add("mu", theta.shape[0])
    prec = p.add("prec", theta.shape[0], theta.shape[0])
    cost = p.add("w_duration", 1) * D / p.add("d_ref", 1) + via_cost
    cost += p.add("w_timing", 1) * 0.5 * casadi.mtimes(dt.T, casadi.mtimes(prec, dt))
    opts: dict[str, Any] = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}
    opts.update({"ipopt.tol": 1e-9, "ipopt.max_iter": 300, "ipopt.mu_strategy": "adaptive"})
    opts.update(dict(st.options))
    nlp = {"x": x.sym(), "p": p.sym(), "f": cost, "g": casadi.vertcat(*g)}
    solver = casadi.nlpsol("refine_timing", "ipopt", nlp, opts)
    return solver, x, p, int(nlp["g"].shape[0]), n_limits


def _limit_constraints(
    st: _Structure,
    x: _Vector,
    p: _Vector,
    D: casadi.SX,
    a: casadi.SX,
    b: casadi.SX,
    phase_free: casadi.SX,
) -> tuple[list[casadi.SX], list[casadi.SX], casadi.SX]:
    """Velocities and accelerations over their limits on the grid, equalities, and a cost.

    The phases ``phase_j`` of the grid are fixed (those of a uniform ``s`` grid under the initial
    shape), so the features there are numbers. With a free shape their normalised times ``s_j``
    are variables tied to the phases by Simpson's rule on each interval (the equalities). All
    joints of a grid point share the time scaling: where the weights are fixed only the largest
    velocity ratio of a grid point is kept (and the largest acceleration ratio with a fixed
    shape), an exact reduction. The cost is that of the free-phase via-points.

    Returns:
        Ratios to keep within [-1, 1], expressions to keep at 0, and the cost.
    """
    n_q, grid, equalities = st.n_q, st.grid, []
    if st.free_shape:
        s = casadi.vertcat(_EDGE, x.add("s", grid - 2), 1.0 - _EDGE)
        total = casadi.dot(_density(a, b, casadi.DM(_GL_X)), casadi.DM(_GL_W))
        f, f_mid = _density(a, b, s) / total, _density(a, b, 0.5 * (s[1:] + s[:-1])) / total
        fp = f * ((a - 1.0) / s - (b - 1.0) / (1.0 - s))
        pieces = (s[1:] - s[:-1]) / 6.0 * (f[:-1] + 4.0 * f_mid + f[1:])
        equalities.append(pieces[: grid - 2] - p.add("dphase", grid - 2))
    else:
        f, fp = p.add("f", grid), p.add("fp", grid)
    via_cost = casadi.SX(0.0)
    if st.free_dims:
        Wt, via_cost = _conditioned_weights(st, p, phase_free)
        F1, F2 = p.add("F1", grid, st.n_basis), p.add("F2", grid, st.n_basis)
        inv_v, inv_a = p.add("inv_v", 1, n_q), p.add("inv_a", 1, n_q)
        V1, V2 = casadi.mtimes(F1, Wt), casadi.mtimes(F2, Wt)
        vel = casadi.vec(V1 * casadi.repmat(f, 1, n_q) * casadi.repmat(inv_v, grid, 1)) / D
        A1, A2 = V1 * casadi.repmat(inv_a, grid, 1), V2 * casadi.repmat(inv_a, grid, 1)
    else:
        vel = p.add("v_max", grid) * f / D
        A1, A2 = p.add("A1", grid, n_q), p.add("A2", grid, n_q)
    if st.free_shape or st.free_dims:
        acc = A2 * casadi.repmat(f**2, 1, n_q) + A1 * casadi.repmat(fp, 1, n_q)
        return [vel, casadi.vec(acc) / D**2], equalities, via_cost
    return [vel, p.add("a_max", grid) / D**2], equalities, via_cost


def _conditioned_weights(
    st: _Structure, p: _Vector, phase_free: casadi.SX
) -> tuple[casadi.SX, casadi.SX]:
    """Weights conditioned on the free-phase via-points (Eq. 12), (n_basis, n_q), and a cost.

    The cost is half the Mahalanobis distance of the via-points' values under the prior at their
    phases: it makes the program prefer phases where the prior already passes near them.
    """
    nb, n_w = st.n_basis, st.n_q * st.n_basis
    w = p.add("w", n_w)
    phi = symbolic_features(np.linspace(0.0, 1.0, nb), st.width, phase_free)
    rows = []
    for i, dims in enumerate(st.free_dims):
        for d in dims:
            row = casadi.SX.zeros(1, n_w)
            row[0, d * nb : (d + 1) * nb] = phi[i, :]
            rows.append(row)
    H = casadi.vertcat(*rows)
    HS = casadi.mtimes(H, p.add("cov_w", n_w, n_w))
    S = casadi.mtimes(HS, H.T) + p.add("cov_via", H.shape[0], H.shape[0])
    r = p.add("value_via", H.shape[0]) - casadi.mtimes(H, w)
    z = casadi.solve(S, r)
    return casadi.reshape(w + casadi.mtimes(HS.T, z), nb, st.n_q), 0.5 * casadi.dot(r, z)


def refine_timing(
    promp: ProMP,
    robot: RobotModel,
    *,
    weights: ArrayLike | None = None,
    via_times: Sequence[tuple[float, float]] = (),
    free_phase_via_points: Sequence[FreePhaseViaPoint] = (),
    grid: int = 100,
    shape: str = "fixed",
    shape_bounds: tuple[float, float] = (2.0, 8.0),
    max_onset: float = 0.0,
    duration_weight: float = 1.0,
    timing_weight: float = 1.0,
    solver_options: Mapping[str, Any] | None = None,
) -> TimedTrajectory:
    """The phase profile of a motion under joint velocity and acceleration limits (IPOPT).

    Minimises ``duration_weight * D / D_mean + timing_weight * 0.5 * |theta - mean|^2_{cov^-1}``
    (``theta = D``, or ``(D, a, b)`` with a free shape, against :func:`timing_prior`), plus half
    the Mahalanobis distance of the free-phase via-points, subject to ``|qd| <= velocity_limits``
    and ``|qdd| <= acceleration_limits`` at ``grid`` normalised times. ``timing_weight=0`` gives
    the fastest feasible motion. Between grid points a limit may be exceeded slightly: for a
    smooth ProMP and ``grid >= 50`` by well under 2% of the limit.

    Args:
        promp: A fitted joint-space ProMP, ``n_dims_ == robot.n_q``, in [rad].
        robot: Gives the limits ``velocity_limits`` [rad/s] and ``acceleration_limits``
            [rad/s^2], shape (n_q,).
        weights: Weights of the motion, shape (n_weights,); defaults to ``promp.mean_w_``.
        via_times: Pairs ``(phase, time)``: the phase must be reached at the time, in [s] from
            the start of the motion.
        free_phase_via_points: Via-points whose phase the program chooses (the motion's weights
            are then the ProMP's mean conditioned on them; not with ``weights``).
        grid: Number of normalised times of the constraints (>= 10).
        shape: "fixed" keeps the ProMP's profile shape ``shape_``; "free" optimises (a, b)
            within ``shape_bounds``.
        shape_bounds: Bounds of a and b with a free shape (>= 1; the phase acceleration at the
            ends is finite only for a, b = 1 or >= 2, hence the default lower bound 2).
        max_onset: Latest admissible onset of the motion, in [s] (0: it starts at t = 0).
        duration_weight: Weight of the duration term (>= 0).
        timing_weight: Weight of the deviation from the learned timing (>= 0).
        solver_options: Extra ``casadi.nlpsol`` options (hashable values), e.g.
            ``{"ipopt.max_iter": 50}``.

    Returns:
        The motion on the grid's times (see :class:`TimedTrajectory`).

    Raises:
        InvalidParameterError: Mismatched ProMP and robot, bad weights or settings, or a fixed
            learned shape with a or b below 1 or between 1 and 2 (infinite accelerations).
        InvalidViaPointError: A via time or free-phase via-point that does not fit.
        SolverError: IPOPT found no feasible timing (e.g. a via time that needs more speed than
            the limits allow); ``status`` is IPOPT's return status.
    """
    w, prior, free = _checked(promp, robot, weights, via_times, free_phase_via_points, shape)
    lo, hi = (float(v) for v in shape_bounds)
    if int(grid) != grid or grid < 10 or not 1.0 <= lo <= hi or max_onset < 0:
        raise InvalidParameterError(
            "expected an integer grid >= 10, 1 <= shape_bounds[0] <= shape_bounds[1] and "
            f"max_onset >= 0, got {grid!r}, {shape_bounds}, {max_onset}"
        )
    if min(duration_weight, timing_weight) < 0:
        raise InvalidParameterError(
            f"expected weights >= 0, got {duration_weight}, {timing_weight}"
        )
    fvps = list(free_phase_via_points)
    st = _Structure(
        robot.n_q,
        promp.basis.n_basis,
        promp.basis.width,
        int(grid),
        free,
        len(via_times),
        tuple(fp.via_point.dimensions(robot.n_q) for fp in fvps),
        tuple(fp.time is not None for fp in fvps),
        tuple(sorted((solver_options or {}).items())),
    )
    solver, xl, pl, n_g, n_limits = _solver(st)
    shape0 = tuple(float(np.clip(v, lo, hi)) for v in promp.shape_) if free else promp.shape_
    values, x0, lower, upper = _problem_data(
        promp, robot, w, prior, st, shape0, via_times, fvps, (duration_weight, timing_weight)
    )
    lower.update(a=lo, b=lo)
    upper.update(a=hi, b=hi, t0=max_onset)
    lbg, ubg = np.zeros(n_g), np.zeros(n_g)
    lbg[:n_limits], ubg[:n_limits] = -1.0, 1.0
    start = time.perf_counter()
    sol = solver(
        x0=xl.pack(x0),
        lbx=xl.pack(lower),
        ubx=xl.pack(upper),
        lbg=lbg,
        ubg=ubg,
        p=pl.pack(values),
    )
    elapsed = time.perf_counter() - start
    raw = solver.stats()
    stats = SolverStats(
        str(raw["return_status"]), int(raw["iter_count"]), elapsed, bool(raw["success"])
    )
    if not stats.success:
        raise SolverError(
            f"no feasible timing found: IPOPT returned {stats.status} after {stats.iterations} "
            "iterations (via times that need more speed than the limits allow?)",
            status=stats.status,
        )
    xs = np.asarray(sol["x"]).ravel()
    D, t0 = float(xl.get(xs, "D")[0]), float(xl.get(xs, "t0")[0])
    a, b = (float(xl.get(xs, k)[0]) for k in "ab") if free else shape0
    phases = np.clip(xl.get(xs, "phase_free"), 0.0, 1.0)
    profile = BetaPhase(a, b, t0, t0 + D - promp.t_ref_, promp.t_ref_)
    empty = np.zeros(0)
    w_out = _motion_weights(promp, w, fvps, phases)
    out = TimedTrajectory(empty, empty, empty, empty, profile, w_out, phases, stats)
    return out.resampled(promp, t0 + D * np.linspace(0.0, 1.0, st.grid))


def _problem_data(
    promp: ProMP,
    robot: RobotModel,
    w: np.ndarray,
    prior: tuple[np.ndarray, np.ndarray],
    st: _Structure,
    shape: tuple[float, ...],
    via_times: Sequence[tuple[float, float]],
    fvps: list[FreePhaseViaPoint],
    cost_weights: tuple[float, float],
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any], dict[str, Any]]:
    """Parameter values, initial guess and variable bounds (without a, b and max t0) by name."""
    a0, b0 = shape
    inv_v, inv_a = 1.0 / robot.velocity_limits, 1.0 / robot.acceleration_limits
    n_theta = 3 if st.free_shape else 1
    mean, cov = prior[0][:n_theta], prior[1][:n_theta, :n_theta]
    vp_phase = np.array([v[0] for v in via_times], dtype=float)
    timed = [fp for fp in fvps if fp.time is not None]
    values: dict[str, Any] = {
        "w": w,
        "inv_v": inv_v,
        "inv_a": inv_a,
        "a": a0,
        "b": b0,
        "phase_via": vp_phase,
        "t_via": [v[1] for v in via_times],
        "t_free": [fp.time for fp in timed],
        "mu": mean,
        "prec": np.linalg.inv(cov),
        "w_duration": cost_weights[0],
        "d_ref": mean[0],
        "w_timing": cost_weights[1],
    }
    w0 = _motion_weights(promp, w, fvps, np.array([fp.via_point.phase for fp in fvps]))
    values.update(_grid_terms(promp, w0, a0, b0, st.grid, inv_v, inv_a))
    if fvps:
        values["cov_w"] = promp.cov_w_
        values["value_via"] = np.concatenate([fp.via_point.value for fp in fvps])
        values["cov_via"] = _block_diag([np.asarray(fp.via_point.cov) for fp in fvps])
    # Start feasible for the limits: at the shortest duration they allow for the initial guess,
    # or at the duration minimising the cost without limits if it is longer.
    d_free = mean[0] - cost_weights[0] * cov[0, 0] / (cost_weights[1] * mean[0] + 1e-300)
    speed = (values["v_max"] * values["f"]).max()
    d0 = max(1.01 * max(speed, np.sqrt(values["a_max"].max()), 1e-6), d_free)
    u0 = np.clip(special.betaincinv(a0, b0, vp_phase), _EDGE, 1.0)
    uf0 = np.clip(special.betaincinv(a0, b0, [fp.via_point.phase for fp in timed]), _EDGE, 1.0)
    x0 = {"D": d0, "a": a0, "b": b0, "u": u0, "u_free": uf0}
    x0.update(phase_free=[fp.via_point.phase for fp in fvps], s=np.linspace(0, 1, st.grid)[1:-1])
    u_lo, u_hi = (_EDGE, 1.0) if st.free_shape else (u0, u0)
    lower = {"D": 0.01 * mean[0], "u": u_lo, "u_free": _EDGE, "s": _EDGE}
    upper = {"D": 100.0 * mean[0], "u": u_hi, "u_free": 1.0, "s": 1.0 - _EDGE}
    lower["phase_free"] = [fp.phase_bounds[0] for fp in fvps]
    upper["phase_free"] = [fp.phase_bounds[1] for fp in fvps]
    return values, x0, lower, upper


def _checked(
    promp: ProMP,
    robot: RobotModel,
    weights: ArrayLike | None,
    via_times: Sequence[tuple[float, float]],
    free_vps: Sequence[FreePhaseViaPoint],
    shape: str,
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray], bool]:
    """Validated weights, the timing prior (mean (3,), covariance (3, 3)) and the shape mode."""
    n_w = promp.n_weights
    if promp.n_dims_ != robot.n_q:
        raise InvalidParameterError(
            f"expected a joint-space ProMP with n_dims = robot.n_q = {robot.n_q}, "
            f"got n_dims = {promp.n_dims_}"
        )
    if shape not in ("fixed", "free"):
        raise InvalidParameterError(f"expected shape 'fixed' or 'free', got {shape!r}")
    w = promp.mean_w_ if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (n_w,) or not np.all(np.isfinite(w)):
        raise InvalidParameterError(f"expected finite weights of shape ({n_w},), got {w.shape}")
    if weights is not None and free_vps:
        raise InvalidParameterError("free-phase via-points condition the ProMP: give no weights")
    for phase, t in via_times:
        if not (0.0 < phase <= 1.0 and np.isfinite(t) and t > 0.0):
            raise InvalidViaPointError(
                f"expected via times (phase in (0, 1], time > 0 in [s]), got ({phase}, {t})"
            )
    for fp in free_vps:
        lo, hi = fp.phase_bounds
        vp = fp.via_point
        if vp.derivative != 0 or not 0.0 <= lo <= vp.phase <= hi <= 1.0:
            raise InvalidViaPointError(
                "expected a position via-point with its phase within phase_bounds in [0, 1], "
                f"got derivative {vp.derivative}, phase {vp.phase}, bounds {fp.phase_bounds}"
            )
        if fp.time is not None and not (np.isfinite(fp.time) and fp.time > 0.0):
            raise InvalidViaPointError(f"expected a via-point time > 0 in [s], got {fp.time}")
    if shape == "fixed" and any(v < 1.0 or 1.0 < v < 2.0 for v in promp.shape_):
        raise InvalidParameterError(
            f"the learned profile shape (a, b) = {promp.shape_} has an infinite phase velocity or "
            "acceleration at an end (a or b < 1, or between 1 and 2), so no duration meets finite "
            "limits; use shape='free'"
        )
    return w, timing_prior(promp), shape == "free"


def _grid_terms(
    promp: ProMP,
    w: np.ndarray,
    a: float,
    b: float,
    grid: int,
    inv_v: np.ndarray,
    inv_a: np.ndarray,
) -> dict[str, np.ndarray]:
    """Numbers of the grid for the initial shape (a, b) and weights w.

    Returns:
        ``F1``, ``F2``: feature derivatives at the grid's phases, (grid, n_basis); ``f``, ``fp``:
        beta density and its slope at the uniform s grid, (grid,); ``dphase``: phase steps
        (grid - 2,); ``A1``, ``A2``: ``dPsi w`` and ``d2Psi w`` over the acceleration limits,
        (grid, n_q); ``v_max`` and ``a_max``: the largest ``|qd| D`` and ``|qdd| D^2`` over the
        limits per grid point for this shape, (grid,).
    """
    unit = BetaPhase(a, b, 0.0, 0.0, 1.0)  # s is the time of this profile
    s = np.linspace(0.0, 1.0, grid)
    phase = unit.phase(s)
    _, F1, F2 = promp.basis.features_and_derivatives(phase, max_derivative=2)
    f, fp = unit.phase_velocity(s), unit.phase_acceleration(s)
    W = w.reshape(promp.n_dims_, -1).T
    V1, V2 = F1 @ W, F2 @ W
    acc = (V2 * (f**2)[:, None] + V1 * fp[:, None]) * inv_a
    return {
        "F1": F1,
        "F2": F2,
        "f": f,
        "fp": fp,
        "dphase": np.diff(phase)[: grid - 2],
        "A1": V1 * inv_a,
        "A2": V2 * inv_a,
        "v_max": np.abs(V1 * inv_v).max(axis=1),
        "a_max": np.abs(acc).max(axis=1),
    }


def _motion_weights(
    promp: ProMP, w: np.ndarray, free_vps: Sequence[FreePhaseViaPoint], phases: np.ndarray
) -> np.ndarray:
    """The weights of the motion: ``w``, or the mean conditioned on the free-phase via-points."""
    if not free_vps:
        return w
    placed = [
        replace(fp.via_point, phase=float(ph)) for fp, ph in zip(free_vps, phases, strict=True)
    ]
    return promp.condition(placed).mean_w_


def _block_diag(blocks: list[np.ndarray]) -> np.ndarray:
    size = sum(blk.shape[0] for blk in blocks)
    out, k = np.zeros((size, size)), 0
    for blk in blocks:
        out[k : k + blk.shape[0], k : k + blk.shape[0]] = blk
        k += blk.shape[0]
    return out
