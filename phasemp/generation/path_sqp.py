"""Sequential quadratic programming on the path program's own linearisation (qpsolvers, DAQP).

docs/design.md, "Motions a robot executes". With obstacles and self-collision pairs the path
program has thousands of clearance rows on its grid, of which a handful are active. An interior
point method (IPOPT) pays for every row at every iteration; a dual active-set QP solver pays
only for the rows that enter its working set. :func:`sqp_path` therefore solves the program of
:mod:`phasemp.generation.path_nlp` by sequential quadratic programs in whitened weights
``w = mean_w + L z`` (``L L^T = cov_w``): each step minimises the exact objective ``|z|^2`` on
the constraints linearised through the CasADi program's own Jacobian (the function IPOPT
evaluates), with the configurations on the grid and at the goals eliminated (they are
``Psi w``), inside a trust region, every row relaxed by one slack priced as the l-infinity
merit ``|z|^2 + weight * (largest violation)`` that accepts or refuses the step. A fixed point
of these steps is a KKT point of the program (the linearisation and the objective are exact
there); the curvature of the constraints is left out, which costs rate, not the solution
(the exact Lagrangian Hessian from CasADi halved the steps on the hook task but took longer
to evaluate than the steps it saved; damped BFGS refused more steps than it saved).

Internal API of :mod:`phasemp.generation` (not re-exported).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers

from phasemp.generation.path_functions import PathFunctions
from phasemp.learning.basis import GaussianBasis

__all__ = ["SqpResult", "path_layout", "sqp_path"]

_MAX_STEPS = 60
_PENALTY = 1e4  # weight of the worst violation per unit of the objective at the start
_MAX_WEIGHT = 1e14  # largest weight, per unit of the objective at the start
_STALL = 10  # steps over which a violation that does not fall means infeasible
_RADIUS = 10.0  # initial trust region of the whitened weights
_MIN_RADIUS = 1e-2  # smallest trust region after an accepted step
_FEASIBLE = 1e-10  # largest constraint violation of a converged point (m, rad or m^2)
_STILL = 1e-9  # largest relative merit decrease the model predicts at a converged point


@dataclass(frozen=True)
class SqpResult:
    """The end of the sequential programming.

    Attributes:
        x: The program's variables ``[w, phases, q at the goals, q on the grid]``.
        converged: Whether the last point meets every row to 1e-10 and no step in the trust
            region improves the merit by more than 1e-9 of it.
        steps: Number of QPs solved.
        status: ``"converged"``, ``"infeasible"`` (a point where no step reduces the largest
            violation: no feasible point near), ``"qp failed"``, ``"no descent"`` or
            ``"step limit"``.
    """

    x: np.ndarray
    converged: bool
    steps: int
    status: str


@dataclass(frozen=True)
class _Layout:
    """Where the variables sit in the program's ``x`` and how they follow from ``w``."""

    n_q: int
    n_basis: int
    width: float
    cartesian: np.ndarray  # indices of the goals with a configuration variable
    n_goals: int
    grid: int  # 0 without configurations on the grid
    keep: np.ndarray  # rows of g kept (not those tying configurations to the weights)
    hard: np.ndarray  # of the kept rows, the linear equalities (rest, start): never relaxed


def sqp_path(
    functions: PathFunctions,
    layout: _Layout,
    x0: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    prior: tuple[np.ndarray, np.ndarray],
) -> SqpResult:
    """The path program solved by sequential QPs in a trust region from the warm start ``x0``.

    Args:
        functions: The program's constraints and Jacobian at its parameters.
        layout: The variables' layout (:func:`path_layout`).
        x0: Initial guess of the variables.
        bounds: ``(lbx, ubx, lbg, ubg)`` of the program.
        prior: ``(mean_w, L)`` of the learned weights, ``L L^T = cov_w`` (invertible).

    Returns:
        The last point and whether it converged (callers fall back to IPOPT otherwise).
    """
    lbx, ubx, lbg, ubg = bounds
    mean, L = prior
    n_w, n_g = mean.size, layout.n_goals
    lo, hi = lbg[layout.keep], ubg[layout.keep]
    phase_lo, phase_hi = lbx[n_w : n_w + n_g], ubx[n_w : n_w + n_g]
    z = np.linalg.solve(L, x0[:n_w] - mean)
    phases = np.clip(x0[n_w : n_w + n_g], phase_lo, phase_hi)
    x, g, A = _linearised(functions, layout, mean + L @ z, phases, L)
    scale = 1.0 + float(z @ z)
    weight, radius = _PENALTY * scale, float(_RADIUS)
    # The objective's Hessian; the phases (fixed here, their steps bounded to 0) get the same
    # curvature (a near-zero one made the QP too ill-conditioned for DAQP).
    B = 2.0 * np.eye(n_w + n_g)
    history: list[float] = []  # the largest violation after each accepted step
    for step in range(1, _MAX_STEPS + 1):
        if _stalled(history):
            return SqpResult(x, False, step, "infeasible")
        box = (np.maximum(phase_lo - phases, -radius), np.minimum(phase_hi - phases, radius))
        solved = _qp(z, B, (A, g, layout.hard), (lo, hi), box, radius, weight)
        if solved is None:
            return SqpResult(x, False, step, "qp failed")
        d, _ = solved
        dz = d[:n_w]
        violation = _violation(g, lo, hi)
        modelled = _violation(g + A @ d, lo, hi)
        if modelled > max(violation, _FEASIBLE) and weight < _MAX_WEIGHT * scale:
            weight *= 10.0  # the step trades violation for likelihood: too weak a penalty
            continue
        before = float(z @ z) + weight * violation
        model = float(z @ z + 2.0 * z @ dz + 0.5 * d @ B @ d) + weight * modelled
        predicted = before - model
        if predicted <= _STILL * max(1.0, before):
            if violation <= _FEASIBLE:
                return SqpResult(x, True, step, "converged")
            if np.abs(d).max() >= 0.5 * radius:  # held by the trust region, not stationary
                radius *= 4.0
                continue
            if weight < _MAX_WEIGHT * scale:
                weight *= 10.0  # stationary for this weight: a larger one may reduce it
                continue
            return SqpResult(x, False, step, "infeasible")  # the violation is least here
        x_new = _variables(layout, mean + L @ (z + dz), phases + d[n_w:])
        g_new = functions.constraints(x_new)[layout.keep]
        after = float((z + dz) @ (z + dz)) + weight * _violation(g_new, lo, hi)
        if after > before - 0.1 * predicted + 1e-14 * before:  # (round-off in the merit)
            radius = 0.25 * float(np.abs(d).max())  # the linearisation does not hold that far
            if radius < 1e-12:
                return SqpResult(x, False, step, "no descent")
            continue
        step_size = float(np.abs(d).max())
        grow = before - after > 0.75 * predicted and step_size > 0.5 * radius
        # (a trust region far smaller than the step it allows made the QP degenerate for DAQP:
        # more active bounds and equalities than variables)
        radius = 4.0 * radius if grow else max(2.0 * step_size, _MIN_RADIUS)
        z, phases = z + dz, phases + d[n_w:]
        x, g, A = _linearised(functions, layout, mean + L @ z, phases, L)
        history.append(_violation(g, lo, hi))
    return SqpResult(x, False, _MAX_STEPS, "step limit")


def _stalled(history: list[float]) -> bool:
    """Whether the violation, still above 1e-6, fell by less than 0.1% over the last 10 steps.

    A goal out of reach leaves a violation the steps no longer reduce: that is a point of
    least violation, reported as infeasible (IPOPT's restoration phase ends the same way).
    """
    if len(history) < _STALL:
        return False
    return history[-1] > 1e-6 and history[-1] > (1.0 - 1e-3) * history[-_STALL]


def path_layout(
    n_q: int,
    n_basis: int,
    width: float,
    goals: tuple,
    grid: int,
    rows: tuple[np.ndarray, np.ndarray],
) -> _Layout:
    """The layout of a program (``goals`` as in its structure, ``grid`` 0 without clearance).

    ``rows`` holds the rows of ``g`` kept and, among them, the linear equalities (a mask).
    """
    cartesian = np.array([i for i, g in enumerate(goals) if g[0] == "cartesian"], dtype=int)
    return _Layout(n_q, n_basis, float(width), cartesian, len(goals), int(grid), *rows)


def _expand(layout: _Layout, features: np.ndarray) -> np.ndarray:
    """D vec(q) / dw of configurations ``features @ Wt``: (n * n_q, n_w) for features (n, nb)."""
    n, eye = features.shape[0], np.eye(layout.n_q)
    out = np.einsum("jb,de->jdeb", features, eye)
    return out.reshape(n * layout.n_q, layout.n_q * layout.n_basis)


def _variables(layout: _Layout, w: np.ndarray, phases: np.ndarray) -> np.ndarray:
    """The program's variables of weights and phases: the configurations are ``Psi w``."""
    basis = GaussianBasis(layout.n_basis, layout.width)
    Wt = w.reshape(layout.n_q, layout.n_basis).T
    parts = [w, phases]
    if layout.cartesian.size:
        parts.append((basis.features(phases[layout.cartesian]) @ Wt).ravel())
    if layout.grid:
        parts.append((basis.features(np.linspace(0.0, 1.0, layout.grid)) @ Wt).ravel())
    return np.concatenate(parts)


def _linearised(
    functions: PathFunctions, layout: _Layout, w: np.ndarray, phases: np.ndarray, L: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The variables, the kept constraints and their Jacobian over (z, phases) there."""
    x = _variables(layout, w, phases)
    g, J = functions.jacobian(x)
    return x, g[layout.keep], np.asarray(J @ _tangent(layout, x, L))[layout.keep]


def _tangent(layout: _Layout, x: np.ndarray, L: np.ndarray) -> np.ndarray:
    """Dx / d(z, phases) at ``x``: (n_x, n_w + n_goals), ``w = mean + L z``."""
    n_w, n_g = L.shape[0], layout.n_goals
    basis = GaussianBasis(layout.n_basis, layout.width)
    phases = x[n_w : n_w + n_g]
    Wt = x[:n_w].reshape(layout.n_q, layout.n_basis).T
    blocks = [np.hstack([L, np.zeros((n_w, n_g))]), np.hstack([np.zeros((n_g, n_w)), np.eye(n_g)])]
    if layout.cartesian.size:
        phi, dphi = basis.features_and_derivatives(phases[layout.cartesian], 1)
        by_phase = np.zeros((layout.cartesian.size * layout.n_q, n_g))
        for k, i in enumerate(layout.cartesian):
            by_phase[k * layout.n_q : (k + 1) * layout.n_q, i] = dphi[k] @ Wt
        blocks.append(np.hstack([_expand(layout, phi) @ L, by_phase]))
    if layout.grid:
        phi = basis.features(np.linspace(0.0, 1.0, layout.grid))
        blocks.append(
            np.hstack([_expand(layout, phi) @ L, np.zeros((phi.shape[0] * layout.n_q, n_g))])
        )
    return np.vstack(blocks)


def _violation(g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest violation of ``lo <= g <= hi`` (0 when met)."""
    return float(max(0.0, np.max(g - hi, initial=0.0), np.max(lo - g, initial=0.0)))


def _qp(
    z: np.ndarray,
    B: np.ndarray,
    linearised: tuple[np.ndarray, np.ndarray, np.ndarray],
    bounds: tuple[np.ndarray, np.ndarray],
    phase_box: tuple[np.ndarray, np.ndarray],
    radius: float,
    weight: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The step ``d = (dz, dphases)`` within the trust region ``|d|_inf <= radius``.

    It minimises ``2 z.dz + d^T B d / 2 + weight * t`` on the linearisation ``lo - t <= g +
    A d <= hi + t`` of the rows (one slack ``t >= 0`` for all: the l-infinity merit's model, so
    the QP is feasible even where no step meets the linearisation, deep inside an obstacle or
    with a goal out of reach), the ``hard`` rows (linear equalities, met by the warm start)
    kept exactly. Rows that no step within the trust region can bring to their bounds are
    left out.

    Returns:
        The step and each row's multiplier (``2 z + A^T lambda = 0`` at a KKT point of the
        program), or ``None`` when the QP solver fails.
    """
    A, g, hard = linearised
    lo, hi = bounds
    reach = np.abs(A).sum(axis=1) * radius
    rows = np.flatnonzero(hard | (g - lo <= reach) | (hi - g <= reach))
    Ar, gr, lr, hr, exact = A[rows], g[rows], lo[rows], hi[rows], hard[rows]
    n_w, n = z.size, A.shape[1]
    H = np.zeros((n + 1, n + 1))
    H[:n, :n] = B
    H[n, n] = 2.0 * weight  # scaled as the slack: its unconstrained minimiser is t = -1/4
    c = np.r_[2.0 * z, np.zeros(n - n_w), weight]
    upper, lower = ~exact & np.isfinite(hr), ~exact & np.isfinite(lr)  # an equality is both
    G = np.vstack([Ar[upper], -Ar[lower]])
    G = np.hstack([G, -np.ones((G.shape[0], 1))])
    h = np.r_[hr[upper] - gr[upper], gr[lower] - lr[lower]]
    E = np.hstack([Ar[exact], np.zeros((int(exact.sum()), 1))])
    lb = np.r_[np.full(n_w, -radius), phase_box[0], 0.0]
    ub = np.r_[np.full(n_w, radius), phase_box[1], np.inf]
    problem = qpsolvers.Problem(H, c, G, h, E, lr[exact] - gr[exact], lb, ub)
    # DAQP keeps rows to 1e-6 by default; the goals are met to 1e-10 here (1e-13 made it fail
    # on the hook task with a sphere, 1e-11 and 1e-10 did not).
    solution = qpsolvers.solve_problem(problem, solver="daqp", primal_tol=1e-11)
    if not solution.found or solution.x is None:
        return None
    lam_rows = np.zeros(rows.size)
    k = int(upper.sum())
    if solution.z is not None:
        lam_rows[upper] += solution.z[:k]
        lam_rows[lower] -= solution.z[k:]
    if solution.y is not None:
        lam_rows[exact] += solution.y
    lam = np.zeros(g.size)
    lam[rows] = lam_rows
    return np.asarray(solution.x)[:n], lam
