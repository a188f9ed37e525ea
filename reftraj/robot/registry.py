"""The robots shipped or found by name, the default limit times, and the geometry conversions."""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from reftraj.errors import RobotError

__all__ = ["DEFAULT_ACCEL_TIME", "DEFAULT_JERK_TIME", "available_robots"]


FloatArray = NDArray[np.float64]

#: Without a limits file, acceleration limit = velocity limit / DEFAULT_ACCEL_TIME [s]
#: (full speed reached in 0.2 s) ...
DEFAULT_ACCEL_TIME = 0.2
#: ... and jerk limit = acceleration limit / DEFAULT_JERK_TIME [s].
DEFAULT_JERK_TIME = 0.05


def _robots_dir() -> Path:
    here = Path(__file__).resolve().parent.parent  # the reftraj package
    for cand in (here / "_robots", here.parent / "robots"):
        if cand.is_dir():
            return cand
    raise RobotError("bundled robot folder not found (reftraj installation is broken)")


def _erd_share() -> Path:
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError as exc:  # pragma: no cover
        raise RobotError("example-robot-data is not installed") from exc
    return Path(str(dist.locate_file("cmeel.prefix/share")))


@dataclass(frozen=True)
class _Spec:
    """How to load a robot by name.

    ``urdf`` and ``srdf`` are relative to example-robot-data's ``share`` folder, or (``source``
    "bundled", or ``srdf`` starting with ``reftraj/``) to the bundled robots folder.
    """

    urdf: str
    srdf: str | None
    tcp_frame: str
    locked: tuple[tuple[str, float], ...] = ()
    source: str = "erd"  # "erd" (example-robot-data) or "bundled"
    continuous_limits: tuple[float, float] | None = None


_ERD = "example-robot-data/robots"
_UR = f"{_ERD}/ur_description"
_TWO_PI = 6.283185307179586
#: Baxter's joints of one arm; the other arm, the head and the grippers are locked.
_BAXTER_ARM = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")


def _baxter(side: str) -> _Spec:
    other = "right" if side == "left" else "left"
    locked = [(f"{other}_{j}", 0.0) for j in _BAXTER_ARM] + [("head_pan", 0.0)]
    locked += [(f"{s}_gripper_{f}_finger_joint", 0.0) for s in "lr" for f in "lr"]
    return _Spec(
        f"{_ERD}/baxter_description/urdf/baxter.urdf",
        f"{_ERD}/baxter_description/srdf/baxter_manipulation.srdf",
        f"{side}_gripper",
        locked=tuple(locked),
    )


_REGISTRY: dict[str, _Spec] = {
    "melfa_rv4frl": _Spec("melfa_rv4frl/robot.toml", None, "tcp", source="bundled"),
    "ur3": _Spec(f"{_UR}/urdf/ur3_robot.urdf", f"{_UR}/srdf/ur5.srdf", "tool0"),
    "ur3_limited": _Spec(
        f"{_UR}/urdf/ur3_joint_limited_robot.urdf", f"{_UR}/srdf/ur5.srdf", "tool0"
    ),
    "ur3_gripper": _Spec(f"{_UR}/urdf/ur3_gripper.urdf", f"{_UR}/srdf/ur3_gripper.srdf", "tool0"),
    "ur5": _Spec(f"{_UR}/urdf/ur5_robot.urdf", f"{_UR}/srdf/ur5.srdf", "tool0"),
    "ur5_limited": _Spec(
        f"{_UR}/urdf/ur5_joint_limited_robot.urdf",
        f"{_UR}/srdf/ur5_joint_limited_robot.srdf",
        "tool0",
    ),
    "ur5_gripper": _Spec(f"{_UR}/urdf/ur5_gripper.urdf", f"{_UR}/srdf/ur5_gripper.srdf", "tool0"),
    "ur10": _Spec(f"{_UR}/urdf/ur10_robot.urdf", f"{_UR}/srdf/ur5.srdf", "tool0"),
    "ur10_limited": _Spec(
        f"{_UR}/urdf/ur10_joint_limited_robot.urdf", f"{_UR}/srdf/ur5.srdf", "tool0"
    ),
    "panda": _Spec(
        f"{_ERD}/panda_description/urdf/panda.urdf",
        f"{_ERD}/panda_description/srdf/panda.srdf",
        "panda_hand_tcp",
        locked=(("panda_finger_joint1", 0.035), ("panda_finger_joint2", 0.035)),
    ),
    "kinova": _Spec(
        f"{_ERD}/kinova_description/robots/kinova.urdf",
        "reftraj/erd_srdf/kinova.srdf",
        "j2s6s200_end_effector",
        continuous_limits=(-_TWO_PI, _TWO_PI),  # the URDF's own lower/upper of those joints
    ),
    "xarm7": _Spec(
        f"{_ERD}/xarm_description/urdf/xarm7.urdf",
        f"{_ERD}/xarm_description/srdf/xarm7.srdf",
        "link_eef",
    ),
    "z1": _Spec(
        f"{_ERD}/z1_description/urdf/z1.urdf",
        "reftraj/erd_srdf/z1.srdf",
        "link06",
        locked=(("jointGripper", 0.0),),
    ),
    "so100": _Spec(
        f"{_ERD}/so_arm_description/urdf/so100.urdf",
        "reftraj/erd_srdf/so100.srdf",
        "gripper",
        locked=(("gripper", 0.0),),
    ),
    "so101": _Spec(
        f"{_ERD}/so_arm_description/urdf/so101.urdf",
        "reftraj/erd_srdf/so101.srdf",
        "gripper_frame_link",
        locked=(("gripper", 0.0),),
    ),
    "talos_arm": _Spec(
        f"{_ERD}/talos_data/robots/talos_left_arm.urdf",
        "reftraj/erd_srdf/talos_arm.srdf",
        "gripper_left_base_link",
        locked=(("gripper_left_joint", 0.0),),
    ),
    "baxter_left": _baxter("left"),
    "baxter_right": _baxter("right"),
}
_DESCRIPTION_KEYS = (
    "name",
    "urdf",
    "srdf",
    "limits",
    "tcp_frame",
    "cylinders_as_capsules",
    "limit_profiles",
)
_ALIASES = {"rv4frl": "melfa_rv4frl", "rv-4frl": "melfa_rv4frl", "melfa": "melfa_rv4frl"}


def available_robots() -> tuple[str, ...]:
    """Names accepted by :meth:`Robot.load` (aliases not included)."""
    return tuple(sorted(_REGISTRY))


def _capsulize(geom_model: pin.GeometryModel) -> None:
    """Replace every collision cylinder by a capsule of the same radius and segment length."""
    for obj in geom_model.geometryObjects:
        g = obj.geometry
        if isinstance(g, coal.Cylinder):
            obj.geometry = coal.Capsule(g.radius, 2.0 * g.halfLength)


def _convexify(geom_model: pin.GeometryModel) -> None:
    """Replace raw collision meshes by their convex hulls (faster queries; see docs)."""
    for obj in geom_model.geometryObjects:
        g = obj.geometry
        if isinstance(g, coal.BVHModelBase):
            g.buildConvexHull(True, "Qt")
            obj.geometry = g.convex
