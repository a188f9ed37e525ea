"""The ``[robot]`` section of a task file: a registered robot or a URDF, then its changes.

:func:`read_robot` loads the robot (``name``, with an optional ``limits_profile``; or ``urdf``
with ``srdf``, ``limits``, ``package_dirs`` ...), then applies ``locked_joints``, ``tcp_frame``,
``[robot.joint_limits.<joint>]`` and ``[robot.tool]`` in that order; a refusal of the robot
package is a TaskError naming the file and the dotted key.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import fields
from functools import cache
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.errors import ReftrajError, TaskError
from reftraj.tasks.taskfile_reader import TaskFileReader

if TYPE_CHECKING:
    from reftraj.robot import Robot, Tool

__all__ = ["ROBOT_KEYS", "read_robot"]

_ROBOT_FILE_KEYS = ("urdf", "srdf", "limits", "package_dirs", "cylinders_as_capsules")
#: The keys of ``[robot]``.
ROBOT_KEYS = (
    "name",
    "limits_profile",
    *_ROBOT_FILE_KEYS,
    "continuous_limits",
    "tcp_frame",
    "tool",
    "joint_limits",
    "locked_joints",
)


@cache
def _registered_robot(name: str, limits_profile: str | None) -> Robot:
    """A registered robot, loaded once per process (a task never changes its robot)."""
    from reftraj.robot import Robot

    return Robot.load(name, limits_profile)


def read_robot(r: TaskFileReader, raw: Any) -> Robot:
    """The robot of a task file's ``[robot]`` table ``raw``, its changes applied."""
    from reftraj.robot import Robot

    t = r.table(raw, "robot", ROBOT_KEYS)
    locked = _locked(r, t)
    try:
        if "urdf" in t:
            if "limits_profile" in t:
                raise r.error(
                    "robot.limits_profile",
                    "applies to a registered robot (robot.name without robot.urdf)",
                )
            cl = t.get("continuous_limits")
            dirs = t.get("package_dirs")
            robot = Robot.from_urdf(
                r.path(t["urdf"], "robot.urdf"),
                srdf=r.path(t["srdf"], "robot.srdf") if "srdf" in t else None,
                limits=r.path(t["limits"], "robot.limits") if "limits" in t else None,
                package_dirs=None if dirs is None else list(r.paths(dirs, "robot.package_dirs")),
                tcp_frame=r.text(t["tcp_frame"], "robot.tcp_frame") if "tcp_frame" in t else None,
                name=r.text(t["name"], "robot.name") if "name" in t else None,
                locked_joints=locked or None,
                continuous_limits=None
                if cl is None
                else _pair(r.vector(cl, 2, "robot.continuous_limits", " [rad]")),
                cylinders_as_capsules=r.flag(
                    t.get("cylinders_as_capsules", False), "robot.cylinders_as_capsules"
                ),
            )
        else:
            if "name" not in t:
                raise r.error(
                    "robot", "give a registered robot name (robot.name) or a URDF (robot.urdf)"
                )
            for k in (*_ROBOT_FILE_KEYS, "continuous_limits"):
                if k in t:
                    raise r.error(f"robot.{k}", "applies to a URDF robot (robot.urdf)")
            profile = t.get("limits_profile")
            if profile is not None:
                r.text(profile, "robot.limits_profile")
            robot = _registered_robot(r.text(t["name"], "robot.name"), profile)
            if locked:
                robot = _robot_step(r, "robot.locked_joints", robot.with_locked_joints, locked)
            if "tcp_frame" in t:
                tcp = r.text(t["tcp_frame"], "robot.tcp_frame")
                robot = _robot_step(r, "robot.tcp_frame", robot.with_tcp_frame, tcp)
    except TaskError:
        raise
    except ReftrajError as exc:
        key = f"robot.{exc.input}" if exc.input in ROBOT_KEYS else "robot"
        raise r.error(key, str(exc), exc.value) from None
    if "joint_limits" in t:
        jl = r.table(t["joint_limits"], "robot.joint_limits")
        for joint, vals in jl.items():
            r.table(vals, f"robot.joint_limits.{joint}")
        robot = _robot_step(r, "robot.joint_limits", robot.with_joint_limits, jl)
    if "tool" in t:
        robot = _robot_step(r, "robot.tool", robot.with_tool, _tool(r, t["tool"]))
    return robot


def _pair(v: np.ndarray) -> tuple[float, float]:
    return float(v[0]), float(v[1])


def _locked(r: TaskFileReader, t: Mapping[str, Any]) -> dict[str, float]:
    if "locked_joints" not in t:
        return {}
    lj = r.table(t["locked_joints"], "robot.locked_joints")
    return {j: r.real(v, f"robot.locked_joints.{j}", unit=" [rad or m]") for j, v in lj.items()}


def _tool(r: TaskFileReader, raw: Any) -> Tool:
    from reftraj.robot import Tool

    t = r.table(raw, "robot.tool", [f.name for f in fields(Tool)])
    kw = dict(t)
    if "size" in kw:
        kw["size"] = tuple(r.vector(kw["size"], 3, "robot.tool.size", " [m]"))
    if "tcp_offset" in kw:
        kw["tcp_offset"] = tuple(r.vector(kw["tcp_offset"], 3, "robot.tool.tcp_offset", " [m]"))
    try:
        return Tool(**kw)
    except ReftrajError as exc:
        key = f"robot.tool.{exc.input}" if exc.input in t else "robot.tool"
        raise r.error(key, str(exc), exc.value) from None


def _robot_step(r: TaskFileReader, key: str, step: Callable[[Any], Robot], arg: Any) -> Robot:
    """``step(arg)``, a RobotError turned into a TaskError naming the file and ``key``."""
    try:
        return step(arg)
    except ReftrajError as exc:
        raise r.error(key, str(exc), exc.value) from None
