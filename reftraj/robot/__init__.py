"""Robot: a Pinocchio kinematic model, its collision geometry and its joint limits.

A :class:`Robot` is built from a URDF (plus an optional SRDF that disables self-collision
pairs, and an optional limits file for acceleration and jerk). Load the bundled MELFA RV-4FRL
or an arm of ``example-robot-data`` by name with :meth:`Robot.load`, or your own files with
:meth:`Robot.from_urdf`.

Only joints with one position coordinate per velocity (``nq == nv``: revolute with limits,
prismatic) are supported. Continuous joints are refused unless the caller gives them finite
limits (``continuous_limits=``), which turns them into limited revolute joints.

A robot can be derived without writing a URDF: :meth:`Robot.with_tool` mounts a :class:`Tool`
(a collision shape with its own tcp frame), :meth:`Robot.with_joint_limits` tightens joint
limits, :meth:`Robot.with_locked_joints` fixes joints at a position.
"""

from __future__ import annotations

from reftraj.robot.model import Robot
from reftraj.robot.registry import DEFAULT_ACCEL_TIME, DEFAULT_JERK_TIME, available_robots
from reftraj.robot.tool import TOOL_SHAPES, Tool

__all__ = [
    "DEFAULT_ACCEL_TIME",
    "DEFAULT_JERK_TIME",
    "TOOL_SHAPES",
    "Robot",
    "Tool",
    "available_robots",
]
