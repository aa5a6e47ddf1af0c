"""The exact Mahalanobis projection of a whitened sample onto linear constraints (active set).

Measured on the Panda, OSQP's ADMM needs 75-450 iterations per projection on the nearly
collinear joint-limit rows of a phase grid (17-27 ms each to 1e-4); this dual active-set method
takes 1-1.5 ms to machine precision. It serves
:func:`~phasemp.generation.constrained.constrained_samples` (``method="active-set"``).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from phasemp.errors import SolverError
from phasemp.generation.constraint_rows import ConstraintRows

__all__ = ["active_set_projection"]

_TOL = 1e-12  # violation the active-set projection accepts, in units of the rows


def active_set_projection(z0: np.ndarray, rows: ConstraintRows) -> np.ndarray:
    """``argmin |z - z0|^2`` s.t. ``lo_z <= C z <= hi_z`` (equality rows always active).

    The dual active-set method of Goldfarb and Idnani (1983) with the identity Hessian: from the
    unconstrained minimum, add the most violated row; step in the null space of the active rows
    until it is met, dropping an active row whose multiplier would turn negative on the way.

    Args:
        z0: Whitened sample, shape (n_weights,).
        rows: The constraints on the whitened weights.

    Returns:
        The projection, shape (n_weights,), within 1e-12 of every row (rows' units).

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
