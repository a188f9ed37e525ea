"""The :class:`Robot` class: a Pinocchio model, its geometry and limits; loading by name or file."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError, RobotError, UnknownNameError
from reftraj.limits import Limits, as_vector
from reftraj.robot import loading
from reftraj.robot.locking import apply_srdf, lock_geometry, lock_joints, lock_plan
from reftraj.robot.registry import _capsulize, _convexify
from reftraj.robot.tool import Tool, check_mounting, mount

__all__ = ["Robot"]


FloatArray = NDArray[np.float64]


def _read(visual: pin.GeometryModel | Callable[[], pin.GeometryModel]) -> pin.GeometryModel:
    """A visual geometry model, read by its loader if it is one (see ``Robot.visual_model``)."""
    return visual if isinstance(visual, pin.GeometryModel) else visual()


class Robot:
    """A robot arm: kinematic model, collision geometry and joint limits.

    Use :meth:`load` or :meth:`from_urdf` rather than the constructor.

    Attributes:
        name: robot name.
        model: the Pinocchio model (nq == nv joints only).
        collision_model: Pinocchio geometry model of the collision shapes, with the self-collision
            pairs that remain after the SRDF's ``disable_collisions`` are removed.
        visual_model: Pinocchio geometry model of the visual shapes (for viewers), read on
            first use (its meshes are often most of a URDF's loading time).
        limits: joint limits (positions from the URDF, velocities from the URDF, acceleration and
            jerk from the limits file or the documented defaults).
        tcp_frame: name of the tool centre point frame used by default for Cartesian queries.
        disabled_pairs: the link pairs whose collisions are not checked: the SRDF's, and those of
            each tool with the links it touches in every sampled configuration (see
            :meth:`with_tool`), as sorted name tuples.
        source: where the robot came from (``urdf``, ``srdf`` paths).
        locked: joints fixed at a position [rad or m]: name -> value.
        tools: the tools mounted by :meth:`with_tool`, in order.
        loaded_limits: the limits the robot was loaded with (URDF and limits file), which
            :meth:`with_joint_limits` may tighten but not widen.
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        visual_model: pin.GeometryModel | Callable[[], pin.GeometryModel],
        limits: Limits,
        tcp_frame: str,
        disabled_pairs: frozenset[tuple[str, str]] = frozenset(),
        source: Mapping[str, str] | None = None,
        *,
        locked: Mapping[str, float] | None = None,
        tools: tuple[Tool, ...] = (),
        loaded_limits: Limits | None = None,
    ) -> None:
        self.name = name
        self.model = model
        self.collision_model = collision_model
        self._visual = visual_model
        self.limits = limits
        if not model.existFrame(tcp_frame):
            raise RobotError(
                f"robot {name!r}: tcp frame {tcp_frame!r} not in the model; frames are "
                f"{[f.name for f in model.frames]}",
                input="tcp_frame",
                value=tcp_frame,
            )
        self.tcp_frame = tcp_frame
        self.disabled_pairs = disabled_pairs
        self.source = dict(source or {})
        self.locked = dict(locked or {})
        self.tools = tuple(tools)
        self.loaded_limits = loaded_limits if loaded_limits is not None else limits
        self._data = model.createData()
        self._frame_ids: dict[str, int] = {}

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, name: str, limits_profile: str | None = None) -> Robot:
        """Load a robot by name.

        ``melfa_rv4frl`` (bundled) or an arm of example-robot-data (:func:`available_robots`
        lists them; ``docs/robots.md`` has the table of their tcp frames, locked joints and
        limits).

        Where the acceleration and jerk limits come from (``docs/robots.md`` has the table):
        the MELFA's accelerations are Mitsubishi's published ones (its MoveIt configuration),
        its jerks chosen (acceleration / 0.05 s); the example-robot-data arms get the defaults
        acceleration = velocity / DEFAULT_ACCEL_TIME, jerk = acceleration / DEFAULT_JERK_TIME
        unless the table names another source.

        Args:
            name: robot name (case-insensitive; aliases ``rv4frl``, ``rv-4frl``, ``melfa``).
            limits_profile: a named limits profile of the robot's description instead of its
                default limits, e.g. ``"conservative"`` for the MELFA (full speed in 0.15 s);
                None: the default limits.

        Raises:
            UnknownNameError: for any other name, or a profile the robot does not have; the
                message lists the valid ones.
        """
        return loading.load(cls, name, limits_profile)

    @classmethod
    def from_description(cls, path: str | Path, limits_profile: str | None = None) -> Robot:
        """Load a robot from a ``robot.toml`` description file.

        The file names the URDF, SRDF and limits files (relative to itself) and options::

            name = "melfa_rv4frl"
            urdf = "rv4frl.urdf"
            srdf = "rv4frl.srdf"          # optional
            limits = "limits.toml"        # optional
            tcp_frame = "tcp"
            cylinders_as_capsules = true  # optional, default false
            [limit_profiles]              # optional: named alternative limits files
            conservative = "limits_conservative.toml"

        Args:
            path: the description file.
            limits_profile: a name of its ``[limit_profiles]`` table to use instead of
                ``limits``; None: ``limits``.

        Raises:
            UnknownNameError: ``limits_profile`` is not in the file's ``[limit_profiles]``.
        """
        return loading.from_description(cls, path, limits_profile)

    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        srdf: str | Path | None = None,
        limits: str | Path | Limits | None = None,
        *,
        package_dirs: list[str | Path] | None = None,
        tcp_frame: str | None = None,
        name: str | None = None,
        locked_joints: Mapping[str, float] | None = None,
        continuous_limits: tuple[float, float] | None = None,
        cylinders_as_capsules: bool = False,
        convex_meshes: bool = True,
    ) -> Robot:
        """Build a robot from the user's own files.

        Args:
            urdf: path of the URDF file.
            srdf: optional SRDF; its ``disable_collisions`` entries remove self-collision pairs.
            limits: a limits TOML file (see :meth:`Limits.read_overrides`) or a :class:`Limits`;
                joints it leaves out get acceleration = velocity / DEFAULT_ACCEL_TIME and jerk =
                acceleration / DEFAULT_JERK_TIME.
            package_dirs: folders in which ``package://`` mesh paths are resolved.
            tcp_frame: frame for Cartesian queries; default: the last frame of the model.
            name: robot name; default: the URDF's robot name.
            locked_joints: joints to fix at a position [rad or m] (e.g. gripper fingers).
            continuous_limits: (lower, upper) [rad] given to continuous joints, which are
                otherwise refused (their nq = 2 != nv = 1 representation is not supported).
            cylinders_as_capsules: treat collision cylinders as capsules (URDF has no capsule).
            convex_meshes: replace collision meshes by their convex hulls (much faster).

        Raises:
            RobotError: missing or malformed URDF/SRDF/limits file, unsupported joints.
        """
        urdf_path = Path(urdf)
        root, model, cm, vm = loading.read_urdf(
            urdf_path, package_dirs, continuous_limits, locked_joints
        )
        if cylinders_as_capsules:
            _capsulize(cm)
        if convex_meshes:
            _convexify(cm)
        cm.addAllCollisionPairs()
        disabled: frozenset[tuple[str, str]] = frozenset()
        if srdf is not None:
            links = [str(el.get("name")) for el in root.findall("link")]
            disabled = apply_srdf(Path(srdf), model, cm, links)
        lim = loading.make_limits(model, tuple(model.names[1:]), limits, urdf_path)
        return cls(
            name or str(root.get("name", urdf_path.stem)),
            model,
            cm,
            vm,
            lim,
            tcp_frame if tcp_frame is not None else model.frames[model.nframes - 1].name,
            disabled,
            source={"urdf": str(urdf_path), "srdf": str(srdf) if srdf else ""},
            locked={str(k): float(v) for k, v in (locked_joints or {}).items()},
        )

    # ------------------------------------------------------------------ queries
    @property
    def visual_model(self) -> pin.GeometryModel:
        """The visual geometry (for viewers), read on first use.

        Raises:
            RobotError: a visual mesh of the URDF cannot be loaded.
        """
        self._visual = _read(self._visual)
        return self._visual

    @property
    def nq(self) -> int:
        """Number of joint coordinates (== number of joints, == nv)."""
        return int(self.model.nq)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the movable joints, in configuration order."""
        return self.limits.names

    def check_q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        """Validate a configuration: shape (nq,), finite. Returns it as a float64 array.

        Raises:
            ConfigError: naming ``name``, on a wrong shape or a NaN/inf entry.
        """
        return as_vector(q, self.nq, name)

    def frame_id(self, frame: str) -> int:
        """Index of a frame of the model (cached); unknown names list the valid ones.

        When a joint and a link share the name, the link's (BODY) frame.
        """
        fid = self._frame_ids.get(frame)
        if fid is None:
            if not self.model.existFrame(frame):
                raise UnknownNameError("frame", frame, [f.name for f in self.model.frames])
            same = [i for i, f in enumerate(self.model.frames) if f.name == frame]
            body = [i for i in same if self.model.frames[i].type == pin.FrameType.BODY]
            fid = (body or same)[0]
            self._frame_ids[frame] = fid
        return fid

    def frame_pose(self, q: ArrayLike, frame: str | None = None) -> pin.SE3:
        """Pose of ``frame`` (default: the tcp frame) in the world for configuration ``q``.

        Args:
            q: joint positions [rad or m], shape (nq,).
            frame: frame name.

        Returns:
            A copy of the frame placement (rotation (3, 3), translation (3,) [m]).
        """
        qa = self.check_q(q)
        fid = self.frame_id(frame or self.tcp_frame)
        pin.forwardKinematics(self.model, self._data, qa)
        return pin.updateFramePlacement(self.model, self._data, fid).copy()

    def frame_position(self, q: ArrayLike, frame: str | None = None) -> FloatArray:
        """Position [m], shape (3,), of ``frame`` (default: tcp) for configuration ``q``."""
        return np.array(self.frame_pose(q, frame).translation)

    def frame_positions(self, qs: ArrayLike, frame: str | None = None) -> FloatArray:
        """Positions [m], shape (N, 3), of ``frame`` for configurations ``qs`` of shape (N, nq)."""
        arr = np.asarray(qs, dtype=np.float64)
        if arr.ndim != 2 or arr.shape[1] != self.nq:
            raise ConfigError(f"qs must have shape (N, {self.nq}), got {arr.shape}", input="qs")
        fid = self.frame_id(frame or self.tcp_frame)
        out = np.empty((arr.shape[0], 3))
        for i, q in enumerate(arr):
            pin.forwardKinematics(self.model, self._data, q)
            out[i] = pin.updateFramePlacement(self.model, self._data, fid).translation
        return out

    def random_configuration(self, rng: np.random.Generator) -> FloatArray:
        """A configuration drawn uniformly inside the position limits, shape (nq,).

        Args:
            rng: the random generator (the only source of randomness).
        """
        return rng.uniform(self.limits.lower, self.limits.upper)

    def random_configurations(self, rng: np.random.Generator, n: int) -> FloatArray:
        """``n`` configurations drawn uniformly inside the position limits, shape (n, nq)."""
        if n < 0:
            raise ConfigError(f"n must be >= 0, got {n}", input="n", value=n)
        return rng.uniform(self.limits.lower, self.limits.upper, size=(n, self.nq))

    def from_degrees(self, values: ArrayLike, name: str = "angles") -> FloatArray:
        """Convert a configuration typed in degrees (revolute joints) to radians, shape (nq,)."""
        return np.radians(as_vector(values, self.nq, name))

    def _derived(self, **changes: Any) -> Robot:
        """A robot like this one with some constructor arguments replaced."""
        args: dict[str, Any] = {
            "name": self.name,
            "model": self.model,
            "collision_model": self.collision_model,
            "visual_model": self._visual,
            "limits": self.limits,
            "tcp_frame": self.tcp_frame,
            "disabled_pairs": self.disabled_pairs,
            "source": self.source,
            "locked": self.locked,
            "tools": self.tools,
            "loaded_limits": self.loaded_limits,
        }
        args.update(changes)
        return Robot(**args)

    def with_limits(self, limits: Limits) -> Robot:
        """The same robot with other joint limits.

        The same robot (shared model and geometry, treat them as read-only) with other joint
        limits, e.g. ``robot.with_limits(robot.limits.scaled(acceleration=0.5))``. Unlike
        :meth:`with_joint_limits`, any valid limits are accepted, wider than the URDF's too.

        Raises:
            RobotError: the limits are for other joints.
        """
        if not isinstance(limits, Limits) or limits.names != self.limits.names:
            raise RobotError(
                f"limits must be a Limits for joints {list(self.limits.names)}",
                input="limits",
            )
        return self._derived(limits=limits)

    def with_tcp_frame(self, frame: str) -> Robot:
        """The same robot with another tcp frame (for Cartesian goals, IK and metrics).

        Raises:
            RobotError: ``frame`` is not a frame of the model (the message lists them).
        """
        return self._derived(tcp_frame=frame)

    def with_joint_limits(self, overrides: Mapping[str, Mapping[str, float]]) -> Robot:
        """The same robot with some joints' limits overridden.

        Keys as in a limits file (:meth:`Limits.parse_overrides`): ``lower``, ``upper`` [rad or
        m], ``velocity`` [rad/s or m/s], ``acceleration`` [rad/s^2], ``jerk`` [rad/s^3], each
        also in degrees with ``_deg`` (``velocity_deg = 90``). Joints and limits left out keep
        their values (changing a velocity does not rescale the acceleration).

        Position limits may only be tightened within :attr:`loaded_limits` (the URDF's, or the
        limits file's), and a velocity only lowered: the URDF gives the hardware's range and
        top speed, and a wider one is refused (to change the hardware limits, load the robot
        with a limits file, or use :meth:`with_limits`). Acceleration and jerk limits may take
        any finite value > 0: URDF has none, and those loaded are often the documented defaults.

        Example: ``robot.with_joint_limits({"shoulder_pan_joint": {"lower_deg": -90,
        "upper_deg": 90, "velocity": 1.0}})``.

        Raises:
            RobotError: naming the joint and the key: an unknown joint or key, a value that is
                not a finite number, a non-positive velocity, acceleration or jerk, lower >=
                upper, or a range or velocity beyond the loaded ones.
        """
        where = f"joint limit overrides of robot {self.name!r}"
        parsed = Limits.parse_overrides(overrides, where, input="joint_limits")
        return self.with_limits(
            self.limits.overridden(parsed, where, within=self.loaded_limits, input="joint_limits")
        )

    def with_locked_joints(self, locked: Mapping[str, float]) -> Robot:
        """The robot with some joints fixed at a position [rad or m] (e.g. a gripper, a rail).

        The locked joints leave the configuration (``nq`` shrinks; the other joints keep their
        limits and order); frames, tools and the tcp frame stay. Self-collision pairs whose two
        links end up rigidly attached are no longer checked.

        Args:
            locked: joint name -> position, within the joint's current limits.

        Raises:
            RobotError: an unknown joint, a value that is not a finite number within the
                joint's range, or locking every joint.
        """
        if isinstance(locked, Mapping) and not locked:
            return self._derived()
        where = f"robot {self.name!r}"
        plan = lock_plan(self.model, locked, where, self.limits)
        model, cm = lock_joints(self.model, self.collision_model, plan, where)
        full, parent = self.model, self._visual

        def visual() -> pin.GeometryModel:
            return lock_geometry(full, _read(parent), plan)

        names = tuple(model.names[1:])
        return self._derived(
            model=model,
            collision_model=cm,
            visual_model=visual,
            limits=self.limits.select(names),
            loaded_limits=self.loaded_limits.select(names),
            locked={**self.locked, **{str(k): float(v) for k, v in locked.items()}},
        )

    def with_tool(self, tool: Tool, *, samples: int = 200, seed: int = 0) -> Robot:
        """The robot with ``tool`` fixed to its frame; its tcp becomes ``f"{tool.name}_tcp"``.

        The tool is checked against the scene and the robot's links except the link it is
        mounted on (and everything rigidly attached to it) and the links it touches in every one
        of ``samples`` random configurations, which are added to :attr:`disabled_pairs` (see
        :mod:`reftraj.robot.tool`).

        Args:
            tool: the tool.
            samples: random configurations of the "always touching" test, >= 1.
            seed: seed of those configurations (the result is deterministic).

        Raises:
            RobotError: the tool's parent frame is unknown or fixed to the base, its names are
                taken, or ``samples`` is not an int >= 1.
        """
        check_mounting(tool, samples)
        qs = self.random_configurations(np.random.default_rng(seed), samples)
        parent = tool.parent_frame or self.tcp_frame
        out = mount(self.model, self.collision_model, tool, parent, qs)
        base = self._visual

        def visual() -> pin.GeometryModel:
            return out.visual_model(_read(base))

        return self._derived(
            model=out.model,
            collision_model=out.collision_model,
            visual_model=visual,
            tcp_frame=tool.tcp_name,
            disabled_pairs=self.disabled_pairs | out.disabled,
            tools=(*self.tools, tool),
        )

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, nq={self.nq}, joints={list(self.joint_names)})"

    def describe(self) -> dict[str, Any]:
        """A summary: name, joints, limits, collision geometry and pairs."""
        return {
            "name": self.name,
            "joints": list(self.joint_names),
            "limits": self.limits.to_dict(),
            "tcp_frame": self.tcp_frame,
            "collision_geometries": [g.name for g in self.collision_model.geometryObjects],
            "self_collision_pairs": len(self.collision_model.collisionPairs),
            "locked_joints": dict(self.locked),
            "tools": [tool.to_dict() for tool in self.tools],
        }
