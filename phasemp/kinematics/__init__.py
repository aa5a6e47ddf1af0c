"""Kinematics through Pinocchio: robot models, forward kinematics, Jacobians, CasADi functions."""

from phasemp.kinematics.robot import DEFAULT_ACCELERATION_LIMIT, RobotModel
from phasemp.kinematics.symbolic import fk_function, fk_jacobian_function

__all__ = [
    "DEFAULT_ACCELERATION_LIMIT",
    "RobotModel",
    "fk_function",
    "fk_jacobian_function",
]
