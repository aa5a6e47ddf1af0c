"""The alignment objective of :mod:`phasemp.learning.alignment`, vectorised over demonstrations.

Internal to :mod:`phasemp.learning`: for a state (every demonstration's profile,
:mod:`phasemp.learning.alignment_state`) the objective evaluates Eq. 7's distance and the fit
residual of each demonstration, and linearises both with analytic derivatives.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy import special

from phasemp.learning.alignment_state import AlignmentState
from phasemp.learning.basis import GaussianBasis
from phasemp.learning.regression import (
    PaddedDemonstrations,
    WeightFit,
    batch_features,
    fit_weights,
)
from phasemp.learning.window_fit import window_phase

__all__ = ["AlignmentObjective", "Evaluation", "Linearisation"]

# Demonstrations per block of the fit term's Jacobian: a block's arrays stay in cache (over
# 1000 reaching demonstrations at once, arrays of 11 MB made it 1.75 times slower per
# demonstration than over 100). Each demonstration's rows are computed as over the whole set.
_BLOCK = 128


@dataclass
class Evaluation:
    """What the objective knows of one state, per demonstration (rows can be mixed)."""

    fit_cost: np.ndarray  # (n_demos,) mean squared fit residual
    curves: np.ndarray  # (n_demos, n_grid, n_dims) demonstrations in the phase domain

    def mean(self) -> np.ndarray:
        """The mean in the phase domain (Eq. 6), shape (n_grid, n_dims)."""
        return self.curves.mean(axis=0)

    def cost(self, fit_weight: float, mean: np.ndarray | None = None) -> np.ndarray:
        """Per-demonstration cost, shape (n_demos,), against ``mean`` (default: own mean)."""
        ref = self.mean() if mean is None else mean
        dist = ((self.curves - ref) ** 2).sum(axis=(1, 2)) / self.curves.shape[1]
        return dist + fit_weight * self.fit_cost

    def select(self, rows: np.ndarray, other: Evaluation) -> Evaluation:
        """This evaluation with ``rows`` taken from ``other``."""
        return Evaluation(
            np.where(rows, other.fit_cost, self.fit_cost),
            np.where(rows[:, None, None], other.curves, self.curves),
        )


@dataclass
class Linearisation:
    """Residuals and Jacobians at one state, split into distance and fit terms."""

    evaluation: Evaluation
    r_dist: np.ndarray  # (n_demos, n_grid * n_dims), against the state's own mean
    J_dist: np.ndarray  # (n_demos, n_grid * n_dims, 2)
    r_fit: np.ndarray  # (n_demos, n_max * n_dims)
    J_fit: np.ndarray  # (n_demos, n_max * n_dims, 2)


class _Point:
    """What the objective computes at one state, each part at most once.

    The phases' derivatives, the features and their phase derivatives (one pass), the weight
    fit; the resampled demonstrations with their velocities and the phase-domain curves when
    first asked. Shared by every caller that asks for the state, so read-only.
    """

    def __init__(self, objective: AlignmentObjective, state: AlignmentState) -> None:
        batch = objective.batch
        phase, d_on, d_dur = window_phase(
            batch.t, state.a, state.b, state.onset, state.end - state.onset
        )
        # With the end held, moving the onset changes the duration too: d/d_on - d/d_dur.
        self.dp_on, self.dp_end = (d_on - d_dur) * batch.mask, d_dur * batch.mask
        Phi, self.dPhi = batch_features(objective.basis, phase, batch.mask, max_derivative=1)
        self.fit = fit_weights(batch, phase, objective.basis, objective.ridge, Phi)
        self.u = objective.grid_u(state)
        self.grid_times = state.onset[:, None] + (state.end - state.onset)[:, None] * self.u
        self._objective = objective
        for array in (self.dp_on, self.dp_end, self.dPhi, *vars(self.fit).values()):
            array.flags.writeable = False

    @cached_property
    def resampled(self) -> tuple[np.ndarray, np.ndarray]:
        """Demonstrations and velocities at the grid's times, each (n_demos, n_grid, n_dims)."""
        out = self._objective.batch.resample(self.grid_times)
        for array in out:
            array.flags.writeable = False
        return out

    @cached_property
    def curves(self) -> np.ndarray:
        """The demonstrations in the phase domain, shape (n_demos, n_grid, n_dims)."""
        objective = self._objective
        if objective.variant == "mp":
            curves = objective.Phi_grid @ self.fit.W
        else:
            curves = self.resampled[0]
        curves = objective.centred(curves)
        curves.flags.writeable = False
        return curves


class AlignmentObjective:
    """The alignment objective and its Jacobian, vectorised over demonstrations.

    The iteration asks for the same state more than once (a trial step's evaluation, then its
    linearisation once accepted; the start of every loop; the final report): the objective
    keeps what it computed at its last few states, keyed by the states' values (on one
    reaching class, 58 weight fits of 25 distinct states before).
    """

    _MEMORY = 3  # states remembered: the current one, a trial, and one more

    def __init__(
        self,
        batch: PaddedDemonstrations,
        basis: GaussianBasis,
        variant: str,
        fit_weight: float,
        ridge: float,
        n_grid: int,
        ignore_offsets: bool = False,
    ) -> None:
        self.batch, self.basis, self.variant = batch, basis, variant
        self.ignore_offsets = ignore_offsets
        self.fit_weight, self.ridge = fit_weight, ridge
        self.grid = np.linspace(0.0, 1.0, n_grid)
        self.Phi_grid = basis.features(self.grid)
        self._u_cache: dict[tuple[float, float], np.ndarray] = {}
        self._points: OrderedDict[bytes, _Point] = OrderedDict()

    def grid_u(self, state: AlignmentState) -> np.ndarray:
        """Normalised times of the phase grid, ``I^-1_{a,b}(grid)``, shape (n_demos, n_grid).

        Read-only (a broadcast view when every demonstration has one shape, as in a fit).
        """
        rows = []
        one_shape = bool(np.all(state.a == state.a[0]) and np.all(state.b == state.b[0]))
        shapes = (state.a[:1], state.b[:1]) if one_shape else (state.a, state.b)
        for a, b in zip(*shapes, strict=True):
            key = (float(a), float(b))
            if key not in self._u_cache:
                self._u_cache[key] = special.betaincinv(a, b, self.grid)
                self._u_cache[key].flags.writeable = False
            rows.append(self._u_cache[key])
        if one_shape:
            return np.broadcast_to(rows[0], (len(state.a), len(self.grid)))
        return np.array(rows)

    def _point(self, state: AlignmentState) -> _Point:
        """The computations at a state, remembered for the last few states."""
        key = b"".join(x.tobytes() for x in (state.a, state.b, state.onset, state.end))
        point = self._points.get(key)
        if point is None:
            point = self._points[key] = _Point(self, state)
            if len(self._points) > self._MEMORY:
                self._points.popitem(last=False)
        else:
            self._points.move_to_end(key)
        return point

    def fit(self, state: AlignmentState) -> WeightFit:
        """Ridge weight fit of every demonstration under the state's profiles."""
        return self._point(state).fit

    def centred(self, curves: np.ndarray) -> np.ndarray:
        """Curves (n_demos, n_grid, n_dims) less their mean over phase, if offsets are ignored."""
        if not self.ignore_offsets:
            return curves
        return curves - curves.mean(axis=1, keepdims=True)

    def evaluate(self, state: AlignmentState) -> Evaluation:
        """Fit residuals and phase-domain curves of a state."""
        point = self._point(state)
        return Evaluation(point.fit.cost, point.curves)

    def _fit_jacobian(
        self, point: _Point, rows: slice
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fit term's Jacobian of some demonstrations, and their weights' derivatives.

        Returns:
            J_fit of the rows, shape (k, n_max * n_dims, 2), and dW/d onset and dW/d end,
            each shape (k, n_basis, n_dims).
        """
        batch, wf = self.batch, point.fit
        W, A, Phi, residual = wf.W[rows], wf.A[rows], wf.Phi[rows], wf.residual[rows]
        counts, mask = batch.counts[rows], batch.mask[rows][..., None]
        inv_n = (1.0 / counts)[:, None, None]
        scale_fit = np.sqrt(self.fit_weight / counts)[:, None, None]
        PhiT = np.swapaxes(Phi, 1, 2)
        fit_cols, dW_cols = [], []
        for dp in (point.dp_on[rows], point.dp_end[rows]):
            dPhi_k = point.dPhi[rows] * dp[..., None]
            dPhiW = dPhi_k @ W
            # Derivative of the ridge solution W = A^-1 Phi^T y / n.
            rhs = (np.swapaxes(dPhi_k, 1, 2) @ residual - PhiT @ dPhiW) * inv_n
            dW = np.linalg.solve(A, rhs)
            dR = -(dPhiW + Phi @ dW) * mask
            fit_cols.append((dR * scale_fit).reshape(len(W), -1))
            dW_cols.append(dW)
        return np.stack(fit_cols, axis=2), dW_cols[0], dW_cols[1]

    def linearise(self, state: AlignmentState, distance: bool = True) -> Linearisation:
        """Residuals and analytic Jacobians with respect to (onset, end) of each demonstration.

        With ``distance=False`` only the fit term's are computed (the distance's are empty).
        """
        batch, point = self.batch, self._point(state)
        wf = point.fit
        n = wf.W.shape[0]
        scale_dist = 1.0 / np.sqrt(len(self.grid))
        J_fit = np.empty((n, wf.residual[0].size, 2))
        dW_cols = [np.empty_like(wf.W), np.empty_like(wf.W)]
        for start in range(0, n, _BLOCK):
            rows = slice(start, start + _BLOCK)
            J_fit[rows], dW_cols[0][rows], dW_cols[1][rows] = self._fit_jacobian(point, rows)
        scale_fit = np.sqrt(self.fit_weight / batch.counts)[:, None, None]
        r_fit = (wf.residual * scale_fit).reshape(n, -1)
        if not distance:
            empty = np.zeros((n, 0))
            return Linearisation(
                Evaluation(wf.cost, empty[..., None]), empty, empty[..., None], r_fit, J_fit
            )
        curves, u = point.curves, point.u
        if self.variant == "mp":
            dist_cols = [self.Phi_grid @ dW for dW in dW_cols]
        else:
            # Eq. 7's derivative: the demonstration's velocity at the warped times.
            vel = point.resampled[1]
            dist_cols = [vel * (1.0 - u)[..., None], vel * u[..., None]]
        dist_cols = [self.centred(col).reshape(n, -1) for col in dist_cols]
        evaluation = Evaluation(wf.cost, curves)
        return Linearisation(
            evaluation,
            ((curves - evaluation.mean()) * scale_dist).reshape(n, -1),
            np.stack(dist_cols, axis=2) * scale_dist,
            r_fit,
            J_fit,
        )
