"""Concrete robots: the registry of named robots and the planar arms."""

from phasemp.robots.registry import (
    PLANAR_BASE_POSITION,
    build_planar_arm,
    load_robot,
    robot_names,
)

__all__ = ["PLANAR_BASE_POSITION", "build_planar_arm", "load_robot", "robot_names"]
