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

Without that curvature the tail converges linearly, so optimality and feasibility are stopped
apart, as SQP codes do (:func:`_restore`): once a step's tangential part lowers the objective
by less than 1e-7 of it, Newton's method on the active rows removes the violation left. On the
Panda hook task with a sphere: 13 steps instead of 20, the objective within 5e-8 of it; a trust
region starting at the warm start's whitened deviation saves one more.

Internal API of :mod:`phasemp.generation` (not re-exported).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import qpsolvers

from phasemp.generation.path_functions import PathFunctions
from phasemp.generation.path_line import Linearisation, PathLayout, WhitenedLine

__all__ = ["SqpResult", "sqp_path"]

_MAX_STEPS = 60
_PENALTY = 1e4  # weight of the worst violation per unit of the objective at the start
_MAX_WEIGHT = 1e14  # largest weight, per unit of the objective at the start
_STALL = 10  # steps over which a violation that does not fall means infeasible
_RADIUS = 10.0  # smallest initial trust region of the whitened weights
_MIN_RADIUS = 1e-2  # smallest trust region after an accepted step
_FEASIBLE = 1e-10  # largest constraint violation of a converged point (m, rad or m^2)
_STILL = 1e-9  # relative merit decrease below which a step is stationary for its weight
_OPTIMAL = 1e-7  # relative objective decrease below which a feasible point is optimal
_NEAR = 1e-6  # largest violation the restoration onto the active rows starts from
_NEWTON = 3  # Newton steps of the restoration


@dataclass(frozen=True)
class SqpResult:
    """The end of the sequential programming.

    Attributes:
        x: The program's variables ``[w, phases, q at the goals, q on the grid]``.
        converged: Whether the last point meets every row to 1e-10 and no step in the trust
            region lowers the objective by more than 1e-7 of it.
        steps: Number of QPs solved.
        status: ``"converged"``, ``"infeasible"`` (a point where no step reduces the largest
            violation: no feasible point near), ``"qp failed"``, ``"no descent"`` or
            ``"step limit"``.
    """

    x: np.ndarray
    converged: bool
    steps: int
    status: str


def sqp_path(
    functions: PathFunctions,
    layout: PathLayout,
    x0: np.ndarray,
    bounds: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    prior: tuple[np.ndarray, np.ndarray],
) -> SqpResult:
    """The path program solved by sequential QPs in a trust region from the warm start ``x0``.

    Args:
        functions: The program's constraints and Jacobian at its parameters.
        layout: The variables' layout
            (:func:`~phasemp.generation.path_line.path_layout`); the goals' phases are fixed.
        x0: Initial guess of the variables (its phases are kept).
        bounds: ``(lbx, ubx, lbg, ubg)`` of the program.
        prior: ``(mean_w, L)`` of the learned weights, ``L L^T = cov_w`` (invertible).

    Returns:
        The last point and whether it converged (callers fall back to IPOPT otherwise).
    """
    _, _, lbg, ubg = bounds
    mean, L = prior
    lo, hi = lbg[layout.keep], ubg[layout.keep]
    line = WhitenedLine(layout, x0[mean.size : mean.size + layout.n_goals], prior)
    z = np.linalg.solve(L, x0[: mean.size] - mean)
    lin = line.linearised(functions, z)
    scale = 1.0 + float(z @ z)
    # The trust region starts at the warm start's own whitened deviation (no smaller than 10):
    # the goals already asked that many standard deviations of the prior.
    weight, radius = _PENALTY * scale, max(_RADIUS, float(np.linalg.norm(z)))
    history: list[float] = []  # the largest violation after each accepted step
    for step in range(1, _MAX_STEPS + 1):
        if _stalled(history):
            return SqpResult(line.x(z), False, step, "infeasible")
        rows, A = _reachable(lin, (lo, hi), layout.hard, radius)
        g, near = lin.g[rows], (lo[rows], hi[rows], layout.hard[rows])
        solved = _qp(z, (A, g, near[2]), near[:2], radius, weight)
        if solved is None:
            return SqpResult(line.x(z), False, step, "qp failed")
        d, lam = solved
        violation, modelled = _violation(lin.g, lo, hi), _violation(g + A @ d, *near[:2])
        if modelled > max(violation, _FEASIBLE) and weight < _MAX_WEIGHT * scale:
            weight *= 10.0  # the step trades violation for likelihood: too weak a penalty
            continue
        held = np.abs(d).max() >= 0.5 * radius  # by the trust region, not by stationarity
        if violation <= _NEAR and not held:
            restored = _restore(functions, line, (z, d), (g, A, lam, rows), (near, (lo, hi)))
            if restored is not None:
                return SqpResult(line.x(restored), True, step, "converged")
        before = float(z @ z) + weight * violation
        predicted = before - float((z + d) @ (z + d)) - weight * modelled
        if predicted <= _STILL * max(1.0, before):
            if violation <= _FEASIBLE:
                return SqpResult(line.x(z), True, step, "converged")
            if held:
                radius *= 4.0
                continue
            if weight < _MAX_WEIGHT * scale:
                weight *= 10.0  # stationary for this weight: a larger one may reduce it
                continue
            return SqpResult(line.x(z), False, step, "infeasible")  # the violation is least here
        g_new = functions.constraints(line.x(z + d))[layout.keep]
        after = float((z + d) @ (z + d)) + weight * _violation(g_new, lo, hi)
        if after > before - 0.1 * predicted + 1e-14 * before:  # (round-off in the merit)
            radius = 0.25 * float(np.abs(d).max())  # the linearisation does not hold that far
            if radius < 1e-12:
                return SqpResult(line.x(z), False, step, "no descent")
            continue
        step_size = float(np.abs(d).max())
        grow = before - after > 0.75 * predicted and step_size > 0.5 * radius
        # (a trust region far smaller than the step it allows made the QP degenerate for DAQP:
        # more active bounds and equalities than variables)
        radius = 4.0 * radius if grow else max(2.0 * step_size, _MIN_RADIUS)
        z = z + d
        lin = line.linearised(functions, z)
        history.append(_violation(lin.g, lo, hi))
    return SqpResult(line.x(z), False, _MAX_STEPS, "step limit")


def _stalled(history: list[float]) -> bool:
    """Whether the violation, still above 1e-6, fell by less than 0.1% over the last 10 steps.

    A goal out of reach leaves a violation the steps no longer reduce: that is a point of
    least violation, reported as infeasible (IPOPT's restoration phase ends the same way).
    """
    if len(history) < _STALL:
        return False
    return history[-1] > 1e-6 and history[-1] > (1.0 - 1e-3) * history[-_STALL]


def _violation(g: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Largest violation of ``lo <= g <= hi`` (0 when met)."""
    return float(max(0.0, np.max(g - hi, initial=0.0), np.max(lo - g, initial=0.0)))


def _qp(
    z: np.ndarray,
    linearised: tuple[np.ndarray, np.ndarray, np.ndarray],
    bounds: tuple[np.ndarray, np.ndarray],
    radius: float,
    weight: float,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The step ``d`` of the whitened weights within the trust region ``|d|_inf <= radius``.

    It minimises ``2 z.d + d.d + weight * t`` on the linearisation ``lo - t <= g +
    A d <= hi + t`` of the rows (one slack ``t >= 0`` for all: the l-infinity merit's model, so
    the QP is feasible even where no step meets the linearisation, deep inside an obstacle or
    with a goal out of reach), the ``hard`` rows (linear equalities, met by the warm start)
    kept exactly.

    Args:
        z: The whitened weights, (n_w,).
        linearised: The rows' Jacobian over ``z`` (n_rows, n_w), values (n_rows,) and the mask
            of the linear equalities among them.
        bounds: The rows' bounds ``lo``, ``hi``, (n_rows,) each.
        radius: The trust region.
        weight: The price of the largest violation.

    Returns:
        The step and each row's multiplier (``2 z + A^T lambda = 0`` at a KKT point of the
        program), or ``None`` when the QP solver fails.
    """
    Ar, gr, exact = linearised
    lr, hr = bounds
    n = z.size
    H = 2.0 * np.eye(n + 1)  # the objective's Hessian; the curvature of the rows left out
    H[n, n] = 2.0 * weight  # scaled as the slack: its unconstrained minimiser is t = -1/4
    c = np.r_[2.0 * z, weight]
    upper, lower = ~exact & np.isfinite(hr), ~exact & np.isfinite(lr)  # an equality is both
    G = np.vstack([Ar[upper], -Ar[lower]])
    G = np.hstack([G, -np.ones((G.shape[0], 1))])
    h = np.r_[hr[upper] - gr[upper], gr[lower] - lr[lower]]
    E = np.hstack([Ar[exact], np.zeros((int(exact.sum()), 1))])
    lb = np.r_[np.full(n, -radius), 0.0]
    ub = np.r_[np.full(n, radius), np.inf]
    problem = qpsolvers.Problem(H, c, G, h, E, lr[exact] - gr[exact], lb, ub)
    # DAQP keeps rows to 1e-6 by default; the goals are met to 1e-10 here (1e-13 made it fail
    # on the hook task with a sphere, 1e-11 and 1e-10 did not).
    solution = qpsolvers.solve_problem(problem, solver="daqp", primal_tol=1e-11)
    if not solution.found or solution.x is None:
        return None
    lam = np.zeros(gr.size)
    k = int(upper.sum())
    if solution.z is not None:
        lam[upper] += solution.z[:k]
        lam[lower] -= solution.z[k:]
    if solution.y is not None:
        lam[exact] += solution.y
    return np.asarray(solution.x)[:n], lam


def _reachable(
    lin: Linearisation, bounds: tuple[np.ndarray, np.ndarray], hard: np.ndarray, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """The kept rows a step inside the trust region may bring to a bound, and their Jacobian.

    A row further from its bounds than ``radius`` times its ``|dg/dz|_1`` stays within them on
    the linearisation for every step with ``|d|_inf <= radius``: leaving it out changes neither
    the QP's solution nor its multipliers. The rows are chosen first by the bound of that norm
    (:class:`~phasemp.generation.path_line.Linearisation`), which needs no Jacobian row, then
    by the norm of the rows formed; the linear equalities always stay.

    Returns:
        The rows' indices among the kept rows, (n_rows,), and their Jacobian over ``z``,
        (n_rows, n_w).
    """
    lo, hi = bounds
    rows = np.flatnonzero(_within(lin.g, bounds, hard, lin.bound * radius))
    A = lin.rows(rows)
    near = _within(lin.g[rows], (lo[rows], hi[rows]), hard[rows], np.abs(A).sum(axis=1) * radius)
    return rows[near], A[near]


def _within(
    g: np.ndarray, bounds: tuple[np.ndarray, np.ndarray], hard: np.ndarray, reach: np.ndarray
) -> np.ndarray:
    """Which rows are equalities or within ``reach`` of a bound (a mask)."""
    lo, hi = bounds
    return np.asarray(hard | (g - lo <= reach) | (hi - g <= reach))


def _restore(
    functions: PathFunctions,
    line: WhitenedLine,
    step: tuple[np.ndarray, np.ndarray],
    linear: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
    bounds: tuple[tuple[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]],
) -> np.ndarray | None:
    """``z`` moved onto the QP's active rows by least-norm Newton steps, if it is optimal there.

    The QP's step ``d`` splits into a normal part ``n``, the least-norm step onto the
    linearised active rows (multipliers non-zero, linear equalities, violated rows), and a
    tangential part ``d - n`` along them. Once the tangential part lowers the objective by
    less than ``_OPTIMAL`` of it, the point is optimal to that tolerance, and what is left is
    the violation the rows' curvature left: Newton's method on the active rows alone (as
    equalities, the Jacobian at ``z`` kept) removes it, its error falling with the square of
    the violation, where the SQP's steps remove it at a linear rate. Accepted when every kept
    row is then met to ``_FEASIBLE``.

    Args:
        functions: The program's constraints.
        line: The variables as a map of ``z``.
        step: The whitened weights ``z`` and the QP's step ``d`` from them, (n_w,) each.
        linear: The QP's rows at ``z``: values (n_rows,), Jacobian over ``z`` (n_rows, n_w),
            multipliers (n_rows,) and their indices among the kept rows.
        bounds: The QP's rows' ``lo``, ``hi`` and mask of linear equalities; every kept row's
            ``lo`` and ``hi``.

    Returns:
        The restored whitened weights, or ``None`` (not optimal yet, or not restored).
    """
    z, d = step
    g, A, lam, rows = linear
    (lo, hi, hard), (lo_all, hi_all) = bounds
    target = np.where(lam > 0.0, hi, np.where(lam < 0.0, lo, np.clip(g, lo, hi)))
    active = hard | (lam != 0.0) | (g != target)
    At, moved, residual = A[active], z, target[active] - g[active]
    normal = z + np.linalg.lstsq(At, residual, rcond=None)[0]
    objective = float(normal @ normal)
    if objective - float((z + d) @ (z + d)) > _OPTIMAL * (1.0 + objective):
        return None  # the step still slides down along the active rows
    for _ in range(_NEWTON):
        moved = moved + np.linalg.lstsq(At, residual, rcond=None)[0]
        g_moved = functions.constraints(line.x(moved))[line.keep]
        if _violation(g_moved, lo_all, hi_all) <= _FEASIBLE:
            return moved
        residual = target[active] - g_moved[rows][active]
    return None
