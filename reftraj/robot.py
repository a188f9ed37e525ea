"""Robot: a Pinocchio kinematic model, its collision geometry and its joint limits.

A :class:`Robot` is built from a URDF (plus an optional SRDF that disables self-collision
pairs, and an optional limits file for acceleration and jerk). Load the bundled MELFA RV-4FRL
or an arm of ``example-robot-data`` by name with :meth:`Robot.load`, or your own files with
:meth:`Robot.from_urdf`.

Only joints with one position coordinate per velocity (``nq == nv``: revolute with limits,
prismatic) are supported. Continuous joints are refused unless the caller gives them finite
limits (``continuous_limits=``), which turns them into limited revolute joints.
"""

from __future__ import annotations

import importlib.metadata
import math
import re
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj._io import read_toml
from reftraj.errors import ConfigError, RobotError, UnknownNameError
from reftraj.limits import Limits, as_vector, finite_float, shown

__all__ = ["DEFAULT_ACCEL_TIME", "DEFAULT_JERK_TIME", "Robot", "available_robots"]

FloatArray = NDArray[np.float64]

#: Without a limits file, acceleration limit = velocity limit / DEFAULT_ACCEL_TIME [s]
#: (full speed reached in 0.2 s) ...
DEFAULT_ACCEL_TIME = 0.2
#: ... and jerk limit = acceleration limit / DEFAULT_JERK_TIME [s].
DEFAULT_JERK_TIME = 0.05


def _robots_dir() -> Path:
    here = Path(__file__).resolve().parent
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


def _read_xml(path: Path, what: str) -> ET.Element:
    if not path.is_file():
        raise RobotError(f"{what} {path} does not exist", input=str(path))
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotError(f"{what} {path} is not well-formed XML: {exc}", input=str(path)) from exc
    except OSError as exc:
        raise RobotError(f"{what} {path} cannot be read: {exc}", input=str(path)) from exc
    if root.tag != "robot":
        raise RobotError(
            f"{what} {path}: root element is <{root.tag}>, expected <robot>", input=str(path)
        )
    return root


#: A decimal number as URDF writes one (what urdfdom parses); "nan", "inf", "1,5" are not.
_URDF_NUMBER = re.compile(r"[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?")
_URDF_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
#: geometry element -> (attribute, count, required) of its numbers, all > 0.
_URDF_SHAPES: dict[str, tuple[tuple[str, int, bool], ...]] = {
    "box": (("size", 3, True),),
    "sphere": (("radius", 1, True),),
    "cylinder": (("radius", 1, True), ("length", 1, True)),
    "mesh": (("scale", 3, False),),
}


def _urdf_numbers(
    el: ET.Element, attr: str, n: int, where: str, *, sign: str = "", required: bool = False
) -> tuple[float, ...] | None:
    """The ``n`` numbers of attribute ``attr`` of ``el`` (None when absent and not required).

    Args:
        el: the URDF element.
        attr: the attribute's name.
        n: how many numbers the attribute must hold.
        where: the element for messages (file, element, name).
        required: raise when the attribute is absent (else return None).
        sign: "" any finite value, ">=0" or ">0" a bound every number must meet.

    Raises:
        RobotError: naming ``where`` (file, element, name) and the attribute: missing, not
            ``n`` decimal numbers, not finite (``nan``, ``inf``, ``1e400``), or out of bounds.
    """
    text = el.get(attr)
    if text is None and not required:
        return None
    parts = (text or "").split()
    vals = [float(t) for t in parts if _URDF_NUMBER.fullmatch(t)]
    ok = len(parts) == n and len(vals) == n and all(math.isfinite(v) for v in vals)
    if sign == ">0":
        ok = ok and all(v > 0.0 for v in vals)
    elif sign == ">=0":
        ok = ok and all(v >= 0.0 for v in vals)
    if not ok:
        count = "a finite number" if n == 1 else f"{n} finite numbers separated by spaces"
        bound = {"": "", ">=0": " (>= 0)", ">0": " (> 0)"}[sign]
        got = "it is missing" if text is None else f"got {text!r}"
        raise RobotError(
            f"{where}: <{el.tag}> {attr} must be {count}{bound}; {got}",
            input=where,
            value=text,
        )
    return tuple(vals)


def _check_origin(parent: ET.Element, where: str) -> None:
    for origin in parent.findall("origin"):
        _urdf_numbers(origin, "xyz", 3, where)
        _urdf_numbers(origin, "rpy", 3, where)


def _check_name_attr(el: ET.Element, where: str) -> str:
    name = el.get("name")
    if name is None or not name.strip():
        raise RobotError(f"{where}: a <{el.tag}> has no name (got {name!r})", input=where)
    return name


def _is_text(value: Any) -> bool:
    return isinstance(value, str) and bool(value.strip())


def _check_unique(names: list[str], what: str, path: Path) -> None:
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise RobotError(f"URDF {path}: {what} names {twice} are used twice", input=str(path))


def _check_urdf(root: ET.Element, path: Path) -> None:
    """Refuse what urdfdom would drop silently or refuse without saying where.

    Refuse, naming the element and attribute, what urdfdom would drop silently (a collision
    shape it cannot parse, a zero axis, a negative size, a capsule) or refuse without saying
    where (a NaN limit, a missing velocity).
    """
    for link in root.findall("link"):
        where = f"URDF {path}: link {_check_name_attr(link, f'URDF {path}')!r}"
        for part in ("inertial", "visual", "collision"):
            for el in link.findall(part):
                _check_origin(el, f"{where} <{part}>")
                if part == "inertial":
                    for mass in el.findall("mass"):
                        _urdf_numbers(mass, "value", 1, where, sign=">=0", required=True)
                    for inertia in el.findall("inertia"):
                        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                            _urdf_numbers(inertia, key, 1, where)
                    continue
                geom = el.find("geometry")
                shapes = list(geom) if geom is not None else []
                if len(shapes) != 1 or shapes[0].tag not in _URDF_SHAPES:
                    found = [s.tag for s in shapes]
                    hint = (
                        " (URDF has no capsule: write a cylinder and load with "
                        "cylinders_as_capsules=True)"
                        if "capsule" in found
                        else ""
                    )
                    raise RobotError(
                        f"{where}: <{part}> needs a <geometry> holding exactly one of "
                        f"{', '.join(_URDF_SHAPES)}, got {found}{hint}",
                        input=str(path),
                        value=found,
                    )
                shape = shapes[0]
                for attr, n, required in _URDF_SHAPES[shape.tag]:
                    sign = ">0" if shape.tag != "mesh" else ""
                    vals = _urdf_numbers(
                        shape, attr, n, f"{where} <{part}>", sign=sign, required=required
                    )
                    if shape.tag == "mesh" and vals is not None and 0.0 in vals:
                        raise RobotError(
                            f"{where} <{part}>: <mesh> scale must be non-zero, got "
                            f"{shape.get(attr)!r}",
                            input=str(path),
                        )
                if shape.tag == "mesh" and not (shape.get("filename") or "").strip():
                    raise RobotError(f"{where} <{part}>: <mesh> needs a filename", input=str(path))
    links = [str(link.get("name")) for link in root.findall("link")]
    _check_unique(links, "link", path)
    joints = root.findall("joint")
    _check_unique([_check_name_attr(j, f"URDF {path}") for j in joints], "joint", path)
    for joint in joints:
        jname = str(joint.get("name"))
        where = f"URDF {path}: joint {jname!r}"
        for end in ("parent", "child"):
            end_el = joint.find(end)
            name = end_el.get("link") if end_el is not None else None
            if name not in links:
                raise RobotError(
                    f"{where}: <{end} link=...> must name a link of the URDF, got {name!r}; "
                    f"links are {links}",
                    input=str(path),
                    value=name,
                )
        kind = joint.get("type")
        if kind not in _URDF_JOINT_TYPES:
            raise RobotError(
                f"{where}: type {kind!r} is not a URDF joint type ({', '.join(_URDF_JOINT_TYPES)})",
                input=str(path),
                value=kind,
            )
        _check_origin(joint, where)
        for axis in joint.findall("axis"):
            xyz = _urdf_numbers(axis, "xyz", 3, where, required=True)
            if kind != "fixed" and xyz is not None and math.hypot(*xyz) < 1e-9:
                raise RobotError(
                    f"{where}: <axis> xyz must be a non-zero direction, got {axis.get('xyz')!r}",
                    input=str(path),
                )
        limit = joint.find("limit")
        if limit is None and kind in ("revolute", "prismatic"):
            raise RobotError(
                f"{where}: a {kind} joint needs a <limit lower= upper= velocity= effort=>",
                input=str(path),
            )
        if limit is not None:
            _urdf_numbers(limit, "lower", 1, where)
            _urdf_numbers(limit, "upper", 1, where)
            for attr in ("velocity", "effort"):
                _urdf_numbers(limit, attr, 1, where, sign=">=0", required=True)
        for dyn in joint.findall("dynamics"):
            _urdf_numbers(dyn, "damping", 1, where)
            _urdf_numbers(dyn, "friction", 1, where)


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
