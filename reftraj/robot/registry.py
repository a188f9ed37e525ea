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
    urdf: str
    srdf: str | None
    tcp_frame: str
    locked: tuple[tuple[str, float], ...] = ()
    source: str = "erd"  # "erd" (example-robot-data) or "bundled"
    limits: str | None = None  # a limits file in the robots folder
    continuous_limits: tuple[float, float] | None = None


_ERD = "example-robot-data/robots"
_REGISTRY: dict[str, _Spec] = {
    "melfa_rv4frl": _Spec("melfa_rv4frl/robot.toml", None, "tcp", source="bundled"),
    "ur3": _Spec(
        f"{_ERD}/ur_description/urdf/ur3_robot.urdf",
        f"{_ERD}/ur_description/srdf/ur5.srdf",
        "tool0",
    ),
    "ur5": _Spec(
        f"{_ERD}/ur_description/urdf/ur5_robot.urdf",
        f"{_ERD}/ur_description/srdf/ur5.srdf",
        "tool0",
    ),
    "ur10": _Spec(
        f"{_ERD}/ur_description/urdf/ur10_robot.urdf",
        f"{_ERD}/ur_description/srdf/ur5.srdf",
        "tool0",
    ),
    "panda": _Spec(
        f"{_ERD}/panda_description/urdf/panda.urdf",
        f"{_ERD}/panda_description/srdf/panda.srdf",
        "panda_hand_tcp",
        locked=(("panda_finger_joint1", 0.035), ("panda_finger_joint2", 0.035)),
    ),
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
