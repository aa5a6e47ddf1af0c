"""Conditioning a joint-space ProMP on Cartesian via-points (DESIGN.md point 10).

At a via-point's phase ``q = Psi(phase) w``; the errors ``e_p = x* - x(q)`` [m] and
``e_R = log3(R* R(q)^T)`` [rad] (world frame) are linearised at the current mean with the
world-aligned frame Jacobian: ``de_p = -J_lin dq``, ``de_R = -Jlog3(R* R^T) J_ang dq``. Each
iteration conditions the *prior* (Eq. 12-13) on ``H w = H w_k + e(w_k)``, ``H = A(q_k) Psi``, all
via-points stacked (iterated extended Kalman update = Gauss-Newton on the MAP objective). Steps
that would move a joint by more than ``damping`` (near singularities) are damped
Levenberg-Marquardt style, and a final update that would still jump gets damping added to its
observation covariance: nothing blows up. The iterations run in the space of the via-point
configurations (``C = Psi cov_w Psi^T``); only the final update, through
:meth:`~phasemp.learning.promp.ProMP.condition_linear`, touches the weights.

A Kalman mean reaches its target only as the observation covariance goes to zero (residual about
``cov / prior variance of the pose * distance``): the default covariances, 1e-12 m^2 and
1e-10 rad^2, bring it within 1e-6 m and 1e-5 rad; soft goals need looser tolerances.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from scipy import linalg

from phasemp.errors import InvalidParameterError, InvalidViaPointError, UnreachableTargetError
from phasemp.kinematics.robot import RobotModel
from phasemp.learning.promp import ProMP

if TYPE_CHECKING:
    from phasemp.generation.via_points import CartesianViaPoint

__all__ = ["TaskSpaceReport", "condition_on_cartesian"]

_MAX_TRIALS = 24  # Levenberg-Marquardt retries per iteration (factor 10 each)
_NEAR = 1e3  # within this many tolerances, plain steps need not lower the objective
# Linearisation: errors (m,), Jacobian (m, N), position and orientation residuals (n_vp,) each.
_Linearisation = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
_State = tuple[np.ndarray, np.ndarray, _Linearisation]  # z (N,), q (N,), linearisation at q
_Plain = tuple[np.ndarray, np.ndarray, np.ndarray] | None  # (A, q, e) of a plain update
# Part of a via-point: its index, 0 position or 1 orientation, rows of e, axes, target.
_Part = tuple[int, int, slice, np.ndarray, np.ndarray]
_LWA = pin.LOCAL_WORLD_ALIGNED
_DATA: weakref.WeakKeyDictionary[RobotModel, pin.Data] = weakref.WeakKeyDictionary()
_REVOLUTE = frozenset(f"JointModel{k}" for k in ("RX", "RY", "RZ", "RevoluteUnaligned"))


@dataclass(frozen=True, eq=False)
class TaskSpaceReport:
    """How a Cartesian conditioning went.

    Attributes:
        iterations: Number of linearisations used by accepted updates.
        position_residual: Largest position error of the returned mean over the via-points, in
            [m] (norm over the constrained axes; 0 when no via-point constrains a position).
        orientation_residual: Largest orientation error, in [rad] (norm of the constrained
            components of ``log3(R* R^T)``).
        converged: Whether both residuals are within the tolerances.
        position_residuals: Per via-point position errors, shape (n_via_points,), in [m].
        orientation_residuals: Per via-point orientation errors, shape (n_via_points,), in [rad].
        damping: Damping added to the observation covariance of the final update, in [m^2] or
            [rad^2] (0 when the plain update was safe).
    """

    iterations: int
    position_residual: float
    orientation_residual: float
    converged: bool
    position_residuals: np.ndarray
    orientation_residuals: np.ndarray
    damping: float = 0.0


class _Problem:
    """The stacked via-points of one call, their linearisation and the prior in q-space."""

    def __init__(self, promp: ProMP, robot: RobotModel, vps: list[CartesianViaPoint]) -> None:
        self.model = robot.model
        self.data = _data_of(robot)
        self.n_q = n_q = robot.n_q
        self.fids = [robot.frame_id(vp.frame) for vp in vps]
        self.vps = vps
        phi = promp.basis.features(np.array([vp.phase for vp in vps]))  # (n_vp, n_basis)
        Psi = np.einsum("ij,vb->vijb", np.eye(n_q), phi)  # Psi(phase) of each via-point
        self.Psi = Psi.reshape(len(vps) * n_q, promp.n_weights)  # (N, n_weights)
        self.C = self.Psi @ promp.cov_w_ @ self.Psi.T  # (N, N), [rad^2]
        self.q0 = self.Psi @ promp.mean_w_  # (N,), [rad]
        covs = [vp.covariance() for vp in vps]
        self.R = linalg.block_diag(*covs) if len(covs) > 1 else covs[0]  # (m, m), [m^2], [rad^2]
        self.R_inv = np.linalg.inv(self.R)
        self.m = self.R.shape[0]
        self.parts: list[_Part] = []
        k = 0
        for i, vp in enumerate(vps):
            pairs = ((vp.position, vp.position_axes), (vp.rotation, vp.orientation_axes))
            for kind, (target, axes) in enumerate(pairs):
                if target is not None:
                    self.parts.append((i, kind, slice(k, k + len(axes)), np.array(axes), target))
                    k += len(axes)

    def linearise(self, q: np.ndarray) -> _Linearisation:
        """Errors e (m,), their Jacobian A with de = -A dq (m, N), residuals (n_vp,) x 2."""
        n_q, model, data = self.n_q, self.model, self.data
        e, A = np.empty(self.m), np.zeros((self.m, q.size))
        res = np.zeros((2, len(self.vps)))
        frames = []  # (J, pose) per via-point; the pose copied, data.oMf is overwritten
        for i, fid in enumerate(self.fids):
            J = pin.computeFrameJacobian(model, data, q[i * n_q : (i + 1) * n_q], fid, _LWA)
            frames.append((J, pin.SE3(data.oMf[fid])))
        for i, kind, rows, axes, target in self.parts:
            J, pose = frames[i]
            if kind == 0:  # position
                error, rate = target - pose.translation, J[:3]
            else:
                E = target @ pose.rotation.T
                error, rate = pin.log3(E), pin.Jlog3(E) @ J[3:]
            e[rows] = error[axes]
            A[rows, i * n_q : (i + 1) * n_q] = rate[axes]
            res[kind, i] = math.sqrt(e[rows] @ e[rows])
        return e, A, res[0], res[1]

    def merit(self, z: np.ndarray, e: np.ndarray) -> tuple[float, float]:
        """The MAP objective's terms ``|w - mean_w|^2_{cov_w^-1}`` and ``|e|^2_{R^-1}``.

        ``w - mean_w = cov_w Psi^T z``, so the first term is ``z^T C z``.
        """
        return float(z @ self.C @ z), float(e @ self.R_inv @ e)

    def step(
        self, z: np.ndarray, e: np.ndarray, A: np.ndarray, mu: float, extra: float = 0.0
    ) -> np.ndarray:
        """New z after one update: Levenberg-Marquardt factor mu, observation damping extra."""
        AC = A @ self.C
        S = AC @ A.T + (1.0 + mu) * self.R
        if extra:
            S += extra * np.eye(self.m)
        v = AC @ z / (1.0 + mu) + e
        return (mu / (1.0 + mu)) * z + A.T @ np.linalg.solve(S, v)

    def reach_violation(self) -> str | None:
        """Why a position target is out of reach of its frame (a quick bound), or None."""
        model, data = self.model, self.data
        for vp, fid in zip(self.vps, self.fids, strict=True):
            frame = model.frames[fid]
            chain = [int(j) for j in model.supports[frame.parentJoint]][1:]
            if vp.position is None or vp.position_axes != (0, 1, 2) or not chain:
                continue
            if any(model.joints[j].shortname() not in _REVOLUTE for j in chain):
                continue
            links = [np.linalg.norm(model.jointPlacements[j].translation) for j in chain[1:]]
            reach = float(np.sum(links) + np.linalg.norm(frame.placement.translation))
            distance = float(np.linalg.norm(vp.position - data.oMi[chain[0]].translation))
            if distance > reach * (1.0 + 1e-9) + 1e-9:
                return (
                    f"target {vp.position.tolist()} m of frame {frame.name!r} at phase "
                    f"{vp.phase} is {distance:.4g} m from joint {model.names[chain[0]]!r}; "
                    f"the frame reaches at most {reach:.4g} m"
                )
        return None


def condition_on_cartesian(
    promp: ProMP,
    robot: RobotModel,
    via_points: CartesianViaPoint | Sequence[CartesianViaPoint],
    *,
    max_iter: int = 20,
    tol_position: float = 1e-6,
    tol_orientation: float = 1e-5,
    on_unreachable: str = "report",
    damping: float = 0.5,
) -> tuple[ProMP, TaskSpaceReport]:
    """A joint-space ProMP conditioned on Cartesian via-points (iterated extended Kalman update).

    Args:
        promp: A fitted joint-space ProMP with ``n_dims_ == robot.n_q`` (joint angles in [rad]).
        robot: The robot whose forward kinematics map the ProMP's configurations to poses.
        via_points: One Cartesian via-point or several (any phases and frames), all applied in
            one update.
        max_iter: Largest number of linearisations (>= 1).
        tol_position: Tolerance on each via-point's position error, in [m].
        tol_orientation: Tolerance on each via-point's orientation error, in [rad].
        on_unreachable: "report" returns the best model with ``converged=False``; "raise" raises
            :class:`~phasemp.errors.UnreachableTargetError` instead.
        damping: Trust radius, the largest change of a joint of the mean configuration per
            update, in [rad] (> 0); larger steps (near singularities) are damped.

    Returns:
        The conditioned ProMP (this one is unchanged) and a :class:`TaskSpaceReport`.

    Raises:
        InvalidParameterError: A ProMP whose n_dims is not robot.n_q, or a bad setting.
        InvalidViaPointError: Something that is not a CartesianViaPoint, or none at all.
        UnknownNameError: A via-point's frame is not one of the robot's (the message lists them).
        UnreachableTargetError: With ``on_unreachable="raise"``, a target clearly out of reach or
            not met within tolerance after ``max_iter`` linearisations.
    """
    vps = _checked_inputs(promp, robot, via_points, max_iter, (tol_position, tol_orientation))
    if on_unreachable not in ("report", "raise"):
        raise InvalidParameterError(
            f"expected on_unreachable 'report' or 'raise', got {on_unreachable!r}"
        )
    if not (np.isfinite(damping) and damping > 0.0):
        raise InvalidParameterError(f"expected damping > 0 in [rad], got {damping!r}")
    prob = _Problem(promp, robot, vps)
    tol = (float(tol_position), float(tol_orientation))
    first = prob.linearise(prob.q0)
    if on_unreachable == "raise" and (why := prob.reach_violation()) is not None:
        raise UnreachableTargetError(why)
    state, plain, iterations = _iterate(prob, first, tol, int(max_iter), float(damping))
    res_p, res_r = state[2][2], state[2][3]
    extra = 0.0
    if plain is None:  # the current mean is no plain update of the prior: make one, bounded
        plain, extra, (res_p, res_r) = _bounded_update(prob, state, float(damping))
        iterations += 1
    A_l, q_l, e_l = plain
    out = promp.condition_linear(A_l @ prob.Psi, A_l @ q_l + e_l, prob.R + extra * np.eye(prob.m))
    report = TaskSpaceReport(
        iterations=iterations,
        position_residual=float(res_p.max()),
        orientation_residual=float(res_r.max()),
        converged=_within(res_p, res_r, tol, 1.0),
        position_residuals=res_p,
        orientation_residuals=res_r,
        damping=extra,
    )
    if on_unreachable == "raise" and not report.converged:
        raise UnreachableTargetError(
            f"Cartesian via-points not reached after {iterations} iterations: position residual "
            f"{report.position_residual:.3g} m (tolerance {tol_position:g} m), orientation "
            f"residual {report.orientation_residual:.3g} rad (tolerance {tol_orientation:g} rad)"
        )
    return out, report


def _within(res_p: np.ndarray, res_r: np.ndarray, tol: tuple[float, float], factor: float) -> bool:
    return bool(res_p.max() <= factor * tol[0] and res_r.max() <= factor * tol[1])


def _iterate(
    prob: _Problem, lin: _Linearisation, tol: tuple[float, float], max_iter: int, damping: float
) -> tuple[_State, _Plain, int]:
    """Damped Gauss-Newton iterations from the prior mean.

    A step is taken if it moves no joint by more than ``damping`` and lowers the MAP objective,
    or lowers its prior term with the violation below a cap (a two-measure filter: with tiny
    covariances the objective is a stiff penalty that rejects the steps along the redundancy
    towards the MAP, the Maratos effect); otherwise the Levenberg-Marquardt factor grows tenfold.

    Returns:
        The final (z, q, linearisation); the linearisation (A, q, e) the last step conditioned
        the prior on if that step was plain (undamped), else None; the number of steps.
    """
    z, q = np.zeros_like(prob.q0), prob.q0
    f, h = prob.merit(z, lin[0])
    h_cap = 1e-2 * h
    mu, iterations, plain = 0.0, 0, None
    mu_floor = 1e-3 * np.trace(lin[1] @ prob.C @ lin[1].T) / np.trace(prob.R) + 1e-12
    # Converged only once a plain (undamped) update lands within tolerance.
    while iterations < max_iter and not (plain is not None and _within(lin[2], lin[3], tol, 1)):
        e, A = lin[0], lin[1]
        for _ in range(_MAX_TRIALS):
            z_new = prob.step(z, e, A, mu)
            q_new = prob.q0 + prob.C @ z_new
            if np.all(np.isfinite(q_new)) and np.abs(q_new - q).max() <= damping:
                lin_new = prob.linearise(q_new)
                f_new, h_new = prob.merit(z_new, lin_new[0])
                capped = h_new <= h_cap or _within(lin_new[2], lin_new[3], tol, _NEAR)
                if f_new + h_new < f + h or (f_new < f and capped):
                    break
            mu = max(10.0 * mu, mu_floor)
        else:  # no acceptable step: a (local) optimum short of the target
            break
        plain = (A, q, e) if mu == 0.0 else None
        step_size = np.abs(q_new - q).max()
        z, q, lin, f, h = z_new, q_new, lin_new, f_new, h_new
        iterations += 1
        mu = mu / 10.0 if mu / 10.0 >= mu_floor else 0.0
        if step_size < 1e-13 and plain is not None:  # a fixed point of the plain update
            break
    return (z, q, lin), plain, iterations


def _bounded_update(
    prob: _Problem, state: _State, damping: float
) -> tuple[tuple[np.ndarray, np.ndarray, np.ndarray], float, tuple[np.ndarray, np.ndarray]]:
    """A plain update of the prior at the current mean, its step bounded by observation damping.

    Returns:
        The linearisation (A, q, e), the smallest damping (0 or ``scale * 10^k``, in [m^2] or
        [rad^2]) added to the observation covariance that keeps every joint within ``damping``
        [rad] of the current mean, and the residuals of the resulting mean, (n_vp,) each.
    """
    z, q, (e, A, _, _) = state
    scale = float(np.trace(A @ prob.C @ A.T)) / max(prob.m, 1) + 1e-12
    for extra in [0.0, *(scale * 10.0**k for k in range(-9, 8))]:
        q_out = prob.q0 + prob.C @ prob.step(z, e, A, 0.0, extra)
        if np.all(np.isfinite(q_out)) and np.abs(q_out - q).max() <= damping:
            break
    _, _, res_p, res_r = prob.linearise(q_out)
    return (A, q, e), extra, (res_p, res_r)


def _checked_inputs(
    promp: ProMP, robot: RobotModel, via_points: object, max_iter: int, tol: tuple[float, float]
) -> list[CartesianViaPoint]:
    from phasemp.generation.via_points import CartesianViaPoint

    _ = promp.n_weights  # raises NotFittedError for a model not fitted yet
    if promp.n_dims_ != robot.n_q:
        raise InvalidParameterError(
            f"expected a joint-space ProMP with n_dims = robot.n_q = {robot.n_q} "
            f"({robot.name}), got n_dims = {promp.n_dims_}"
        )
    if isinstance(via_points, CartesianViaPoint) or not isinstance(via_points, Sequence):
        items: list[object] = [via_points]
    else:
        items = list(via_points)
    if not items:
        raise InvalidViaPointError("expected at least one CartesianViaPoint, got none")
    vps = []
    for vp in items:
        if not isinstance(vp, CartesianViaPoint):
            raise InvalidViaPointError(f"expected CartesianViaPoint, got {type(vp).__name__}")
        vps.append(vp)
    if int(max_iter) != max_iter or max_iter < 1:
        raise InvalidParameterError(f"expected an integer max_iter >= 1, got {max_iter!r}")
    for name, value in zip(("tol_position", "tol_orientation"), tol, strict=True):
        if not (np.isfinite(value) and value > 0.0):
            raise InvalidParameterError(f"expected {name} > 0, got {value!r}")
    return vps


def _data_of(robot: RobotModel) -> pin.Data:
    """One Pinocchio Data per robot, reused by every call (like RobotModel, not thread-safe)."""
    data = _DATA.get(robot)
    if data is None:
        data = _DATA[robot] = robot.model.createData()
    return data
