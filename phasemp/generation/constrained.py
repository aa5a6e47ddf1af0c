"""Most likely weights and samples under linear constraints: QPs in OSQP (DESIGN.md point 11).

The constraints are linear in the weights: joint position limits on a phase grid,
``lower <= Psi(phase_j) w <= upper``; equalities ``A w = b`` and boxes ``lo <= G w <= hi`` (for
instance a Cartesian via-point linearised at the mean). In the whitened weights ``z`` with
``w = mean_w + L z``, ``L L^T = cov_w`` (Cholesky), the Mahalanobis distance is ``|z|^2``: the QP's
Hessian is the identity, perfectly conditioned whatever the spread of ``cov_w``. The most likely
weights solve ``min |z|^2``; a sample ``z_i`` is projected by ``min |z - z_i|^2`` (the Mahalanobis
projection). With equalities only, projecting prior samples gives exact samples of the
conditioned Gaussian (Matheron's rule); with inequalities the projected samples are feasible but
pile up on the boundary (they are not the truncated Gaussian).

Projections run by default in an exact dual active-set method (Goldfarb-Idnani with the identity
Hessian): measured here on the Panda, OSQP's ADMM needs 75-450 iterations per projection on
these nearly collinear grid rows (17-27 ms each to 1e-4), the active-set method 1-1.5 ms to
machine precision. ``method="osqp"`` keeps the reused, warm-started OSQP problem.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp
import qpsolvers
from numpy.typing import ArrayLike
from scipy import sparse
from scipy.linalg import lapack

from phasemp.errors import InvalidParameterError, SolverError
from phasemp.generation.timing import SolverStats
from phasemp.kinematics.robot import RobotModel
from phasemp.learning.promp import ProMP

__all__ = [
    "ConstrainedResult",
    "FeasibilityReport",
    "constrained_samples",
    "most_likely_weights",
    "weight_factor",
]

RNG = np.random.Generator | int | None
Limits = RobotModel | tuple[ArrayLike, ArrayLike] | None

_OSQP: dict[str, Any] = {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 50000}
_OSQP_PROJECTION: dict[str, Any] = {**_OSQP, "eps_abs": 1e-6, "eps_rel": 1e-6}
_TIGHTEN = 1e-6  # OSQP's inequality bounds are tightened by this much (units of the rows) so
_TIGHTEN_PROJECTION = 1e-5  # that its tolerance never leaves a solution outside the real bounds
_TOL = 1e-12  # violation the active-set projection accepts, in units of the rows


@dataclass(frozen=True)
class ConstrainedResult:
    """The most likely weights under the constraints.

    Attributes:
        weights: Weights, shape (n_weights,), dimension-major.
        mahalanobis: ``(w - mean_w)^T cov_w^-1 (w - mean_w)`` (0 when no constraint is active).
        max_violation: Largest violation of the constraints at the solution, in the rows' units
            ([rad] for joint limits); 0 when feasible.
        n_active: Number of inequality rows within 1e-5 (rows' units) of a bound.
        stats: The solver's statistics.
    """

    weights: np.ndarray
    mahalanobis: float
    max_violation: float
    n_active: int
    stats: SolverStats


@dataclass(frozen=True)
class FeasibilityReport:
    """How constrained sampling went.

    Attributes:
        n_samples: Number of samples returned.
        n_feasible: Samples that met every constraint as drawn (kept unchanged).
        n_projected: Samples projected onto the constraints.
        max_violation: Largest violation over the returned samples of the joint limits (moved
            in by the margin) on the check grid, in [rad], and of the equality and box rows; 0
            when all are feasible.
        check_grid: Number of phases of the check grid (finer than the constraint grid).
        solve_time: Wall time of all projections, in [s].
    """

    n_samples: int
    n_feasible: int
    n_projected: int
    max_violation: float
    check_grid: int
    solve_time: float


class _Rows:
    """Stacked constraint rows, ``lower <= W w <= upper``, equalities last (lower == upper).

    On the whitened weights the rows are ``C = W L`` and the bounds shift by ``W mean_w``.
    """

    def __init__(
        self,
        promp: ProMP,
        joint_limits: Limits,
        phase_grid: int | ArrayLike,
        equalities: tuple[ArrayLike, ArrayLike] | None,
        boxes: tuple[ArrayLike, ArrayLike, ArrayLike] | None,
        margin: float,
    ) -> None:
        self.mean, self.L = promp.mean_w_, weight_factor(promp.cov_w_)
        self.phases = _phases(phase_grid)
        self.limits = _limits(promp, joint_limits, margin)
        blocks: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.features = promp.basis.features(self.phases)  # (n_phase, n_basis)
        self.n_dims, self.n_limit_rows = promp.n_dims_, 0
        if self.limits is not None:
            n = self.phases.size
            rows = promp.design_matrix(self.phases).reshape(-1, promp.n_weights)
            self.n_limit_rows = rows.shape[0]
            blocks.append((rows, np.tile(self.limits[0], n), np.tile(self.limits[1], n)))
        if boxes is not None:
            blocks.append(_block("boxes", boxes, promp.n_weights))
        self.n_eq = 0
        if equalities is not None:
            blocks.append(_block("equalities", equalities, promp.n_weights))
            self.n_eq = blocks[-1][0].shape[0]
        if not blocks:
            raise InvalidParameterError("expected joint_limits, equalities or boxes, got none")
        self.W, self.lower, self.upper = (
            np.concatenate(parts) for parts in zip(*blocks, strict=True)
        )
        self.C = self.W @ self.L  # (m, n_weights), on z
        offset = self.W @ self.mean
        self.lo_z, self.hi_z = self.lower - offset, self.upper - offset

    @property
    def n_in(self) -> int:
        """Number of inequality rows."""
        return int(self.W.shape[0] - self.n_eq)

    def violation(self, w: np.ndarray) -> np.ndarray:
        """Largest violation of each weight vector, w (n, n_weights) -> (n,), in rows' units.

        The joint-limit rows are evaluated through the features (Psi is block diagonal).
        """
        out = np.zeros(len(w))
        if self.limits is not None:
            q = w.reshape(len(w), self.n_dims, -1) @ self.features.T  # (n, n_dims, n_phase)
            over = np.maximum(q.max(axis=2) - self.limits[1], self.limits[0] - q.min(axis=2))
            out = np.maximum(out, over.max(axis=1))
        k = self.n_limit_rows
        if self.W.shape[0] > k:
            values = w @ self.W[k:].T
            over = np.maximum(values - self.upper[k:], self.lower[k:] - values)
            out = np.maximum(out, over.max(axis=1))
        return out


def most_likely_weights(
    promp: ProMP,
    *,
    joint_limits: Limits = None,
    phase_grid: int | ArrayLike = 50,
    equalities: tuple[ArrayLike, ArrayLike] | None = None,
    boxes: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
    margin: float = 0.0,
    solver: str = "osqp",
) -> ConstrainedResult:
    """The most likely weights of a ProMP under linear constraints (a QP through qpsolvers).

    ``min (w - mean_w)^T cov_w^-1 (w - mean_w)`` subject to the joint limits on the phase grid,
    ``A w = b`` and ``lo <= G w <= hi``. With equalities only this is the conditioning of Eq. 12
    with a zero observation covariance; when no constraint is active it is ``mean_w``. For OSQP
    the inequality bounds are tightened by 1e-6 (rows' units, e.g. [rad]) so that its tolerance
    never leaves the solution outside the real ones.

    Args:
        promp: A fitted ProMP (joint space when ``joint_limits`` is given, in [rad]).
        joint_limits: A RobotModel (its position limits) or ``(lower, upper)``, each shape
            (n_dims,), in [rad]; ``None`` for none.
        phase_grid: Number of uniform phases (>= 2) or the phases, shape (n_phase,), in [0, 1].
        equalities: ``(A, b)``: A of shape (m, n_weights), b of shape (m,).
        boxes: ``(G, lo, hi)``: G of shape (k, n_weights), lo and hi of shape (k,).
        margin: Distance kept from the joint limits, in [rad] (>= 0).
        solver: A qpsolvers solver name ("osqp", "clarabel", "quadprog", ...).

    Returns:
        A :class:`ConstrainedResult`.

    Raises:
        InvalidParameterError: Malformed constraints or no constraint at all.
        SolverError: The QP is infeasible or the solver failed; ``status`` is its status.
    """
    rows = _Rows(promp, joint_limits, phase_grid, equalities, boxes, margin)
    n_z, n_in = rows.L.shape[1], rows.n_in
    tighten = _TIGHTEN if solver == "osqp" else 0.0
    hi, lo, C = rows.hi_z[:n_in] - tighten, rows.lo_z[:n_in] + tighten, rows.C[:n_in]
    up, down = np.isfinite(hi), np.isfinite(lo)
    G = sparse.csc_matrix(np.vstack([C[up], -C[down]])) if up.any() or down.any() else None
    h = np.concatenate([hi[up], -lo[down]]) if G is not None else None
    A = sparse.csc_matrix(rows.C[n_in:]) if rows.n_eq else None
    b = rows.lo_z[n_in:] if rows.n_eq else None
    problem = qpsolvers.Problem(sparse.eye(n_z, format="csc"), np.zeros(n_z), G, h, A, b)
    start = time.perf_counter()
    # Polishing a solution without active rows only prints a notice: skip it then.
    inactive = not rows.n_eq and rows.violation(rows.mean[None])[0] == 0.0
    options = {**_OSQP, "raise_error": False, "polishing": not inactive} if solver == "osqp" else {}
    with warnings.catch_warnings():  # a failure becomes a SolverError below
        warnings.filterwarnings("ignore", message="OSQP exited with status")
        sol = qpsolvers.solve_problem(problem, solver=solver, **options)
    elapsed = time.perf_counter() - start
    info = sol.extras.get("info")
    status = str(getattr(info, "status", "solved" if sol.found else "failed"))
    if not sol.found or sol.x is None:
        raise SolverError(f"no weights meet the constraints: {solver} returned {status!r}", status)
    z = np.asarray(sol.x, dtype=float)
    w = rows.mean + rows.L @ z
    values = rows.W[:n_in] @ w
    gap = np.minimum(np.abs(values - rows.upper[:n_in]), np.abs(values - rows.lower[:n_in]))
    stats = SolverStats(status, int(getattr(info, "iter", 0)), elapsed, True)
    violation = float(rows.violation(w[None])[0])
    return ConstrainedResult(w, float(z @ z), violation, int((gap < 1e-5).sum()), stats)


def constrained_samples(
    promp: ProMP,
    n_samples: int,
    *,
    joint_limits: Limits = None,
    phase_grid: int | ArrayLike = 50,
    equalities: tuple[ArrayLike, ArrayLike] | None = None,
    boxes: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
    margin: float = 0.0,
    method: str = "active-set",
    check_grid: int | None = None,
    rng: RNG = None,
) -> tuple[np.ndarray, FeasibilityReport]:
    """Weights drawn from the ProMP and projected onto linear constraints (Mahalanobis metric).

    Samples that already meet every constraint are kept; each other one is replaced by its
    projection ``argmin |z - z_i|^2`` in the whitened weights. The constraints hold on the phase
    grid; between its phases a joint may cross its limit by a little, which the report measures
    on a finer grid (``margin`` keeps clear of the limits).

    Args:
        promp: A fitted ProMP.
        n_samples: Number of samples (>= 1).
        joint_limits: As in :func:`most_likely_weights`.
        phase_grid: As in :func:`most_likely_weights`.
        equalities: As in :func:`most_likely_weights` (then every sample is projected).
        boxes: As in :func:`most_likely_weights`.
        margin: As in :func:`most_likely_weights`.
        method: "active-set" (exact dual active-set projection, to 1e-12 in rows' units) or
            "osqp" (one OSQP problem set up once, updated with each sample's linear term and
            warm-started at it; to 1e-6, inequality bounds tightened by 1e-5).
        check_grid: Number of uniform phases of the report's check; default 4x the grid.
        rng: Random generator or seed.

    Returns:
        The samples, shape (n_samples, n_weights), and a :class:`FeasibilityReport`.

    Raises:
        InvalidParameterError: Bad settings or constraints.
        SolverError: A projection failed (e.g. infeasible constraints), with the solver status.
    """
    if int(n_samples) != n_samples or n_samples < 1:
        raise InvalidParameterError(f"expected n_samples an integer >= 1, got {n_samples!r}")
    if method not in ("active-set", "osqp"):
        raise InvalidParameterError(f"expected method 'active-set' or 'osqp', got {method!r}")
    rows = _Rows(promp, joint_limits, phase_grid, equalities, boxes, margin)
    z = np.random.default_rng(rng).standard_normal((int(n_samples), rows.L.shape[1]))
    samples = rows.mean + z @ rows.L.T
    todo = np.flatnonzero(rows.violation(samples) > 0.0) if not rows.n_eq else np.arange(len(z))
    start = time.perf_counter()
    project = _osqp_projector(rows, z[todo[0]]) if method == "osqp" and todo.size else None
    for i in todo:
        zi = project(z[i]) if project is not None else _project(z[i], rows)
        samples[i] = rows.mean + rows.L @ zi
    elapsed = time.perf_counter() - start
    n_check = 4 * rows.phases.size if check_grid is None else int(check_grid)
    fine = _Rows(promp, rows.limits, n_check, equalities, boxes, 0.0) if rows.limits else rows
    worst = float(fine.violation(samples).max())
    n = len(samples)
    return samples, FeasibilityReport(n, n - todo.size, int(todo.size), worst, n_check, elapsed)


def _osqp_projector(rows: _Rows, z0: np.ndarray) -> Any:
    """``z_i -> argmin |z - z_i|^2`` over the rows, by one reused OSQP problem."""
    n_in = rows.n_in
    lo, hi = rows.lo_z.copy(), rows.hi_z.copy()
    lo[:n_in] += _TIGHTEN_PROJECTION
    hi[:n_in] -= _TIGHTEN_PROJECTION
    qp = osqp.OSQP()
    P = sparse.eye(z0.size, format="csc")
    qp.setup(P=P, q=-z0, A=sparse.csc_matrix(rows.C), l=lo, u=hi, verbose=False, **_OSQP_PROJECTION)

    def project(zi: np.ndarray) -> np.ndarray:
        qp.update(q=-zi)
        qp.warm_start(x=zi)
        res = qp.solve(raise_error=False)
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            status = str(res.info.status)
            raise SolverError(f"projection failed: OSQP returned {status!r}", status=status)
        return np.asarray(res.x)

    return project


def _project(z0: np.ndarray, rows: _Rows) -> np.ndarray:
    """``argmin |z - z0|^2`` s.t. ``lo_z <= C z <= hi_z`` (equality rows always active).

    The dual active-set method of Goldfarb and Idnani (1983) with the identity Hessian: from the
    unconstrained minimum, add the most violated row; step in the null space of the active rows
    until it is met, dropping an active row whose multiplier would turn negative on the way.

    Raises:
        SolverError: The rows cannot all be met (status "infeasible").
    """
    n_in, n_eq, n = rows.n_in, rows.n_eq, z0.size
    C, lo, hi = rows.C[:n_in], rows.lo_z[:n_in], rows.hi_z[:n_in]
    N = np.empty((n, n + n_eq + 1))  # active rows as columns, equalities first
    lam = np.zeros(N.shape[1])  # their multipliers
    z, k = z0.copy(), n_eq
    if n_eq:
        A = rows.C[n_in:]
        N[:, :n_eq] = A.T
        z -= A.T @ np.linalg.lstsq(A @ A.T, A @ z0 - rows.lo_z[n_in:], rcond=None)[0]
    for _ in range(50 * (n + rows.W.shape[0])):
        v = C @ z
        up, down = v - hi, lo - v
        iu, il = int(up.argmax()) if n_in else 0, int(down.argmax()) if n_in else 0
        if not n_in or max(up[iu], down[il]) <= _TOL:
            return z
        sp, g = (up[iu], C[iu]) if up[iu] >= down[il] else (down[il], -C[il])
        lam_p = 0.0
        while True:  # steps of one added row: partial (drop a row) until full (row active)
            Nk = N[:, :k]
            r = _solve_normal(Nk, g) if k else np.zeros(0)
            dz = Nk @ r - g
            curv = -float(g @ dz)  # g^T H g, H the projector onto the active rows' null space
            ri, li = r[n_eq:], lam[n_eq:k]
            pos = np.flatnonzero(ri > 1e-14)
            ratios = li[pos] / ri[pos]
            t1 = float(ratios.min()) if pos.size else np.inf
            t2 = sp / curv if curv > 1e-14 * float(g @ g) else np.inf
            if not (np.isfinite(t1) or np.isfinite(t2)):
                raise SolverError("the constraints cannot all be met", status="infeasible")
            t = min(t1, t2)
            z += t * dz
            sp -= t * curv
            lam[n_eq:k] -= t * ri
            lam_p += t
            if t == t2:
                N[:, k], lam[k], k = g, lam_p, k + 1
                break
            j = n_eq + int(pos[ratios.argmin()])
            N[:, j : k - 1], lam[j : k - 1] = N[:, j + 1 : k].copy(), lam[j + 1 : k].copy()
            k -= 1
    raise SolverError("the active-set projection did not converge", status="max_iter")


def _solve_normal(N: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``argmin |N r - g|``: Cholesky of ``N^T N``, least squares if it is singular."""
    _, r, info = lapack.dposv(N.T @ N, N.T @ g)
    return np.asarray(r).ravel() if info == 0 else np.linalg.lstsq(N, g, rcond=None)[0]


def weight_factor(cov_w: ArrayLike) -> np.ndarray:
    """A whitening factor L with ``L L^T = cov_w``, shape (n_weights, n_weights).

    The Cholesky factor (lower triangular), or the eigen-factor when ``cov_w`` is only positive
    semi-definite.
    """
    cov = np.asarray(cov_w, dtype=float)
    try:
        return np.linalg.cholesky(cov)
    except np.linalg.LinAlgError:
        vals, vecs = np.linalg.eigh(0.5 * (cov + cov.T))
        return vecs * np.sqrt(np.clip(vals, 0.0, None))


def _phases(phase_grid: int | ArrayLike) -> np.ndarray:
    if np.ndim(phase_grid) == 0:
        n = int(phase_grid)  # type: ignore[arg-type]
        if n != phase_grid or n < 2:
            raise InvalidParameterError(f"expected a phase_grid of >= 2 phases, got {phase_grid!r}")
        return np.linspace(0.0, 1.0, n)
    p = np.asarray(phase_grid, dtype=float)
    if p.ndim != 1 or p.size < 1 or not np.all((p >= 0.0) & (p <= 1.0)):
        raise InvalidParameterError(f"expected phases of shape (n_phase,) in [0, 1], got {p!r}")
    return p


def _limits(
    promp: ProMP, joint_limits: Limits, margin: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """Checked joint limits (lower, upper), each (n_dims,), in [rad], moved inwards by margin."""
    if not (np.isfinite(margin) and margin >= 0.0):
        raise InvalidParameterError(f"expected margin >= 0 in [rad], got {margin!r}")
    if joint_limits is None:
        return None
    if isinstance(joint_limits, RobotModel):
        lo, hi = joint_limits.lower_position_limits, joint_limits.upper_position_limits
    else:
        lo, hi = (np.asarray(v, dtype=float) for v in joint_limits)
    d = promp.n_dims_
    if lo.shape != (d,) or hi.shape != (d,) or np.any(hi - lo < 2.0 * margin):
        raise InvalidParameterError(
            f"expected joint limits of shape ({d},) with upper - lower >= 2 * margin, got "
            f"lower {lo.tolist()}, upper {hi.tolist()}, margin {margin}"
        )
    return lo + margin, hi - margin


def _block(
    name: str, block: tuple[ArrayLike, ...], n_w: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows (k, n_w) and their lower and upper bounds (k,) of equalities or boxes."""
    if name == "equalities":
        A, b = (np.asarray(v, dtype=float) for v in block)
        G, lo, hi = np.atleast_2d(A), np.atleast_1d(b), np.atleast_1d(b)
    else:
        G, lo, hi = (np.atleast_1d(np.asarray(v, dtype=float)) for v in block)
        G = np.atleast_2d(G)
    k = G.shape[0]
    if G.shape != (k, n_w) or lo.shape != (k,) or hi.shape != (k,) or np.any(lo > hi):
        raise InvalidParameterError(
            f"expected {name} rows of shape (k, {n_w}) and bounds of shape (k,) with "
            f"lower <= upper, got {G.shape}, {lo.shape}, {hi.shape}"
        )
    return G, lo, hi
