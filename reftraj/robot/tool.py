"""A tool: a collision shape fixed to a frame of the robot, with its own tool centre point.

:meth:`Robot.with_tool <reftraj.robot.Robot.with_tool>` mounts one. Which self-collision pairs
of the tool are checked (``docs/robots.md``, "Tools"):

* never with the link it is mounted on, nor with any geometry rigidly attached to it (those on
  the same Pinocchio joint, e.g. the flange and the wrist's last link): the tool is bolted to
  them, so they touch by design;
* never with a link it touches in every one of ``samples`` random configurations (MoveIt's Setup
  Assistant's "always in collision" rule): such a link overlaps the tool by construction (a
  wide tool around the wrist's previous link), and checking it would make every configuration
  a collision; these pairs are recorded in ``robot.disabled_pairs``;
* with every other link of the robot (the base included) and with every obstacle of a scene.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import coal
import numpy as np
import pinocchio as pin

from reftraj.errors import ConfigError, RobotError
from reftraj.limits import as_real, as_vector, shown
from reftraj.scene.shapes import Pose

__all__ = ["TOOL_SHAPES", "Tool"]

#: The shapes a :class:`Tool` may have.
TOOL_SHAPES = ("cylinder", "capsule", "box")

#: The colour [r, g, b, a] the tool gets in viewers.
_TOOL_RGBA = np.array([0.85, 0.55, 0.1, 1.0])


@dataclass(frozen=True)
class Tool:
    """A collision shape fixed to a frame of the robot, along that frame's z axis.

    The shape spans ``0 <= z <= length`` in the parent frame (a ``box`` of ``size`` spans
    ``0 <= z <= size[2]``, centred on the z axis); the new tool centre point frame
    ``f"{name}_tcp"`` is placed at ``tcp_offset`` in the parent frame (default: the tip,
    ``(0, 0, length)``, same orientation as the parent frame).

    Args:
        name: the tool's name: its body frame and geometry (``f"{name}_0"``); not a frame the
            robot has.
        shape: ``"cylinder"``, ``"capsule"`` (a cylinder with hemispherical ends, the whole
            ``length`` long) or ``"box"``.
        length: extent along the parent frame's z axis [m], > 0 (a box with ``size`` uses
            ``size[2]``).
        radius: radius of a cylinder or capsule [m], > 0; a box without ``size`` is
            ``2 radius x 2 radius x length``.
        size: a box's (x, y, z) dimensions [m], each > 0; only for ``shape="box"``.
        parent_frame: the frame the tool is fixed to; None: the robot's tcp frame.
        tcp_offset: the tool centre point in the parent frame: a :class:`~reftraj.scene.Pose`
            or a translation (x, y, z) [m]; None: ``(0, 0, length)``.

    Raises:
        RobotError: naming the argument, for any value out of range.
    """

    name: str = "tool"
    shape: str = "cylinder"
    length: float = 0.1
    radius: float = 0.02
    size: tuple[float, float, float] | None = None
    parent_frame: str | None = None
    tcp_offset: Pose | Sequence[float] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise RobotError(
                f"tool name must be a non-empty string, got {shown(self.name)}",
                input="name",
                value=self.name,
            )
        if self.shape not in TOOL_SHAPES:
            raise RobotError(
                f"tool {self.name!r}: shape must be one of {list(TOOL_SHAPES)}, got "
                f"{shown(self.shape)}",
                input="shape",
                value=self.shape,
            )
        for attr in ("length", "radius"):
            val = as_real(getattr(self, attr), attr, positive=True, unit=" [m]", error=RobotError)
            object.__setattr__(self, attr, val)
        if self.size is not None:
            if self.shape != "box":
                raise RobotError(
                    f"tool {self.name!r}: size is for a box; a {self.shape} takes length and "
                    "radius",
                    input="size",
                    value=self.size,
                )
            size = _vector(self.size, 3, "size")
            if not np.all(size > 0):
                raise RobotError(
                    f"tool {self.name!r}: size must be 3 numbers > 0 [m], got {size.tolist()}",
                    input="size",
                    value=self.size,
                )
            object.__setattr__(self, "size", tuple(float(x) for x in size))
            object.__setattr__(self, "length", float(size[2]))
        if self.shape == "capsule" and self.length < 2.0 * self.radius:
            raise RobotError(
                f"tool {self.name!r}: a capsule's length ({self.length} m) must be at least "
                f"twice its radius ({self.radius} m)",
                input="length",
                value=self.length,
            )
        if self.parent_frame is not None and not (
            isinstance(self.parent_frame, str) and self.parent_frame.strip()
        ):
            raise RobotError(
                f"tool {self.name!r}: parent_frame must be a frame name or None, got "
                f"{shown(self.parent_frame)}",
                input="parent_frame",
                value=self.parent_frame,
            )
        offset = self.tcp_offset
        if offset is None:
            offset = Pose(np.array([0.0, 0.0, self.length]))
        elif not isinstance(offset, Pose):
            offset = Pose(_vector(offset, 3, "tcp_offset"))
        object.__setattr__(self, "tcp_offset", offset)

    @property
    def tcp_name(self) -> str:
        """Name of the tool centre point frame, ``f"{name}_tcp"``."""
        return f"{self.name}_tcp"

    def geometry(self) -> tuple[coal.CollisionGeometry, pin.SE3]:
        """The Coal shape and its placement in the parent frame (centred at z = length / 2)."""
        if self.shape == "cylinder":
            geom: coal.CollisionGeometry = coal.Cylinder(self.radius, self.length)
        elif self.shape == "capsule":
            geom = coal.Capsule(self.radius, self.length - 2.0 * self.radius)
        else:
            sx, sy, sz = self.size or (2.0 * self.radius, 2.0 * self.radius, self.length)
            geom = coal.Box(sx, sy, sz)
        return geom, pin.SE3(np.eye(3), np.array([0.0, 0.0, self.length / 2.0]))

    def to_dict(self) -> dict[str, Any]:
        """Plain-python representation (the tcp offset as position and rpy)."""
        assert isinstance(self.tcp_offset, Pose)
        return {
            "name": self.name,
            "shape": self.shape,
            "length": self.length,
            "radius": self.radius,
            "size": list(self.size) if self.size is not None else None,
            "parent_frame": self.parent_frame,
            "tcp_offset": {
                "position": self.tcp_offset.position.tolist(),
                "rpy": self.tcp_offset.rpy().tolist(),
            },
        }


def _vector(value: Any, n: int, name: str) -> np.ndarray:
    try:
        return as_vector(value, n, name)
    except ConfigError as exc:  # the tool's inputs raise RobotError
        raise RobotError(str(exc), input=name, value=value) from None


@dataclass(frozen=True)
class Mounted:
    """The model and collision geometry of a robot with a tool added (see :func:`mount`).

    Attributes:
        model: the model with the tool's frames.
        collision_model: the collision geometry with the tool and its pairs.
        disabled: the (tool, link) pairs not checked (touching in every configuration).
        visual: the tool's visual object, to add to the visual geometry.
    """

    model: pin.Model
    collision_model: pin.GeometryModel
    disabled: frozenset[tuple[str, str]]
    visual: pin.GeometryObject

    def visual_model(self, visual_model: pin.GeometryModel) -> pin.GeometryModel:
        """A copy of the robot's visual geometry with the tool added."""
        vm = visual_model.copy()
        vm.addGeometryObject(self.visual)
        return vm


def check_mounting(tool: Any, samples: Any) -> None:
    """Check the arguments of :meth:`Robot.with_tool <reftraj.robot.Robot.with_tool>`.

    Raises:
        RobotError: ``tool`` is not a :class:`Tool` or ``samples`` not an int >= 1.
    """
    if not isinstance(tool, Tool):
        raise RobotError(
            f"tool must be a Tool, got {type(tool).__name__}", input="tool", value=tool
        )
    if not (isinstance(samples, int) and not isinstance(samples, bool) and samples >= 1):
        raise RobotError(
            f"samples must be an int >= 1, got {samples!r}", input="samples", value=samples
        )


def mount(
    model: pin.Model,
    collision_model: pin.GeometryModel,
    tool: Tool,
    parent_frame: str,
    configurations: np.ndarray,
) -> Mounted:
    """Copies of the model and collision geometry with ``tool`` fixed to ``parent_frame``.

    Args:
        model: the robot's model (not changed).
        collision_model: its collision geometry (not changed).
        tool: the tool.
        parent_frame: the frame it is fixed to.
        configurations: random configurations, shape (N, nq), N >= 1: a link the tool touches
            in all of them is not checked against it (see the module docstring).

    Raises:
        RobotError: the frame is fixed to the base, or the tool's names are taken.
    """
    frame_names = [f.name for f in model.frames]
    if parent_frame not in frame_names:
        raise RobotError(
            f"tool {tool.name!r}: parent_frame {parent_frame!r} is not a frame of the robot; "
            f"frames are {frame_names}",
            input="parent_frame",
            value=parent_frame,
        )
    geom_names = [g.name for g in collision_model.geometryObjects]
    for taken, names, what in (
        (tool.name, frame_names, "frame"),
        (tool.tcp_name, frame_names, "frame"),
        (f"{tool.name}_0", geom_names, "geometry"),
    ):
        if taken in names:
            raise RobotError(
                f"tool name {tool.name!r}: the robot already has a {what} named {taken!r}; "
                "choose another name",
                input="name",
                value=tool.name,
            )
    fid = frame_names.index(parent_frame)
    frame = model.frames[fid]
    joint = int(frame.parentJoint)
    if joint == 0:
        raise RobotError(
            f"tool {tool.name!r}: parent_frame {parent_frame!r} is fixed to the robot's base, "
            "not carried by a joint; mount the tool on a frame of the arm (e.g. the tcp frame)",
            input="parent_frame",
            value=parent_frame,
        )
    assert isinstance(tool.tcp_offset, Pose)
    model = pin.Model(model)
    body = model.addFrame(pin.Frame(tool.name, joint, fid, frame.placement, pin.FrameType.BODY))
    tcp_placement = frame.placement * tool.tcp_offset.to_se3()
    model.addFrame(pin.Frame(tool.tcp_name, joint, body, tcp_placement, pin.FrameType.OP_FRAME))
    shape, offset = tool.geometry()
    placement = frame.placement * offset
    cm = collision_model.copy()
    obj = pin.GeometryObject(f"{tool.name}_0", joint, body, placement, shape)
    gid = cm.addGeometryObject(obj)
    vis = pin.GeometryObject(f"{tool.name}_0", joint, body, placement, shape.clone())
    vis.meshColor = _TOOL_RGBA.copy()
    others = [i for i in range(gid) if cm.geometryObjects[i].parentJoint != joint]
    always = _always_touching(model, cm, gid, others, configurations)
    disabled = set()
    for i in others:
        if i in always:
            link = str(model.frames[cm.geometryObjects[i].parentFrame].name)
            disabled.add((min(link, tool.name), max(link, tool.name)))
        else:
            cm.addCollisionPair(pin.CollisionPair(i, gid))
    return Mounted(model, cm, frozenset(disabled), vis)


def _always_touching(
    model: pin.Model,
    cm: pin.GeometryModel,
    gid: int,
    others: list[int],
    configurations: np.ndarray,
) -> set[int]:
    """The geometries of ``others`` that touch geometry ``gid`` in every configuration."""
    gm = cm.copy()
    gm.removeAllCollisionPairs()
    for i in others:
        gm.addCollisionPair(pin.CollisionPair(i, gid))
    data, gd = model.createData(), pin.GeometryData(gm)
    hits = np.ones(len(others), dtype=bool)
    for q in configurations:
        pin.computeCollisions(model, data, gm, gd, q, False)
        hits &= [r.isCollision() for r in gd.collisionResults]
        if not hits.any():
            break
    return {others[k] for k in np.flatnonzero(hits)}
