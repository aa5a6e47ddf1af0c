"""The iteration of the alignment (paper Eq. 6-8): damped Gauss-Newton steps, all windows at once.

Internal to :mod:`phasemp.learning`. Two kinds of step alternate (docs/design.md, "Alignment"):

- relative steps move the demonstrations' windows against each other, keeping the set's mean
  onset and end, on the objective's distance and fit terms together, with the phase-domain mean
  eliminated (variable projection);
- common steps move every window by one shared (onset, end) shift, on the fit term alone (the
  distance hardly sees the set's common timing).

The normal matrix of a relative step is block-diagonal (2 x 2 per demonstration) minus a
low-rank coupling through the mean. It is never formed: the step is solved by conjugate
gradients preconditioned by its diagonal blocks and projected onto the mean-keeping steps, so a
step costs time linear in demonstrations and samples (a dense solve costs the cube of twice the
number of demonstrations: 1000 demonstrations took seconds per step).

Every trial step, accepted or not, of either kind takes one iteration from a shared
:class:`IterationBudget`, so ``max_iter`` caps the whole alignment.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from phasemp.learning.alignment_objective import AlignmentObjective, Linearisation
from phasemp.learning.alignment_state import AlignmentState, WindowBounds

__all__ = ["IterationBudget", "align_windows"]

# Rounds of relative then common steps: the common shift moves every window, and the
# relative alignment converges again after it (with one round the generating shifts of
# noiseless data came back 0.013 s off instead of within 0.01 s).
_ROUNDS = 2
_CG_TOL = 1e-8  # relative decrease of the preconditioned residual norm (squared) of a CG solve
_CG_MAX = 50  # most CG iterations per step


class IterationBudget:
    """A count of iterations shared by every loop of one alignment.

    Args:
        max_iter: The most iterations, >= 0.
        on_step: Called after every iteration (a progress bar's update).
    """

    def __init__(self, max_iter: int, on_step: Callable[[], object] | None = None) -> None:
        self.max_iter, self.used = int(max_iter), 0
        self.on_step = on_step

    def share(self, n_parts: int) -> IterationBudget:
        """A budget of ``left // n_parts`` iterations that counts into this one."""
        return IterationBudget(self.left // n_parts, self._child_step)

    def _child_step(self) -> None:
        self.used += 1
        if self.on_step is not None:
            self.on_step()

    @property
    def left(self) -> int:
        """Iterations not yet used."""
        return self.max_iter - self.used

    def steps(self, most: int | None = None) -> Iterator[int]:
        """Yields while iterations are left (and at most ``most`` times), counting each."""
        limit = self.left if most is None else min(most, self.left)
        for k in range(limit):
            self.used += 1
            if self.on_step is not None:
                self.on_step()
            yield k


def align_windows(
    objective: AlignmentObjective,
    bounds: WindowBounds,
    state: AlignmentState,
    budget: IterationBudget,
    tol: float,
) -> tuple[AlignmentState, list[float]]:
    """Relative steps until they stop improving the objective, then common steps.

    Args:
        objective: The alignment objective.
        bounds: Bounds of every window.
        state: The starting windows.
        budget: Iterations left; the loops stop when it is spent.
        tol: Relative decrease of the cost below which a step counts as no progress.

    Returns:
        The final windows and the cost after every step (the first entry at the start).
    """
    fw = objective.fit_weight
    history = [float(objective.evaluate(state).cost(fw).mean())]
    for _ in range(_ROUNDS):
        if budget.left <= 0:
            break
        state, relative = _relative_steps(objective, bounds, state, budget, tol)
        history.extend(relative)
        state, moved = _common_steps(objective, bounds, state, budget)
        history.append(float(objective.evaluate(state).cost(fw).mean()))
        if not moved or budget.left <= 0:
            break
    return state, history


def _relative_steps(
    objective: AlignmentObjective,
    bounds: WindowBounds,
    state: AlignmentState,
    budget: IterationBudget,
    tol: float,
) -> tuple[AlignmentState, list[float]]:
    """Levenberg-Marquardt on the windows relative to each other (the mean eliminated)."""
    fw = objective.fit_weight
    mu = 1e-3
    cost = float(objective.evaluate(state).cost(fw).mean())
    history: list[float] = []
    stalled, lin = 0, None
    for _ in budget.steps():
        if lin is None:
            lin = objective.linearise(state)
        trial = bounds.project(state, _coupled_step(lin, mu))
        trial_cost = float(objective.evaluate(trial).cost(fw).mean())
        gain = cost - trial_cost
        if trial_cost < cost:
            state, cost, lin = trial, trial_cost, None
            mu = max(mu * 0.3, 1e-9)
        else:
            mu = min(mu * 10.0, 1e9)
        history.append(cost)
        stalled = stalled + 1 if gain <= tol * max(cost, 1e-300) else 0
        if stalled >= 2 or mu >= 1e9:
            break
    return state, history


def _coupled_step(lin: Linearisation, mu: float) -> np.ndarray:
    """The damped Gauss-Newton step of every window, shape (n_demos, 2).

    Minimises ``g.x + x.H x / 2`` over steps whose onsets and ends sum to zero, where with
    ``r_i = c_i - mean_j c_j`` the normal matrix is ``H_ij = (delta_ij (Jd_i^T Jd_i + Jf_i^T
    Jf_i) - Jd_i^T Jd_j / n) / n`` (distance Jacobians Jd, fit Jacobians Jf), damped by ``mu``
    times its diagonal. Projected conjugate gradients, preconditioned by the diagonal blocks.
    """
    Jd, Jf = lin.J_dist, lin.J_fit
    n = Jd.shape[0]
    JdT, JfT = np.swapaxes(Jd, 1, 2), np.swapaxes(Jf, 1, 2)
    own_d = JdT @ Jd
    blocks = (own_d + JfT @ Jf) / n
    g = ((JdT @ lin.r_dist[..., None]) + (JfT @ lin.r_fit[..., None]))[..., 0] / n
    diag_h = np.diagonal(blocks - own_d / n**2, axis1=1, axis2=2)
    damp = mu * (diag_h + 1e-12 * (1.0 + diag_h.max()))
    P_inv = np.linalg.inv(blocks - own_d / n**2 + damp[..., None] * np.eye(2))
    S_inv = np.linalg.inv(P_inv.sum(axis=0))

    def apply_h(v: np.ndarray) -> np.ndarray:
        mean_response = np.einsum("nmk,nk->m", Jd, v)
        coupling = np.einsum("nmk,m->nk", Jd, mean_response) / n**2
        return (blocks @ v[..., None])[..., 0] + damp * v - coupling

    def precondition(r: np.ndarray) -> np.ndarray:
        lam = S_inv @ (P_inv @ r[..., None])[..., 0].sum(axis=0)
        return (P_inv @ (r - lam)[..., None])[..., 0]

    x = np.zeros_like(g)
    r = -g
    z = precondition(r)
    p, rz = z, float(np.vdot(r, z))
    rz0 = rz
    for _ in range(min(_CG_MAX, 2 * n)):
        if not rz > _CG_TOL * rz0:
            break
        hp = apply_h(p)
        curvature = float(np.vdot(p, hp))
        if not curvature > 0:
            break
        step = rz / curvature
        x, r = x + step * p, r - step * hp
        z = precondition(r)
        rz_new = float(np.vdot(r, z))
        p, rz = z + (rz_new / rz) * p, rz_new
    return x


def _common_steps(
    objective: AlignmentObjective,
    bounds: WindowBounds,
    state: AlignmentState,
    budget: IterationBudget,
    most: int = 8,
) -> tuple[AlignmentState, bool]:
    """Levenberg-Marquardt on one (onset, end) shift shared by all, minimising the fit residual.

    Returns the new state and whether it moved.
    """
    n = len(state.onset)
    mu, moved = 1e-3, False
    fit = float(objective.fit(state).cost.sum())
    lin = objective.linearise(state, distance=False)
    for _ in budget.steps(most):
        JfT = np.swapaxes(lin.J_fit, 1, 2)
        H = (JfT @ lin.J_fit).sum(axis=0)
        g = (JfT @ lin.r_fit[..., None])[..., 0].sum(axis=0)
        step = -np.linalg.solve(H + mu * np.diag(np.diag(H) + 1e-12 * (1.0 + H.max())), g)
        trial = bounds.project(state, np.broadcast_to(step, (n, 2)))
        trial_fit = float(objective.fit(trial).cost.sum())
        if trial_fit < fit:
            gain = fit - trial_fit
            state, fit, moved = trial, trial_fit, True
            mu = max(mu * 0.3, 1e-9)
            if gain <= 1e-3 * fit:
                break
            lin = objective.linearise(state, distance=False)
        else:
            mu *= 10.0
            if mu >= 1e9:
                break
    return state, moved
