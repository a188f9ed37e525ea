"""Obstacle shapes, poses and the :class:`Scene` that holds them; scene files in and out.

A scene is an ordered set of named, static obstacles, each a :class:`Shape` placed by a
:class:`Pose` in the world (robot base) frame. Metres and radians inside; degrees only in files
a human types (``rpy_deg``), converted on reading.

Own format (TOML, ``.toml``), an array of ``[[obstacle]]`` tables; unknown keys are errors::

    name = "bookshelf"
    [[obstacle]]
    name = "shelf_0"
    type = "box"                  # box | sphere | cylinder | capsule | mesh
    size = [1.0, 0.3, 0.02]       # box: full edge lengths x, y, z [m]
    position = [0.0, -0.55, 0.1]  # [m], optional (default origin)
    rpy_deg = [0, 0, 90]          # optional roll, pitch, yaw [deg] (URDF), or quat_xyzw = [...]
    [[obstacle]]
    name = "post"
    type = "cylinder"             # cylinder, capsule: radius, length [m] along local z
    radius = 0.02
    length = 0.5
    quat_xyzw = [0, 0, 0, 1]      # x, y, z, w; normalised on reading
    [[obstacle]]
    name = "ball"
    type = "sphere"               # sphere: radius [m]
    radius = 0.05
    [[obstacle]]
    name = "bracket"
    type = "mesh"                 # mesh: path relative to this file, optional scale
    path = "meshes/bracket.stl"
    scale = [0.001, 0.001, 0.001]

:meth:`Scene.to_file` writes ``position`` and ``quat_xyzw`` (omitted for the identity) at full
float precision, so a written scene reads back equal to within 1e-12.

MoveIt format (YAML, ``.yaml``/``.yml``): a ``moveit_msgs/PlanningScene`` with
``world: {collision_objects: [...]}``, or ``collision_objects`` at the top level; see
:meth:`Scene.from_moveit_dict`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeAlias

import coal
import numpy as np
import pinocchio as pin
import tomli_w
import yaml
from numpy.typing import ArrayLike, NDArray

from reftraj._io import atomic_write_text, read_toml
from reftraj.errors import SceneError, UnknownNameError
from reftraj.limits import as_real, finite_float, not_a_number, shown

__all__ = ["Box", "Capsule", "Cylinder", "Mesh", "Obstacle", "Pose", "Scene", "Shape", "Sphere"]

FloatArray = NDArray[np.float64]
PathLike: TypeAlias = str | os.PathLike[str]
_ZERO3 = (0.0, 0.0, 0.0)


def _numbers(value: Any, n: int, what: str, *, positive: bool = False) -> tuple[float, ...]:
    """Return ``value`` as ``n`` finite floats (each > 0 if ``positive``) or raise SceneError.

    Booleans, strings and integers too large for a float are refused, not converted; the
    message says which entry is what.
    """
    ok = isinstance(value, (list, tuple, np.ndarray)) and len(value) == n
    out = tuple(finite_float(v) for v in value) if ok else ()
    if not ok or not all(v is not None and (v > 0.0 or not positive) for v in out):
        kind = "positive finite numbers [m]" if positive else "finite numbers"
        why = ""
        if ok:
            bad = next(k for k, v in enumerate(out) if v is None or (positive and not v > 0.0))
            why = "" if out[bad] is not None else f" (entry {bad} is {not_a_number(value[bad])})"
            why += _yaml_hint(value[bad])
        raise SceneError(
            f"{what} must be {n} {kind}, got {shown(value, 120)}{why}", input=what, value=value
        )
    return out  # type: ignore[return-value]


def _yaml_hint(value: Any) -> str:
    """A note for a string that reads as a number: PyYAML's YAML 1.1 reads 1e-1 as text."""
    if isinstance(value, str) and _YAML_FLOAT.fullmatch(value.strip()):
        return (
            f"; {value!r} is text because YAML 1.1 (yaml.safe_load) reads exponents without a "
            "dot as strings: load the file with Scene.from_file, which reads YAML 1.2 numbers, "
            "or write 1.0e-1"
        )
    return ""


def _positive(value: Any, what: str) -> float:
    """Return ``value`` as a positive finite float or raise SceneError naming ``what``."""
    return as_real(value, what, positive=True, unit=" [m]", error=SceneError)


def _check_name(name: Any, what: str) -> str:
    if not isinstance(name, str) or not name.strip():
        raise SceneError(f"{what} must be a non-empty string, got {name!r}", input=what, value=name)
    return name


@contextmanager
def _context(prefix: str) -> Iterator[None]:
    """Prefix the message of any SceneError raised inside with ``prefix`` (file, object...)."""
    try:
        yield
    except SceneError as exc:
        raise SceneError(f"{prefix}: {exc}", input=exc.input, value=exc.value) from exc


# ------------------------------------------------------------------------------------- YAML

_INT, _FLOAT, _BOOL = (f"tag:yaml.org,2002:{t}" for t in ("int", "float", "bool"))
# PyYAML matches a resolver at the start only: each pattern is anchored at the end.
_YAML_INT = re.compile(r"(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_YAML_FLOAT = re.compile(
    r"(?:[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?|[-+]?\.(inf|Inf|INF)"
    r"|\.(nan|NaN|NAN))$"
)


class _Yaml12Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with the YAML 1.2 core schema's numbers and booleans, as MoveIt's
    yaml-cpp reads them: ``1e-1`` is a float (YAML 1.1 makes it a string), ``010`` is ten (not
    octal eight), ``yes``/``no``/``on``/``off`` are strings; a key given twice in a mapping is
    an error (PyYAML keeps the last one silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                dup = key in seen
                seen.add(key)
            except TypeError:  # unhashable: the base class reports it
                continue
            if dup:
                raise yaml.constructor.ConstructorError(
                    "while constructing a mapping",
                    node.start_mark,
                    f"found the key {key!r} twice",
                    key_node.start_mark,
                )
        return super().construct_mapping(node, deep)


def _yaml12_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    text = str(loader.construct_scalar(node))
    sign, digits = (-1, text[1:]) if text[0] == "-" else (1, text.lstrip("+"))
    base = {"0o": 8, "0x": 16}.get(digits[:2], 10)
    return sign * int(digits[2:] if base != 10 else digits, base)


_Yaml12Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT, _FLOAT, _BOOL)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Yaml12Loader.add_implicit_resolver(
    _BOOL, re.compile(r"(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)
_Yaml12Loader.add_implicit_resolver(_INT, _YAML_INT, list("-+0123456789"))
_Yaml12Loader.add_implicit_resolver(_FLOAT, _YAML_FLOAT, list("-+0123456789."))
_Yaml12Loader.add_constructor(_INT, _yaml12_int)


# ----------------------------------------------------------------------------------- shapes


@dataclass(frozen=True)
class Box:
    """Box centred on its frame's origin, edges along the frame's axes.

    Attributes:
        size: full edge lengths (x, y, z) [m], each > 0.
    """

    size: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "size", _numbers(self.size, 3, "box size", positive=True))

    def to_coal(self) -> coal.CollisionGeometry:
        """Coal box (``halfSide`` = size / 2)."""
        return coal.Box(*self.size)


@dataclass(frozen=True)
class Sphere:
    """Sphere centred on its frame's origin.

    Attributes:
        radius: radius [m], > 0.
    """

    radius: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive(self.radius, "sphere radius"))

    def to_coal(self) -> coal.CollisionGeometry:
        """Coal sphere."""
        return coal.Sphere(self.radius)


@dataclass(frozen=True)
class _RadiusLength:
    """Shared fields and checks of Cylinder and Capsule."""

    radius: float
    length: float

    def __post_init__(self) -> None:
        kind = type(self).__name__.lower()
        object.__setattr__(self, "radius", _positive(self.radius, f"{kind} radius"))
        object.__setattr__(self, "length", _positive(self.length, f"{kind} length"))


@dataclass(frozen=True)
class Cylinder(_RadiusLength):
    """Cylinder with its axis along local z, centred on its frame's origin.

    Attributes:
        radius: radius [m], > 0.
        length: full length along z [m], > 0.
    """

    def to_coal(self) -> coal.CollisionGeometry:
        """Coal cylinder (``halfLength`` = length / 2)."""
        return coal.Cylinder(self.radius, self.length)


@dataclass(frozen=True)
class Capsule(_RadiusLength):
    """Capsule: a segment along local z, centred on its frame's origin, swept by a sphere.

    Attributes:
        radius: radius [m], > 0.
        length: segment length [m], > 0; the caps add ``radius`` at each end (total extent
            along z: ``length + 2 * radius``).
    """

    def to_coal(self) -> coal.CollisionGeometry:
        """Coal capsule (``halfLength`` = length / 2)."""
        return coal.Capsule(self.radius, self.length)


@dataclass(frozen=True)
class Mesh:
    """Mesh file (STL, OBJ, DAE, ...: what assimp reads), used through its convex hull.

    :meth:`to_coal` loads the file with coal's ``MeshLoader`` and returns its convex hull
    (``buildConvexHull``): queries on a convex shape are much faster than on a triangle soup,
    at the price of filling concavities; split a concave object into convex meshes.

    Attributes:
        path: mesh file, which must exist; stored resolved to an absolute path.
        scale: scale factors (x, y, z) applied to the vertices, each > 0.
    """

    path: str
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if not isinstance(self.path, (str, os.PathLike)) or not Path(self.path).is_file():
            msg = f"mesh path: file {str(self.path)!r} does not exist"
            raise SceneError(msg, input="path", value=self.path)
        object.__setattr__(self, "path", str(Path(self.path).resolve()))
        object.__setattr__(self, "scale", _numbers(self.scale, 3, "mesh scale", positive=True))

    def to_coal(self) -> coal.CollisionGeometry:
        """Load the mesh (every call) and return its convex hull, a ``coal.Convex``."""
        try:
            bvh = coal.MeshLoader().load(self.path, np.array(self.scale))
            bvh.buildConvexHull(True, "Qt")
        except Exception as exc:  # coal raises ValueError/RuntimeError with C++ context
            raise SceneError(f"mesh file {self.path!r} cannot be loaded: {exc}") from exc
        return bvh.convex


Shape: TypeAlias = Box | Sphere | Cylinder | Capsule | Mesh
_SHAPES = {"box": Box, "sphere": Sphere, "cylinder": Cylinder, "capsule": Capsule, "mesh": Mesh}
_SHAPE_KEYS = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length")}
_SHAPE_KEYS.update(capsule=("radius", "length"), mesh=("path", "scale"))

# ------------------------------------------------------------------------------------- pose


@dataclass(frozen=True, eq=False)
class Pose:
    """Rigid placement of a frame in the world; immutable (the arrays are read-only).

    Poses compare equal when positions and rotations agree to ``np.allclose`` defaults
    (rtol 1e-5, atol 1e-8); compare the arrays directly for a tighter test.

    Attributes:
        position: translation [m], shape (3,).
        rotation: rotation matrix, shape (3, 3): orthonormal with det +1 to within 1e-6, and
            re-orthonormalised (SVD) if off by more than 1e-12.
    """

    position: FloatArray = field(default_factory=lambda: np.zeros(3))
    rotation: FloatArray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        p = np.array(_numbers(self.position, 3, "position"))
        try:
            r = np.array(self.rotation, dtype=np.float64)
        except (TypeError, ValueError):
            r = np.full(1, np.nan)
        if r.shape != (3, 3) or not np.all(np.isfinite(r)):
            msg = f"rotation must be a finite 3x3 matrix, got {self.rotation!r}"
            raise SceneError(msg, input="rotation", value=self.rotation)
        err = float(np.abs(r.T @ r - np.eye(3)).max())
        if err > 1e-6 or np.linalg.det(r) <= 0.0:
            msg = f"rotation must be orthonormal with det +1 (within 1e-6), got {r.tolist()}"
            raise SceneError(msg, input="rotation", value=r)
        if err > 1e-12:  # project onto the nearest rotation
            u, _, vt = np.linalg.svd(r)
            r = u @ vt
        p.flags.writeable = r.flags.writeable = False
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "rotation", r)

    @classmethod
    def identity(cls) -> Pose:
        """The identity pose (origin, no rotation)."""
        return cls()

    @classmethod
    def from_xyz_rpy(cls, xyz: ArrayLike, rpy: ArrayLike = _ZERO3) -> Pose:
        """Pose from a position [m] and roll, pitch, yaw [rad] (URDF: R = Rz(y) Ry(p) Rx(r))."""
        angles = np.array(_numbers(rpy, 3, "rpy"))
        return cls(xyz, pin.rpy.rpyToMatrix(angles))  # type: ignore[arg-type]

    @classmethod
    def from_xyz_quat(cls, xyz: ArrayLike, quat_xyzw: ArrayLike) -> Pose:
        """Pose from a position [m] and a quaternion (x, y, z, w), normalised here."""
        q = np.array(_numbers(quat_xyzw, 4, "quat_xyzw"))
        norm = float(np.linalg.norm(q))
        if norm < 1e-9:
            msg = f"quat_xyzw must be a non-zero quaternion [x, y, z, w], got {q.tolist()}"
            raise SceneError(msg, input="quat_xyzw", value=q.tolist())
        x, y, z, w = q / norm
        return cls(xyz, pin.Quaternion(w, x, y, z).toRotationMatrix())  # type: ignore[arg-type]

    def to_se3(self) -> pin.SE3:
        """The same placement as a ``pinocchio.SE3``."""
        return pin.SE3(self.rotation.copy(), self.position.copy())

    def rpy(self) -> FloatArray:
        """Roll, pitch, yaw [rad], shape (3,), URDF convention."""
        return np.asarray(pin.rpy.matrixToRpy(self.rotation), dtype=np.float64)

    def quat_xyzw(self) -> FloatArray:
        """Unit quaternion (x, y, z, w), shape (4,), with w >= 0."""
        q = np.array(pin.Quaternion(self.rotation).coeffs(), dtype=np.float64)
        return -q if q[3] < 0.0 else q

    def translated(self, offset: ArrayLike) -> Pose:
        """This pose moved by ``offset`` [m], shape (3,), in the world frame."""
        shift = np.array(_numbers(offset, 3, "offset"))
        return Pose(self.position + shift, self.rotation)

    def __mul__(self, other: Pose) -> Pose:
        """Composition ``self * other``: ``other`` given in this pose's frame, as in SE3."""
        if not isinstance(other, Pose):
            return NotImplemented
        r = self.rotation
        return Pose(r @ other.position + self.position, r @ other.rotation)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Pose):
            return NotImplemented
        same = np.allclose(self.position, other.position)
        return bool(same and np.allclose(self.rotation, other.rotation))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Pose(position={self.position.tolist()}, rpy={self.rpy().tolist()})"


@dataclass(frozen=True)
class Obstacle:
    """A named, static obstacle: a shape placed in the world.

    Attributes:
        name: unique name within its scene; not empty or blank.
        shape: the geometry, in its own frame.
        pose: placement of the shape's frame in the world (default identity).
    """

    name: str
    shape: Shape
    pose: Pose = field(default_factory=Pose)

    def __post_init__(self) -> None:
        _check_name(self.name, "obstacle name")
        if not isinstance(self.shape, (Box, Sphere, Cylinder, Capsule, Mesh)):
            msg = f"obstacle {self.name!r}: shape must be a Box, Sphere, Cylinder, Capsule or Mesh"
            raise SceneError(f"{msg}, got {self.shape!r}", input="shape", value=self.shape)
        if not isinstance(self.pose, Pose):
            msg = f"obstacle {self.name!r}: pose must be a Pose, got {self.pose!r}"
            raise SceneError(msg, input="pose", value=self.pose)


# ------------------------------------------------------------------------------------ scene


class Scene:
    """An ordered collection of uniquely named obstacles; iterates in insertion order.

    Args:
        obstacles: initial obstacles, added in order.
        name: the scene's name (attribute ``name``).
    """

    def __init__(self, obstacles: Iterable[Obstacle] = (), name: str = "scene") -> None:
        self.name: str = _check_name(name, "scene name")
        self._obstacles: dict[str, Obstacle] = {}
        self._revision = 0
        for obstacle in obstacles:
            self.add(obstacle)

    @property
    def revision(self) -> int:
        """Counter incremented by every add and remove (lets users detect a changed scene)."""
        return self._revision

    @property
    def names(self) -> tuple[str, ...]:
        """Obstacle names in insertion order."""
        return tuple(self._obstacles)

    def add(self, obstacle: Obstacle) -> Obstacle:
        """Add and return ``obstacle``; SceneError if its name is already taken."""
        if not isinstance(obstacle, Obstacle):
            raise SceneError(f"expected an Obstacle, got {obstacle!r}", input="obstacle")
        if obstacle.name in self._obstacles:
            msg = f"scene {self.name!r} already has an obstacle named {obstacle.name!r}"
            raise SceneError(msg, input="name", value=obstacle.name)
        self._obstacles[obstacle.name] = obstacle
        self._revision += 1
        return obstacle

    def add_box(
        self, name: str, size: ArrayLike, position: ArrayLike, rpy: ArrayLike = _ZERO3
    ) -> Obstacle:
        """Add a box of full edge lengths ``size`` [m] at ``position`` [m], turned ``rpy`` [rad]."""
        box = Box(size)  # type: ignore[arg-type]
        return self.add(Obstacle(name, box, Pose.from_xyz_rpy(position, rpy)))

    def add_sphere(self, name: str, radius: float, position: ArrayLike) -> Obstacle:
        """Add a sphere of ``radius`` [m] centred at ``position`` [m]."""
        return self.add(Obstacle(name, Sphere(radius), Pose.from_xyz_rpy(position)))

    def add_cylinder(
        self, name: str, radius: float, length: float, position: ArrayLike, rpy: ArrayLike = _ZERO3
    ) -> Obstacle:
        """Add a cylinder (axis = local z) of ``radius`` and full ``length`` [m]."""
        return self.add(Obstacle(name, Cylinder(radius, length), Pose.from_xyz_rpy(position, rpy)))

    def add_capsule(
        self, name: str, radius: float, length: float, position: ArrayLike, rpy: ArrayLike = _ZERO3
    ) -> Obstacle:
        """Add a capsule: segment of ``length`` [m] along local z plus caps of ``radius`` [m]."""
        return self.add(Obstacle(name, Capsule(radius, length), Pose.from_xyz_rpy(position, rpy)))

    def remove(self, name: str) -> Obstacle:
        """Remove and return the obstacle ``name``; UnknownNameError if there is none."""
        obstacle = self[name]
        del self._obstacles[name]
        self._revision += 1
        return obstacle

    def __getitem__(self, name: str) -> Obstacle:
        try:
            return self._obstacles[name]
        except KeyError:
            raise UnknownNameError("obstacle", name, self.names) from None

    def __contains__(self, name: object) -> bool:
        return name in self._obstacles

    def __iter__(self) -> Iterator[Obstacle]:
        return iter(tuple(self._obstacles.values()))

    def __len__(self) -> int:
        return len(self._obstacles)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scene):
            return NotImplemented
        return self.name == other.name and list(self) == list(other)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"Scene({self.name!r}, obstacles={list(self.names)})"

    def copy(self) -> Scene:
        """An independent copy (obstacles are immutable, so they are shared)."""
        return Scene(self, name=self.name)

    def translated(self, offset: ArrayLike) -> Scene:
        """A new scene with every obstacle moved by ``offset`` [m], shape (3,)."""
        moved = (Obstacle(o.name, o.shape, o.pose.translated(offset)) for o in self)
        return Scene(moved, name=self.name)

    @classmethod
    def from_file(cls, path: PathLike) -> Scene:
        """Read a scene file: ``.toml`` (own format) or ``.yaml``/``.yml`` (MoveIt)."""
        p = Path(path)
        if p.suffix.lower() == ".toml":
            data = read_toml(p, what="scene file", error=SceneError)
            return cls.from_dict(data, base_dir=p.parent, source=f"scene file {p}")
        if p.suffix.lower() in (".yaml", ".yml"):
            return cls.from_moveit_yaml(p)
        msg = f"scene file {p}: unsupported suffix {p.suffix!r}; supported: .toml, .yaml, .yml"
        raise SceneError(msg, input=str(p), value=p.suffix)

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], *, base_dir: PathLike | None = None, source: str = "scene"
    ) -> Scene:
        """Build a scene from the parsed own format (see the module docstring).

        Args:
            data: the parsed TOML table.
            base_dir: folder relative mesh paths start from (default: the working directory).
            source: what error messages call the input (e.g. ``scene file x.toml``).
        """
        with _context(source):
            if not isinstance(data, Mapping):
                raise SceneError(f"expected a table, got {type(data).__name__}")
            _no_extra(data, ("name", "obstacle"))
            entries = data.get("obstacle", [])
            if not isinstance(entries, list):
                raise SceneError("'obstacle' must be an array of tables", input="obstacle")
            scene = cls(name=data.get("name", "scene"))
        for i, entry in enumerate(entries):
            named = isinstance(entry, Mapping) and isinstance(entry.get("name"), str)
            with _context(f"{source}: obstacle " + (repr(entry["name"]) if named else f"#{i}")):
                scene.add(_obstacle_from_entry(entry, Path(base_dir or ".")))
        return scene

    def to_dict(self, *, base_dir: PathLike | None = None) -> dict[str, Any]:
        """The own format as plain data; mesh paths are written relative to ``base_dir``."""
        return {"name": self.name, "obstacle": [_obstacle_to_entry(o, base_dir) for o in self]}

    def to_file(self, path: PathLike) -> None:
        """Write the own TOML format atomically: on any failure an existing file is untouched."""
        p = Path(path)
        if p.suffix.lower() != ".toml":
            msg = f"scene file {p}: can only write the .toml format, got suffix {p.suffix!r}"
            raise SceneError(msg, input=str(p), value=p.suffix)
        try:
            atomic_write_text(p, tomli_w.dumps(self.to_dict(base_dir=p.parent)))
        except (OSError, TypeError, ValueError) as exc:
            raise SceneError(f"cannot write scene file {p}: {exc}", input=str(p)) from exc

    @classmethod
    def from_moveit_yaml(cls, path: PathLike) -> Scene:
        """Read a MoveIt ``PlanningScene`` (or ``collision_objects``) YAML file.

        Numbers and booleans are read as YAML 1.2 (MoveIt's yaml-cpp) reads them: ``1e-1`` is
        0.1, ``yes``/``no`` are strings; a key given twice in a mapping is an error.
        """
        p = Path(path)
        if not p.is_file():
            raise SceneError(f"scene file {p} does not exist", input=str(p))
        try:
            data = yaml.load(p.read_text(encoding="utf-8"), Loader=_Yaml12Loader)
        except (yaml.YAMLError, UnicodeDecodeError, RecursionError) as exc:
            raise SceneError(f"scene file {p} is not valid YAML: {exc}", input=str(p)) from exc
        except OSError as exc:
            raise SceneError(f"scene file {p} cannot be read: {exc}", input=str(p)) from exc
        return cls.from_moveit_dict(data, source=f"scene file {p}", name=p.stem)

    @classmethod
    def from_moveit_dict(
        cls, data: Mapping[str, Any], *, source: str = "MoveIt scene", name: str | None = None
    ) -> Scene:
        """Build a scene from a parsed MoveIt ``PlanningScene`` or ``{collision_objects: [...]}``.

        Each collision object has an ``id``, an optional object ``pose`` and ``primitives``
        (``type`` box | sphere | cylinder, or SolidPrimitive's 1 | 2 | 3; ``dimensions`` BOX
        ``[x, y, z]``, SPHERE ``[radius]``, CYLINDER ``[height, radius]``) placed by
        ``primitive_poses`` relative to the object pose. One primitive gives the obstacle
        ``{id}``, several give ``{id}/0``, ``{id}/1``, ... ``operation`` ADD (0, default) adds;
        REMOVE (1) removes what an earlier entry with that id added, else is ignored.
        ``header.frame_id`` is not resolved: poses are taken in the scene's world frame.
        Cones, prisms, meshes, planes and APPEND/MOVE raise SceneError (unsupported).

        Args:
            data: the parsed YAML.
            source: what error messages call the input.
            name: the scene's name if ``data`` has none (default ``"scene"``).
        """
        with _context(source):
            if not isinstance(data, Mapping):
                raise SceneError(f"expected a mapping at the top level, got {type(data).__name__}")
            world = data.get("world", data)
            objects = world.get("collision_objects") if isinstance(world, Mapping) else None
            if not isinstance(objects, list):
                raise SceneError("expected a 'world.collision_objects' or 'collision_objects' list")
            given = data.get("name")
            scene = cls(name=name or "scene" if given in (None, "") else given)
        for i, obj in enumerate(objects):
            named = isinstance(obj, Mapping) and isinstance(obj.get("id"), str)
            with _context(f"{source}: collision object " + (repr(obj["id"]) if named else f"#{i}")):
                _apply_moveit_object(scene, obj)
        return scene


# ------------------------------------------------------------------------- format helpers


def _no_extra(entry: Mapping[str, Any], allowed: Iterable[str]) -> None:
    extra = sorted(set(entry) - set(allowed))
    if extra:
        msg = f"unknown keys {extra}; allowed: {', '.join(sorted(allowed))}"
        raise SceneError(msg, input=extra[0], value=extra)


def _obstacle_from_entry(entry: Any, base_dir: Path) -> Obstacle:
    if not isinstance(entry, Mapping):
        raise SceneError(f"must be a table, got {entry!r}", value=entry)
    kind = entry.get("type")
    if not isinstance(kind, str) or kind not in _SHAPES:
        msg = f"unknown type {kind!r}; valid types are: {', '.join(_SHAPES)}"
        raise SceneError(msg, input="type", value=kind)
    keys = _SHAPE_KEYS[kind]
    _no_extra(entry, ("name", "type", "position", "rpy_deg", "quat_xyzw", *keys))
    for key in (k for k in keys if k not in entry and k != "scale"):
        raise SceneError(f"{kind} needs key {key!r}", input=key)
    if kind == "mesh":
        path = entry["path"]
        path = str(base_dir / path) if isinstance(path, str) else path
        shape: Shape = Mesh(path, entry.get("scale", (1.0, 1.0, 1.0)))
    else:
        shape = _SHAPES[kind](*(entry[k] for k in keys))
    position = entry.get("position", _ZERO3)
    if "rpy_deg" in entry and "quat_xyzw" in entry:
        raise SceneError("give either rpy_deg or quat_xyzw, not both", input="rpy_deg")
    if "quat_xyzw" in entry:
        pose = Pose.from_xyz_quat(position, entry["quat_xyzw"])
    else:
        rpy_deg = _numbers(entry.get("rpy_deg", _ZERO3), 3, "rpy_deg")
        pose = Pose.from_xyz_rpy(position, np.deg2rad(rpy_deg))
    return Obstacle(entry.get("name"), shape, pose)  # type: ignore[arg-type]


def _obstacle_to_entry(o: Obstacle, base_dir: PathLike | None) -> dict[str, Any]:
    kind = next(k for k, t in _SHAPES.items() if type(o.shape) is t)
    entry: dict[str, Any] = {"name": o.name, "type": kind}
    for key in _SHAPE_KEYS[kind]:
        value = getattr(o.shape, key)
        entry[key] = list(value) if isinstance(value, tuple) else value
    if isinstance(o.shape, Mesh):
        start = Path(base_dir or ".").resolve()
        entry["path"] = Path(os.path.relpath(o.shape.path, start)).as_posix()
    entry["position"] = o.pose.position.tolist()
    if not np.array_equal(o.pose.rotation, np.eye(3)):
        entry["quat_xyzw"] = o.pose.quat_xyzw().tolist()
    return entry


_PRIMITIVES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone", 5: "prism"}
_OPERATIONS = {0: "add", 1: "remove", 2: "append", 3: "move"}


def _enum(raw: Any, codes: Mapping[int, str], what: str) -> str | None:
    """A MoveIt enum given as its number or (any case) its name -> the name; None if neither.

    A boolean is refused: ``True == 1`` in Python, so ``type: true`` would read as a box.
    """
    if isinstance(raw, bool):
        msg = f"{what} must be a name or a number, got the boolean {raw!r}"
        raise SceneError(msg, input=what, value=raw)
    if isinstance(raw, int):
        return codes.get(raw)
    return raw.lower() if isinstance(raw, str) else None


def _moveit_pose(d: Any, what: str) -> Pose:
    """A geometry_msgs/Pose dict ``{position: {x,y,z}, orientation: {x,y,z,w}}`` as a Pose."""
    if d is None:
        return Pose()
    pos, ori = (d.get("position"), d.get("orientation")) if isinstance(d, Mapping) else (d, d)
    try:
        xyz = [pos[k] for k in "xyz"] if pos is not None else _ZERO3
        quat = [ori[k] for k in "xyzw"] if ori is not None else (0.0, 0.0, 0.0, 1.0)
    except (TypeError, KeyError, IndexError) as exc:
        msg = f"{what} must be {{position: {{x, y, z}}, orientation: {{x, y, z, w}}}}, got {d!r}"
        raise SceneError(msg, input=what, value=d) from exc
    with _context(what):
        return Pose.from_xyz_quat(xyz, quat)


def _moveit_shape(prim: Any) -> Shape:
    if not isinstance(prim, Mapping):
        raise SceneError(f"must be a mapping with type and dimensions, got {prim!r}", value=prim)
    raw, dims = prim.get("type"), prim.get("dimensions")
    kind = _enum(raw, _PRIMITIVES, "type")
    if kind == "box":
        size = _numbers(dims, 3, "box dimensions [x, y, z]", positive=True)
        return Box(size)  # type: ignore[arg-type]
    if kind == "sphere":
        return Sphere(_numbers(dims, 1, "sphere dimensions [radius]", positive=True)[0])
    if kind == "cylinder":
        height, radius = _numbers(dims, 2, "cylinder dimensions [height, radius]", positive=True)
        return Cylinder(radius=radius, length=height)
    if kind in ("cone", "prism"):
        msg = f"{kind} primitives are not supported (reftraj has no such shape); use a box or mesh"
    else:
        msg = f"unknown primitive type {raw!r}; valid: box (1), sphere (2), cylinder (3)"
    raise SceneError(msg, input="type", value=raw)


def _apply_moveit_object(scene: Scene, obj: Any) -> None:
    if not isinstance(obj, Mapping):
        raise SceneError(f"must be a mapping, got {obj!r}", value=obj)
    oid = _check_name(obj.get("id"), "id")
    raw_op = obj.get("operation", 0)
    op = _enum(raw_op, _OPERATIONS, "operation")
    if op == "remove":
        for name in [n for n in scene.names if n == oid or n.startswith(f"{oid}/")]:
            scene.remove(name)
        return
    if op != "add":
        msg = f"operation {raw_op!r} is not supported; only ADD (0) and REMOVE (1)"
        raise SceneError(msg, input="operation", value=raw_op)
    for key in ("meshes", "planes"):
        if obj.get(key):
            msg = f"{key} in MoveIt YAML are not supported; convert them to primitives"
            raise SceneError(msg, input=key)
    prims = obj.get("primitives")
    if not isinstance(prims, list) or not prims:
        raise SceneError(
            f"needs a non-empty 'primitives' list, got {shown(prims)}", input="primitives"
        )
    poses = obj.get("primitive_poses")
    poses = [None] * len(prims) if poses is None else poses
    if not isinstance(poses, list):
        msg = f"'primitive_poses' must be a list, got {shown(poses)}"
        raise SceneError(msg, input="primitive_poses", value=poses)
    if len(poses) != len(prims):
        msg = f"has {len(prims)} primitives but {len(poses)} primitive_poses"
        raise SceneError(msg, input="primitive_poses", value=len(poses))
    base = _moveit_pose(obj.get("pose"), "pose")
    for k, (prim, pose) in enumerate(zip(prims, poses, strict=True)):
        with _context(f"primitive {k}"):
            shape = _moveit_shape(prim)
        name = oid if len(prims) == 1 else f"{oid}/{k}"
        scene.add(Obstacle(name, shape, base * _moveit_pose(pose, f"primitive_poses[{k}]")))
