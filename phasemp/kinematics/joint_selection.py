"""Which joints a RobotModel moves, and the Pinocchio model reduced to them.

The joints to move are named, or default to the kinematic chain from the root to the end-effector
frame; each must be a 1-DoF revolute or prismatic joint. Every other joint (grippers, other limbs,
a floating base) is locked at a configuration of the full model by
:func:`pinocchio.buildReducedModel`, which reduces the visual and collision geometry along with
the model. The checks here turn what Pinocchio would crash or fail on into our own errors.

Internal API of :mod:`phasemp.kinematics` (not re-exported): :class:`ReducedModel`,
:func:`reduce_model`, :func:`frame_ids`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from phasemp.errors import InvalidParameterError, UnknownNameError

__all__ = ["ReducedModel", "frame_ids", "reduce_model"]


class ReducedModel(NamedTuple):
    """A model reduced to the joints it moves, with its geometry and reference configuration.

    Attributes:
        model: The reduced Pinocchio model: its joints are exactly the moved ones.
        visual_model: Its visual geometry (``None`` when no visual geometry was given).
        collision_model: Its collision geometry (``None`` when none was given).
        q_reference: The moved joints' values in the locking configuration, shape (n_q,), in
            [rad] (or [m] if prismatic).
    """

    model: pin.Model
    visual_model: pin.GeometryModel | None
    collision_model: pin.GeometryModel | None
    q_reference: np.ndarray


def reduce_model(
    model: pin.Model,
    ee_frame: str,
    joints: Sequence[str] | None = None,
    q_lock: ArrayLike | None = None,
    visual_model: pin.GeometryModel | None = None,
    collision_model: pin.GeometryModel | None = None,
) -> ReducedModel:
    """Select the joints to move and lock every other one (arguments as in ``RobotModel``).

    Args:
        model: The full Pinocchio model (it is not modified).
        ee_frame: Name of the end-effector frame.
        joints: Names of the joints to move; ``None`` moves the chain from the root to
            ``ee_frame``.
        q_lock: Configuration of the full model, shape (model.nq,), in [rad] or [m], at which
            the other joints are locked; defaults to :func:`pinocchio.neutral`.
        visual_model: Optional visual geometry of ``model``, reduced along with it.
        collision_model: Optional collision geometry of ``model``, reduced along with it.

    Returns:
        The reduced model, its geometry and the moved joints' values in ``q_lock``.

    Raises:
        UnknownNameError: ``ee_frame`` or a joint name is not in the model (the message lists the
            valid names).
        InvalidParameterError: A moved joint is not a 1-DoF revolute or prismatic joint, a locked
            joint cannot be locked, or ``q_lock`` has the wrong shape or is not finite.
    """
    full_frames = frame_ids(model)
    if ee_frame not in full_frames:
        raise UnknownNameError(
            f"frame {ee_frame!r} not found; frames are: {', '.join(full_frames)}"
        )
    moved = _moved_joint_ids(model, full_frames[ee_frame], joints)
    q_full = pin.neutral(model) if q_lock is None else np.asarray(q_lock, dtype=float)
    if q_full.shape != (model.nq,) or not np.all(np.isfinite(q_full)):
        raise InvalidParameterError(
            f"expected q_lock of shape (model.nq,) = ({model.nq},) and finite, "
            f"got shape {q_full.shape}"
        )
    locked = [j for j in range(1, model.njoints) if j not in moved]
    _check_joint_frames(model, locked)
    geometries = [g for g in (visual_model, collision_model) if g is not None]
    try:
        if geometries:
            reduced_model, reduced = pin.buildReducedModel(model, geometries, locked, q_full)
        else:
            reduced_model, reduced = pin.buildReducedModel(model, locked, q_full), []
    except ValueError as error:  # e.g. frames out of order, or names used twice
        locked_names = [model.names[j] for j in locked]
        raise InvalidParameterError(
            f"pinocchio.buildReducedModel cannot lock {locked_names} in this model: {error}"
        ) from error
    reduced_iter = iter(reduced)
    visual = next(reduced_iter) if visual_model is not None else None
    collision = next(reduced_iter) if collision_model is not None else None
    q_reference = q_full[[model.idx_qs[j] for j in moved]]
    return ReducedModel(reduced_model, visual, collision, q_reference)


_SUPPORTED_JOINTS = frozenset(
    f"JointModel{kind}"
    for kind in ("RX", "RY", "RZ", "RevoluteUnaligned", "PX", "PY", "PZ", "PrismaticUnaligned")
)


def frame_ids(model: pin.Model) -> dict[str, int]:
    """Frame name -> index of its first occurrence (some URDFs repeat a name)."""
    ids: dict[str, int] = {}
    for index, frame in enumerate(model.frames):
        ids.setdefault(frame.name, index)
    return ids


def _moved_joint_ids(model: pin.Model, ee_frame_id: int, joints: Sequence[str] | None) -> list[int]:
    """Indices of the joints to move, in the model's order, each checked to be 1-DoF."""
    if joints is None:
        chain = [int(j) for j in model.supports[model.frames[ee_frame_id].parentJoint]][1:]
        if not chain:
            raise InvalidParameterError(
                f"frame {model.frames[ee_frame_id].name!r} is fixed to the world: no joint moves it"
            )
    else:
        valid = list(model.names)[1:]
        unknown = [j for j in joints if j not in valid]
        if unknown:
            raise UnknownNameError(
                f"joint {unknown[0]!r} not found; joints are: {', '.join(valid)}"
            )
        if len(set(joints)) != len(joints) or not joints:
            raise InvalidParameterError(
                f"expected distinct joint names, at least one, got {list(joints)}"
            )
        chain = sorted(model.getJointId(j) for j in joints)
    for j in chain:
        kind = model.joints[j].shortname()
        if kind not in _SUPPORTED_JOINTS or model.nqs[j] != 1 or model.nvs[j] != 1:
            raise InvalidParameterError(
                f"joint {model.names[j]!r} is a {kind} (nq={model.nqs[j]}, nv={model.nvs[j]}); "
                "only 1-DoF revolute and prismatic joints can be moved: pass joints= without it "
                "to lock it"
            )
    return chain


def _check_joint_frames(model: pin.Model, locked: Sequence[int]) -> None:
    """Check that each locked joint has a frame of its name, in joint order.

    :func:`pinocchio.buildReducedModel` walks the frames forward looking for each locked joint's
    frame in turn and reads past the end (a crash, not an exception) when one is missing.
    """
    names = [frame.name for frame in model.frames]
    position = 0
    for joint in locked:
        try:
            position = names.index(model.names[joint], position)
        except ValueError:
            raise InvalidParameterError(
                f"joint {model.names[joint]!r} cannot be locked: no frame of its name follows the "
                "frames of the joints before it; a model built by hand needs "
                "model.addJointFrame(joint_id, parent_frame) right after each addJoint"
            ) from None
