"""The :class:`Robot` class: a Pinocchio model, its geometry and limits; loading by name or file."""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj._io import read_toml
from reftraj.errors import ConfigError, RobotError, UnknownNameError
from reftraj.limits import Limits, as_vector, finite_float, shown
from reftraj.robot.registry import (
    _ALIASES,
    _DESCRIPTION_KEYS,
    _REGISTRY,
    DEFAULT_ACCEL_TIME,
    DEFAULT_JERK_TIME,
    _capsulize,
    _convexify,
    _erd_share,
    _robots_dir,
)
from reftraj.robot.urdf import (
    _check_urdf,
    _is_text,
    _read_xml,
)

__all__ = ["Robot"]


FloatArray = NDArray[np.float64]


class Robot:
    """A robot arm: kinematic model, collision geometry and joint limits.

    Use :meth:`load` or :meth:`from_urdf` rather than the constructor.

    Attributes:
        name: robot name.
        model: the Pinocchio model (nq == nv joints only).
        collision_model: Pinocchio geometry model of the collision shapes, with the self-collision
            pairs that remain after the SRDF's ``disable_collisions`` are removed.
        visual_model: Pinocchio geometry model of the visual shapes (for viewers).
        limits: joint limits (positions from the URDF, velocities from the URDF, acceleration and
            jerk from the limits file or the documented defaults).
        tcp_frame: name of the tool centre point frame used by default for Cartesian queries.
        disabled_pairs: the link pairs the SRDF disabled, as sorted name tuples.
    """

    def __init__(
        self,
        name: str,
        model: pin.Model,
        collision_model: pin.GeometryModel,
        visual_model: pin.GeometryModel,
        limits: Limits,
        tcp_frame: str,
        disabled_pairs: frozenset[tuple[str, str]] = frozenset(),
        source: Mapping[str, str] | None = None,
    ) -> None:
        self.name = name
        self.model = model
        self.collision_model = collision_model
        self.visual_model = visual_model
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
        self._data = model.createData()
        self._frame_ids: dict[str, int] = {}

    # ------------------------------------------------------------------ loading
    @classmethod
    def load(cls, name: str, limits_profile: str | None = None) -> Robot:
        """Load a robot by name.

        ``melfa_rv4frl`` (bundled) or ``ur3``, ``ur5``, ``ur10``, ``panda`` from example-robot-data.

        Where the acceleration and jerk limits come from (``docs/robots.md`` has the table):
        the MELFA's accelerations are Mitsubishi's published ones (its MoveIt configuration),
        its jerks chosen (acceleration / 0.05 s); the example-robot-data arms get the defaults
        acceleration = velocity / DEFAULT_ACCEL_TIME, jerk = acceleration / DEFAULT_JERK_TIME.

        Args:
            name: robot name (case-insensitive; aliases ``rv4frl``, ``rv-4frl``, ``melfa``).
            limits_profile: a named limits profile of the robot's description instead of its
                default limits, e.g. ``"conservative"`` for the MELFA (full speed in 0.15 s);
                None: the default limits.

        Raises:
            UnknownNameError: for any other name, or a profile the robot does not have; the
                message lists the valid ones.
        """
        key = _ALIASES.get(name.lower(), name.lower()) if isinstance(name, str) else name
        spec = _REGISTRY.get(key)
        if spec is None:
            raise UnknownNameError("robot", str(name), list(_REGISTRY), input="name")
        if spec.source == "bundled":
            return cls.from_description(_robots_dir() / spec.urdf, limits_profile)
        if limits_profile is not None:
            raise UnknownNameError(
                "limits profile", str(limits_profile), [], input="limits_profile"
            )
        share = _erd_share()
        robot = cls.from_urdf(
            share / spec.urdf,
            srdf=share / spec.srdf if spec.srdf else None,
            package_dirs=[share],
            tcp_frame=spec.tcp_frame,
            locked_joints=dict(spec.locked),
            name=key,
        )
        return robot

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
        p = Path(path)
        data = read_toml(p, what="robot description", error=RobotError)
        if "urdf" not in data:
            raise RobotError(f"robot description {p} needs a 'urdf' entry", input=str(p))
        extra = sorted(set(data) - set(_DESCRIPTION_KEYS))
        if extra:
            raise RobotError(
                f"robot description {p}: unknown keys {extra}; allowed: "
                f"{', '.join(_DESCRIPTION_KEYS)}",
                input=str(p),
                value=extra,
            )
        for key, val in data.items():
            if key == "cylinders_as_capsules":
                ok, want = isinstance(val, bool), "true or false"
            elif key == "limit_profiles":
                ok = isinstance(val, dict) and all(_is_text(v) for v in val.values())
                want = "a table of file names"
            else:
                ok, want = _is_text(val), "a non-empty string"
            if not ok:
                raise RobotError(
                    f"robot description {p}: {key} = {shown(val)} must be {want}",
                    input=str(p),
                    value=val,
                )

        def rel(key: str) -> Path | None:
            return p.parent / data[key] if key in data else None

        limits = rel("limits")
        if limits_profile is not None:
            profiles = data.get("limit_profiles", {})
            if limits_profile not in profiles:
                raise UnknownNameError(
                    "limits profile", str(limits_profile), list(profiles), input="limits_profile"
                )
            limits = p.parent / profiles[limits_profile]

        return cls.from_urdf(
            rel("urdf"),  # type: ignore[arg-type]
            srdf=rel("srdf"),
            limits=limits,
            tcp_frame=data.get("tcp_frame"),
            cylinders_as_capsules=data.get("cylinders_as_capsules", False),
            name=data.get("name"),
        )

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
        root = _read_xml(urdf_path, "URDF")
        _check_urdf(root, urdf_path)
        continuous = [
            j.get("name", "?") for j in root.iter("joint") if j.get("type") == "continuous"
        ]
        load_path = urdf_path
        tmp: tempfile.TemporaryDirectory[str] | None = None
        if continuous:
            if continuous_limits is None:
                raise RobotError(
                    f"URDF {urdf_path}: continuous joints {continuous} are not supported "
                    "(Pinocchio represents them with nq=2 != nv=1); pass "
                    "continuous_limits=(lower, upper) to treat them as limited revolute joints",
                    input=str(urdf_path),
                    value=continuous,
                )
            pair = tuple(continuous_limits) if isinstance(continuous_limits, tuple | list) else ()
            lo, hi = (finite_float(v) for v in pair) if len(pair) == 2 else (None, None)
            if lo is None or hi is None or not hi > lo:
                raise RobotError(
                    f"continuous_limits must be finite with upper > lower, got {continuous_limits}",
                    input="continuous_limits",
                    value=continuous_limits,
                )
            for j in root.iter("joint"):
                if j.get("type") == "continuous":
                    j.set("type", "revolute")
                    el = j.find("limit")
                    if el is None:  # no velocity limit: the limits file must give one
                        el = ET.SubElement(j, "limit", effort="0", velocity="0")
                    el.set("lower", repr(lo))
                    el.set("upper", repr(hi))
            tmp = tempfile.TemporaryDirectory()
            load_path = Path(tmp.name) / urdf_path.name
            ET.ElementTree(root).write(load_path)
        dirs = [str(d) for d in (package_dirs or [])] + [str(urdf_path.parent)]
        try:
            model, collision_model, visual_model = pin.buildModelsFromUrdf(
                str(load_path), package_dirs=dirs
            )
        except (ValueError, RuntimeError) as exc:
            raise RobotError(
                f"URDF {urdf_path} could not be loaded: {exc}", input=str(urdf_path)
            ) from exc
        finally:
            if tmp is not None:
                tmp.cleanup()
        if locked_joints:
            model, collision_model, visual_model = cls._lock(
                model, collision_model, visual_model, dict(locked_joints), urdf_path
            )
        bad = [
            model.names[j]
            for j in range(1, model.njoints)
            if model.joints[j].nq != model.joints[j].nv
        ]
        if bad:  # e.g. free-flyer or spherical joints
            raise RobotError(
                f"URDF {urdf_path}: joints {bad} have nq != nv; only revolute and prismatic joints "
                "are supported",
                input=str(urdf_path),
                value=bad,
            )
        if model.nq == 0:
            raise RobotError(f"URDF {urdf_path} has no movable joint", input=str(urdf_path))
        if cylinders_as_capsules:
            _capsulize(collision_model)
        if convex_meshes:
            _convexify(collision_model)
        collision_model.addAllCollisionPairs()
        disabled: frozenset[tuple[str, str]] = frozenset()
        if srdf is not None:
            links = [str(el.get("name")) for el in root.findall("link")]
            disabled = cls._apply_srdf(Path(srdf), model, collision_model, links)
        joint_names = tuple(model.names[1:])
        lim = cls._make_limits(model, joint_names, limits, urdf_path)
        if tcp_frame is None:
            tcp_frame = model.frames[model.nframes - 1].name
        return cls(
            name or str(root.get("name", urdf_path.stem)),
            model,
            collision_model,
            visual_model,
            lim,
            tcp_frame,
            disabled,
            source={"urdf": str(urdf_path), "srdf": str(srdf) if srdf else ""},
        )

    @staticmethod
    def _lock(
        model: pin.Model,
        cm: pin.GeometryModel,
        vm: pin.GeometryModel,
        locked: dict[str, float],
        urdf: Path,
    ) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
        q = pin.neutral(model)
        ids = []
        for jname, val in locked.items():
            if not isinstance(jname, str) or not model.existJointName(jname):
                raise RobotError(
                    f"locked joint {jname!r} is not in the model; joints are "
                    f"{list(model.names[1:])}",
                    input="locked_joints",
                    value=jname,
                )
            jid = model.getJointId(jname)
            joint = model.joints[jid]
            if joint.nq != 1 or joint.nv != 1:
                raise RobotError(
                    f"locked joint {jname!r} has {joint.nq} position coordinates; only revolute "
                    "and prismatic joints can be locked",
                    input="locked_joints",
                    value=jname,
                )
            k = model.idx_qs[jid]
            lo, hi = float(model.lowerPositionLimit[k]), float(model.upperPositionLimit[k])
            x = finite_float(val)
            if x is None or not lo <= x <= hi:
                raise RobotError(
                    f"locked joint {jname!r} = {shown(val)} must be a finite number within the "
                    f"joint's range [{lo:.6g}, {hi:.6g}] [rad or m] (URDF {urdf})",
                    input="locked_joints",
                    value=val,
                )
            q[k] = x
            ids.append(jid)
        geoms = [cm, vm]
        reduced, (rcm, rvm) = pin.buildReducedModel(model, geoms, ids, q)
        return reduced, rcm, rvm

    @staticmethod
    def _apply_srdf(
        path: Path, model: pin.Model, cm: pin.GeometryModel, links: list[str]
    ) -> frozenset[tuple[str, str]]:
        """Remove the SRDF's ``disable_collisions`` pairs from ``cm``.

        Every pair must name two links of the URDF (``links``): a pair naming another link is
        a typo or an SRDF written for another robot, which MoveIt only warns about and skips,
        leaving the pair checked; here it is an error naming the pairs and the valid links.
        """
        root = _read_xml(path, "SRDF")
        pairs = set()
        unknown = []
        valid = set(links)
        for el in root.iter("disable_collisions"):
            a, b = el.get("link1"), el.get("link2")
            if not a or not b:
                raise RobotError(
                    f"SRDF {path}: <disable_collisions> needs link1 and link2 attributes, got "
                    f"{el.attrib}",
                    input=str(path),
                )
            if a not in valid or b not in valid:
                unknown.append((a, b))
            pairs.add((min(a, b), max(a, b)))
        if unknown:
            raise RobotError(
                f"SRDF {path}: <disable_collisions> pairs {unknown} name links the URDF lacks; "
                f"its links are {sorted(valid)}",
                input=str(path),
                value=unknown,
            )
        try:
            pin.removeCollisionPairs(model, cm, str(path), False)
        except (ValueError, RuntimeError) as exc:
            raise RobotError(f"SRDF {path} could not be applied: {exc}", input=str(path)) from exc
        return frozenset(pairs)

    @staticmethod
    def _make_limits(
        model: pin.Model,
        names: tuple[str, ...],
        limits: str | Path | Limits | None,
        urdf: Path,
    ) -> Limits:
        if isinstance(limits, Limits):
            if limits.names != names:
                raise RobotError(
                    f"limits are for joints {list(limits.names)}, the model has {list(names)}",
                    input="limits",
                )
            return limits
        lower = np.array(model.lowerPositionLimit, dtype=float)
        upper = np.array(model.upperPositionLimit, dtype=float)
        vel = np.array(model.velocityLimit, dtype=float)
        overrides = Limits.read_overrides(limits) if limits is not None else {}
        source = f"URDF {urdf}" + (f" with limits file {limits}" if limits is not None else "")
        unknown = sorted(set(overrides) - set(names))
        if unknown:
            raise RobotError(
                f"limits file {limits} names joints {unknown} that the model lacks; joints are "
                f"{list(names)}",
                input=str(limits),
                value=unknown,
            )
        acc = np.full(len(names), np.nan)
        jerk = np.full(len(names), np.nan)
        arrays = {"lower": lower, "upper": upper, "velocity": vel, "acceleration": acc}
        arrays["jerk"] = jerk
        for i, jn in enumerate(names):
            for key, val in overrides.get(jn, {}).items():
                arrays[key][i] = val  # finite (and > 0 where it must be): read_overrides checks
        for i, jn in enumerate(names):
            if not all(np.isfinite(x) and abs(x) < 1e10 for x in (lower[i], upper[i])):
                raise RobotError(
                    f"{source}: joint {jn!r} has no finite position limits (got [{lower[i]}, "
                    f"{upper[i]}]); give lower and upper in the URDF or the limits file",
                    input=str(limits or urdf),
                    value=jn,
                )
            if not vel[i] > 0:
                raise RobotError(
                    f"{source}: joint {jn!r} has velocity limit {vel[i]}; give a positive one in "
                    "the URDF or the limits file",
                    input=str(limits or urdf),
                    value=vel[i],
                )
        missing = np.isnan(acc)  # joints the limits file leaves out get the documented defaults
        acc[missing] = vel[missing] / DEFAULT_ACCEL_TIME
        missing = np.isnan(jerk)
        jerk[missing] = acc[missing] / DEFAULT_JERK_TIME
        try:
            return Limits(names, lower, upper, vel, acc, jerk)
        except ConfigError as exc:
            raise RobotError(f"{source}: invalid limits: {exc}", input=str(limits or urdf)) from exc

    # ------------------------------------------------------------------ queries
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
        """Index of a frame of the model (cached); unknown names list the valid ones."""
        fid = self._frame_ids.get(frame)
        if fid is None:
            if not self.model.existFrame(frame):
                raise UnknownNameError("frame", frame, [f.name for f in self.model.frames])
            fid = int(self.model.getFrameId(frame))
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

    def with_limits(self, limits: Limits) -> Robot:
        """The same robot with other joint limits.

        The same robot (shared model and geometry, treat them as read-only) with other joint
        limits, e.g. ``robot.with_limits(robot.limits.scaled(acceleration=0.5))``.

        Raises:
            RobotError: the limits are for other joints.
        """
        if not isinstance(limits, Limits) or limits.names != self.limits.names:
            raise RobotError(
                f"limits must be a Limits for joints {list(self.limits.names)}",
                input="limits",
            )
        return Robot(
            self.name,
            self.model,
            self.collision_model,
            self.visual_model,
            limits,
            self.tcp_frame,
            self.disabled_pairs,
            self.source,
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
        }
