"""Scene files in and out: the own TOML format and MoveIt's PlanningScene YAML.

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

:meth:`reftraj.scene.Scene.to_file` writes ``position`` and ``quat_xyzw`` (omitted for the
identity) at full float precision, so a written scene reads back equal to within 1e-12.

MoveIt format (YAML, ``.yaml``/``.yml``): a ``moveit_msgs/PlanningScene`` with
``world: {collision_objects: [...]}``, or ``collision_objects`` at the top level; see
:meth:`reftraj.scene.Scene.from_moveit_dict`.
"""

from __future__ import annotations

import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import tomli_w
import yaml

from reftraj._io import atomic_write_text, read_toml
from reftraj.errors import SceneError
from reftraj.limits import shown
from reftraj.scene.shapes import (
    SHAPE_KEYS,
    SHAPE_TYPES,
    Box,
    Cylinder,
    Mesh,
    Obstacle,
    Pose,
    Shape,
    Sphere,
)

if TYPE_CHECKING:
    from reftraj.scene.scene import Scene
from reftraj.scene.values import YAML12_FLOAT, ZERO3, PathLike, check_name, error_context, numbers

# ------------------------------------------------------------------------------------- YAML

_INT, _FLOAT, _BOOL = (f"tag:yaml.org,2002:{t}" for t in ("int", "float", "bool"))
# PyYAML matches a resolver at the start only: each pattern is anchored at the end.
_YAML_INT = re.compile(r"(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")


class _Yaml12Loader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with the YAML 1.2 core schema's numbers and booleans.

    As MoveIt's yaml-cpp reads them: ``1e-1`` is a float (YAML 1.1 makes it a string), ``010`` is
    ten (not octal eight), ``yes``/``no``/``on``/``off`` are strings; a key given twice in a mapping
    is an error (PyYAML keeps the last one silently).
    """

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
_Yaml12Loader.add_implicit_resolver(_FLOAT, YAML12_FLOAT, list("-+0123456789."))
_Yaml12Loader.add_constructor(_INT, _yaml12_int)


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
    if not isinstance(kind, str) or kind not in SHAPE_TYPES:
        msg = f"unknown type {kind!r}; valid types are: {', '.join(SHAPE_TYPES)}"
        raise SceneError(msg, input="type", value=kind)
    keys = SHAPE_KEYS[kind]
    _no_extra(entry, ("name", "type", "position", "rpy_deg", "quat_xyzw", *keys))
    for key in (k for k in keys if k not in entry and k != "scale"):
        raise SceneError(f"{kind} needs key {key!r}", input=key)
    if kind == "mesh":
        path = entry["path"]
        path = str(base_dir / path) if isinstance(path, str) else path
        shape: Shape = Mesh(path, entry.get("scale", (1.0, 1.0, 1.0)))
    else:
        shape = SHAPE_TYPES[kind](*(entry[k] for k in keys))
    position = entry.get("position", ZERO3)
    if "rpy_deg" in entry and "quat_xyzw" in entry:
        raise SceneError("give either rpy_deg or quat_xyzw, not both", input="rpy_deg")
    if "quat_xyzw" in entry:
        pose = Pose.from_xyz_quat(position, entry["quat_xyzw"])
    else:
        rpy_deg = numbers(entry.get("rpy_deg", ZERO3), 3, "rpy_deg")
        pose = Pose.from_xyz_rpy(position, np.deg2rad(rpy_deg))
    return Obstacle(entry.get("name"), shape, pose)  # type: ignore[arg-type]


def _obstacle_to_entry(o: Obstacle, base_dir: PathLike | None) -> dict[str, Any]:
    kind = next(k for k, t in SHAPE_TYPES.items() if type(o.shape) is t)
    entry: dict[str, Any] = {"name": o.name, "type": kind}
    for key in SHAPE_KEYS[kind]:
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
        xyz = [pos[k] for k in "xyz"] if pos is not None else ZERO3
        quat = [ori[k] for k in "xyzw"] if ori is not None else (0.0, 0.0, 0.0, 1.0)
    except (TypeError, KeyError, IndexError) as exc:
        msg = f"{what} must be {{position: {{x, y, z}}, orientation: {{x, y, z, w}}}}, got {d!r}"
        raise SceneError(msg, input=what, value=d) from exc
    with error_context(what):
        return Pose.from_xyz_quat(xyz, quat)


def _moveit_shape(prim: Any) -> Shape:
    if not isinstance(prim, Mapping):
        raise SceneError(f"must be a mapping with type and dimensions, got {prim!r}", value=prim)
    raw, dims = prim.get("type"), prim.get("dimensions")
    kind = _enum(raw, _PRIMITIVES, "type")
    if kind == "box":
        size = numbers(dims, 3, "box dimensions [x, y, z]", positive=True)
        return Box(size)  # type: ignore[arg-type]
    if kind == "sphere":
        return Sphere(numbers(dims, 1, "sphere dimensions [radius]", positive=True)[0])
    if kind == "cylinder":
        height, radius = numbers(dims, 2, "cylinder dimensions [height, radius]", positive=True)
        return Cylinder(radius=radius, length=height)
    if kind in ("cone", "prism"):
        msg = f"{kind} primitives are not supported (reftraj has no such shape); use a box or mesh"
    else:
        msg = f"unknown primitive type {raw!r}; valid: box (1), sphere (2), cylinder (3)"
    raise SceneError(msg, input="type", value=raw)


def _apply_moveit_object(scene: Scene, obj: Any) -> None:
    if not isinstance(obj, Mapping):
        raise SceneError(f"must be a mapping, got {obj!r}", value=obj)
    oid = check_name(obj.get("id"), "id")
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
        with error_context(f"primitive {k}"):
            shape = _moveit_shape(prim)
        name = oid if len(prims) == 1 else f"{oid}/{k}"
        scene.add(Obstacle(name, shape, base * _moveit_pose(pose, f"primitive_poses[{k}]")))


# ------------------------------------------------------------------------------ read / write


def read_scene_file(cls: type[Scene], path: PathLike) -> Scene:
    """Read a scene file as ``cls``: ``.toml`` (own format) or ``.yaml``/``.yml`` (MoveIt)."""
    p = Path(path)
    if p.suffix.lower() == ".toml":
        data = read_toml(p, what="scene file", error=SceneError)
        return cls.from_dict(data, base_dir=p.parent, source=f"scene file {p}")
    if p.suffix.lower() in (".yaml", ".yml"):
        return cls.from_moveit_yaml(p)
    msg = f"scene file {p}: unsupported suffix {p.suffix!r}; supported: .toml, .yaml, .yml"
    raise SceneError(msg, input=str(p), value=p.suffix)


def scene_from_dict(
    cls: type[Scene], data: Mapping[str, Any], *, base_dir: PathLike | None, source: str
) -> Scene:
    """Build a ``cls`` scene from the parsed own format; see :meth:`Scene.from_dict`."""
    with error_context(source):
        if not isinstance(data, Mapping):
            raise SceneError(f"expected a table, got {type(data).__name__}")
        _no_extra(data, ("name", "obstacle"))
        entries = data.get("obstacle", [])
        if not isinstance(entries, list):
            raise SceneError("'obstacle' must be an array of tables", input="obstacle")
        scene = cls(name=data.get("name", "scene"))
    for i, entry in enumerate(entries):
        named = isinstance(entry, Mapping) and isinstance(entry.get("name"), str)
        with error_context(f"{source}: obstacle " + (repr(entry["name"]) if named else f"#{i}")):
            scene.add(_obstacle_from_entry(entry, Path(base_dir or ".")))
    return scene


def scene_to_dict(scene: Scene, *, base_dir: PathLike | None) -> dict[str, Any]:
    """The own format as plain data; mesh paths are written relative to ``base_dir``."""
    return {"name": scene.name, "obstacle": [_obstacle_to_entry(o, base_dir) for o in scene]}


def write_scene_file(scene: Scene, path: PathLike) -> None:
    """Write ``scene.to_dict()`` as TOML atomically: on failure an existing file is untouched."""
    p = Path(path)
    if p.suffix.lower() != ".toml":
        msg = f"scene file {p}: can only write the .toml format, got suffix {p.suffix!r}"
        raise SceneError(msg, input=str(p), value=p.suffix)
    try:
        atomic_write_text(p, tomli_w.dumps(scene.to_dict(base_dir=p.parent)))
    except (OSError, TypeError, ValueError) as exc:
        raise SceneError(f"cannot write scene file {p}: {exc}", input=str(p)) from exc


def read_moveit_yaml(cls: type[Scene], path: PathLike) -> Scene:
    """Read a MoveIt ``PlanningScene`` (or ``collision_objects``) YAML file, YAML 1.2 numbers."""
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


def scene_from_moveit_dict(
    cls: type[Scene], data: Mapping[str, Any], *, source: str, name: str | None
) -> Scene:
    """Build a ``cls`` scene from a parsed MoveIt scene; see :meth:`Scene.from_moveit_dict`."""
    with error_context(source):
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
        with error_context(
            f"{source}: collision object " + (repr(obj["id"]) if named else f"#{i}")
        ):
            _apply_moveit_object(scene, obj)
    return scene
