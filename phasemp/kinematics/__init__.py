"""Kinematics through Pinocchio: robots, limits, FK, IK, Cartesian goals, obstacles, clearance.

docs/design.md, "Task space", "Motions a robot executes" and "Scale".
"""

from phasemp.kinematics.advancement import WindowMax, certified_samples
from phasemp.kinematics.clearance import ClearanceReport, CollisionChecker
from phasemp.kinematics.collision import (
    LinkSpheres,
    joint_frames,
    joint_placements,
    link_spheres,
)
from phasemp.kinematics.inverse_kinematics import InverseKinematicsResult, inverse_kinematics
from phasemp.kinematics.limits import DERIVATIVE_NAMES, RobotLimits
from phasemp.kinematics.obstacles import Box, Capsule, Obstacle, Sphere, checked_obstacles
from phasemp.kinematics.robot import RobotModel
from phasemp.kinematics.robot_description import GEOMETRY
from phasemp.kinematics.robot_recipe import RobotRecipe
from phasemp.kinematics.symbolic import fk_function, fk_jacobian_function, points_function
from phasemp.kinematics.task_space import TaskSpaceReport, condition_on_cartesian

__all__ = [
    "DERIVATIVE_NAMES",
    "GEOMETRY",
    "Box",
    "Capsule",
    "ClearanceReport",
    "CollisionChecker",
    "InverseKinematicsResult",
    "LinkSpheres",
    "Obstacle",
    "RobotLimits",
    "RobotModel",
    "RobotRecipe",
    "Sphere",
    "TaskSpaceReport",
    "WindowMax",
    "certified_samples",
    "checked_obstacles",
    "condition_on_cartesian",
    "fk_function",
    "fk_jacobian_function",
    "inverse_kinematics",
    "joint_frames",
    "joint_placements",
    "link_spheres",
    "points_function",
]
