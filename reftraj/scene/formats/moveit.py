"""MoveIt's ``PlanningScene`` as YAML: read and write.

Read: a ``moveit_msgs/PlanningScene`` with ``world: {collision_objects: [...]}``, or
``collision_objects`` at the top level. Each collision object has an ``id``, an optional
``header.frame_id``, an optional object ``pose``, and shapes placed relative to it:
``primitives`` with ``primitive_poses`` and ``meshes`` with ``mesh_poses`` (an absent pose list
is the identity for every shape).

- Poses in either style: ``{position: {x: .., y: .., z: ..}, orientation: {x: .., y: .., z: ..,
  w: ..}}`` (MoveIt's message YAML) or ``{position: [x, y, z], orientation: [x, y, z, w]}``
  (robowflex / MotionBenchMaker); a missing position is the origin, a missing orientation the
  identity, a key missing from a map 0 (as in a ROS message: ``orientation: {w: 1}``).
  Quaternions must have norm 1 within 1e-3 (MoveIt normalises silently; in a file a norm far
  from 1 is a typo).
- ``header.frame_id`` names the frame the object pose is given in: ``""`` (or no header) and
  ``world`` are the scene's own frame; other frames come from the ``frames`` argument
  (name -> :class:`~reftraj.scene.Pose` of that frame in the scene frame); a leading ``/`` is
  dropped as MoveIt does; an unknown frame is a SceneError listing the known ones.
- Primitives: ``type`` box | sphere | cylinder (or SolidPrimitive's 1 | 2 | 3) with
  ``dimensions`` BOX ``[x, y, z]``, SPHERE ``[radius]``, CYLINDER ``[height, radius]``.
- Meshes: ``shape_msgs/Mesh`` triangles inline, ``vertices`` (``[{x, y, z}, ...]`` or
  ``[[x, y, z], ...]``) and ``triangles`` (``[{vertex_indices: [i, j, k]}, ...]`` or
  ``[[i, j, k], ...]``); or, as robowflex writes them, ``resource`` (``package://pkg/x.stl``
  searched in ``package_dirs``, ``file:///abs/x.stl``, or a path relative to the scene file)
  with an optional scale ``dimensions: [sx, sy, sz]`` (``scale`` is read too).
- One shape gives the obstacle ``{id}``; several give ``{id}/0``, ``{id}/1``, ... (primitives
  first, then meshes, as MoveIt orders them). ``operation`` ADD (0, default) adds; REMOVE (1)
  removes what an earlier entry with that id added, else is ignored, and with ``id: ""`` removes
  every object so far (as MoveIt does). Cones, prisms, planes and
  APPEND/MOVE raise SceneError (unsupported).

Write (:meth:`~reftraj.scene.Scene.to_moveit_yaml`): one collision object per obstacle in
``header.frame_id`` ``world`` (or the ``frame_id`` given), each shape placed by its
``primitive_poses`` / ``mesh_poses`` entry and no object ``pose`` (robowflex and MoveIt before
1.1 do not read one; MoveIt since then takes a single shape's pose as the object's). Map style
writes MoveIt's message YAML (primitive ``type`` as SolidPrimitive's number, 1 | 2 | 3), list
style robowflex's (``type`` as its name, box | sphere | cylinder: robowflex reads a number as a
box). A capsule, which MoveIt has no primitive for, is written as one object of three
primitives (its cylinder and a sphere at each end of the segment) and reads back as those three
shapes ``{name}/0``, ``{name}/1``, ``{name}/2``. A mesh file is written as robowflex's
``resource`` (a path relative to the YAML file: robowflex itself needs ``package://`` or
``file://``, which reftraj reads) and ``dimensions`` (the scale); with ``inline_meshes=True``
(and always for an inline mesh) its scaled triangles are written as a plain
``shape_msgs/Mesh``, which MoveIt itself reads.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from reftraj.errors import SceneError
from reftraj.limits import shown
from reftraj.scene.formats._common import (
    check_frames,
    check_package_dirs,
    enum_name,
    frame_pose,
    mesh_from_entry,
    no_extra,
    part_name,
    primitive_parts,
    relative_path,
    unit_pose,
)
from reftraj.scene.formats._yaml import dump_yaml12, read_yaml12
from reftraj.scene.shapes import Box, Cylinder, Mesh, Obstacle, Pose, Shape, Sphere
from reftraj.scene.values import ZERO3, PathLike, check_name, error_context, numbers

if TYPE_CHECKING:
    from reftraj.scene.scene import Scene

#: How poses are written: ``{x: .., y: ..}`` maps (MoveIt) or ``[x, y, z]`` lists (robowflex).
PoseStyle = Literal["map", "list"]
POSE_STYLES: tuple[str, ...] = ("map", "list")

_PRIMITIVES = {1: "box", 2: "sphere", 3: "cylinder", 4: "cone", 5: "prism"}
_OPERATIONS = {0: "add", 1: "remove", 2: "append", 3: "move"}
_IDENTITY_QUAT = (0.0, 0.0, 0.0, 1.0)


# ------------------------------------------------------------------------------------ read


def _components(value: Any, keys: str, what: str) -> Any:
    """``value`` as a list of ``len(keys)`` entries: from a ``{x: ..}`` map or a list.

    A key missing from a map is 0, as in a ROS message (``orientation: {w: 1}``); a key that is
    not one of ``keys`` is an error (a misspelt ``Z`` is not silently 0).
    """
    if isinstance(value, Mapping):
        no_extra(value, keys)
        return [value.get(k, 0.0) for k in keys]
    if isinstance(value, (list, tuple)):
        return value
    msg = f"{what} must be {{{', '.join(keys)}}} or [{', '.join(keys)}], got {shown(value)}"
    raise SceneError(msg, input=what, value=value)


def moveit_pose(d: Any, what: str) -> Pose:
    """A ``geometry_msgs/Pose`` in either style as a Pose; SceneError naming ``what``."""
    if d is None:
        return Pose()
    if not isinstance(d, Mapping):
        msg = (
            f"{what} must be {{position: {{x, y, z}} or [x, y, z], orientation: {{x, y, z, w}}"
            f" or [x, y, z, w]}}, got {shown(d)}"
        )
        raise SceneError(msg, input=what, value=d)
    with error_context(what):
        no_extra(d, ("position", "orientation"))
        pos, ori = d.get("position"), d.get("orientation")
        xyz = ZERO3 if pos is None else _components(pos, "xyz", "position")
        quat = _IDENTITY_QUAT if ori is None else _components(ori, "xyzw", "orientation")
        numbers(xyz, 3, "position")
        return unit_pose(xyz, quat)


def _primitive(prim: Any) -> Shape:
    if not isinstance(prim, Mapping):
        raise SceneError(f"must be a mapping with type and dimensions, got {prim!r}", value=prim)
    raw, dims = prim.get("type"), prim.get("dimensions")
    kind = enum_name(raw, _PRIMITIVES, "type")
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


def _mesh(mesh: Any, base_dir: Path, package_dirs: Sequence[PathLike]) -> Mesh:
    if not isinstance(mesh, Mapping):
        msg = f"must be a mapping with vertices and triangles (or resource), got {shown(mesh)}"
        raise SceneError(msg, value=mesh)
    no_extra(mesh, ("vertices", "triangles", "resource", "dimensions", "scale"))
    if "dimensions" in mesh:  # robowflex's name for the scale
        if "scale" in mesh:
            raise SceneError("give either dimensions or scale (the same), not both", input="scale")
        mesh = {("scale" if k == "dimensions" else k): v for k, v in mesh.items()}
    return mesh_from_entry(
        mesh,
        "resource",
        base_dir,
        package_dirs,
        vertex=lambda v, k: _components(v, "xyz", f"vertices[{k}]"),
        triangle=lambda t: t.get("vertex_indices") if isinstance(t, Mapping) else t,
    )


def _shape_list(obj: Mapping[str, Any], key: str, poses_key: str) -> tuple[list[Any], list[Any]]:
    shapes = obj.get(key)
    shapes = [] if shapes is None else shapes
    if not isinstance(shapes, list):
        msg = f"needs a non-empty '{key}' list, got {shown(shapes)}"
        raise SceneError(msg, input=key, value=shapes)
    poses = obj.get(poses_key)
    poses = [None] * len(shapes) if poses is None else poses
    if not isinstance(poses, list):
        msg = f"'{poses_key}' must be a list, got {shown(poses)}"
        raise SceneError(msg, input=poses_key, value=poses)
    if len(poses) != len(shapes):
        msg = f"has {len(shapes)} {key} but {len(poses)} {poses_key}"
        raise SceneError(msg, input=poses_key, value=len(poses))
    return shapes, poses


def _apply_object(
    scene: Scene,
    obj: Any,
    frames: Mapping[str, Pose],
    base_dir: Path,
    package_dirs: Sequence[PathLike],
) -> None:
    if not isinstance(obj, Mapping):
        raise SceneError(f"must be a mapping, got {obj!r}", value=obj)
    raw_op = obj.get("operation", 0)
    op = enum_name(raw_op, _OPERATIONS, "operation")
    if op == "remove" and obj.get("id") == "":  # as MoveIt: every object
        for name in scene.names:
            scene.remove(name)
        return
    oid = check_name(obj.get("id"), "id")
    if op == "remove":
        for name in [n for n in scene.names if n == oid or n.startswith(f"{oid}/")]:
            scene.remove(name)
        return
    if op != "add":
        msg = f"operation {raw_op!r} is not supported; only ADD (0) and REMOVE (1)"
        raise SceneError(msg, input="operation", value=raw_op)
    if obj.get("planes"):
        msg = "planes in MoveIt YAML are not supported; use a thin box"
        raise SceneError(msg, input="planes")
    prims, prim_poses = _shape_list(obj, "primitives", "primitive_poses")
    meshes, mesh_poses = _shape_list(obj, "meshes", "mesh_poses")
    if not prims and not meshes:
        msg = f"needs a non-empty 'primitives' or 'meshes' list, got {shown(obj.get('primitives'))}"
        raise SceneError(msg, input="primitives")
    header = obj.get("header")
    if header is not None and not isinstance(header, Mapping):
        raise SceneError(f"header must be a mapping, got {shown(header)}", input="header")
    frame = frame_pose(None if header is None else header.get("frame_id"), frames)
    base = frame * moveit_pose(obj.get("pose"), "pose")
    placed: list[tuple[Shape, Pose]] = []
    for k, (prim, pose) in enumerate(zip(prims, prim_poses, strict=True)):
        with error_context(f"primitives[{k}]"):
            shape = _primitive(prim)
        placed.append((shape, moveit_pose(pose, f"primitive_poses[{k}]")))
    for k, (mesh, pose) in enumerate(zip(meshes, mesh_poses, strict=True)):
        with error_context(f"meshes[{k}]"):
            shape = _mesh(mesh, base_dir, package_dirs)
        placed.append((shape, moveit_pose(pose, f"mesh_poses[{k}]")))
    for k, (shape, pose) in enumerate(placed):
        scene.add(Obstacle(part_name(oid, k, len(placed)), shape, base * pose))


def _add_fixed_frames(known: dict[str, Pose], transforms: Any) -> None:
    """Add the frames of ``fixed_frame_transforms`` (``geometry_msgs/TransformStamped``).

    Each ``child_frame_id`` is placed by its ``transform`` (``translation``, ``rotation`` as maps
    or lists) in its ``header.frame_id``, which must be known by then; a frame already known
    (given in ``frames``, or ``""``/``world``) keeps its pose.
    """
    if transforms is None:
        return
    if not isinstance(transforms, list):
        msg = f"fixed_frame_transforms must be a list, got {shown(transforms)}"
        raise SceneError(msg, input="fixed_frame_transforms", value=transforms)
    for k, entry in enumerate(transforms):
        with error_context(f"fixed_frame_transforms[{k}]"):
            if not isinstance(entry, Mapping) or not isinstance(entry.get("transform"), Mapping):
                msg = (
                    f"must be a mapping with header, child_frame_id, transform, got {shown(entry)}"
                )
                raise SceneError(msg, value=entry)
            header = entry.get("header")
            parent = frame_pose(
                header.get("frame_id") if isinstance(header, Mapping) else None, known
            )
            child = check_name(entry.get("child_frame_id"), "child_frame_id").removeprefix("/")
            t = entry["transform"]
            no_extra(t, ("translation", "rotation"))
            xyz = _components(t.get("translation", ZERO3), "xyz", "translation")
            quat = _components(t.get("rotation", _IDENTITY_QUAT), "xyzw", "rotation")
            if child not in known:
                known[child] = parent * unit_pose(xyz, quat)


def scene_from_moveit_dict(
    cls: type[Scene],
    data: Mapping[str, Any],
    *,
    source: str,
    name: str | None,
    base_dir: PathLike | None = None,
    package_dirs: Sequence[PathLike] = (),
    frames: Mapping[str, Pose] | None = None,
) -> Scene:
    """Build a ``cls`` scene from a parsed MoveIt scene; see :meth:`Scene.from_moveit_dict`."""
    with error_context(source):
        known = check_frames(frames)
        package_dirs = check_package_dirs(package_dirs)
        if not isinstance(data, Mapping):
            raise SceneError(f"expected a mapping at the top level, got {type(data).__name__}")
        world = data.get("world", data)
        objects = world.get("collision_objects") if isinstance(world, Mapping) else None
        if not isinstance(objects, list):
            raise SceneError("expected a 'world.collision_objects' or 'collision_objects' list")
        _add_fixed_frames(known, data.get("fixed_frame_transforms"))
        given = data.get("name")
        scene = cls(name=name or "scene" if given in (None, "") else given)
    for i, obj in enumerate(objects):
        named = isinstance(obj, Mapping) and isinstance(obj.get("id"), str)
        with error_context(
            f"{source}: collision object " + (repr(obj["id"]) if named else f"#{i}")
        ):
            _apply_object(scene, obj, known, Path(base_dir or "."), package_dirs)
    return scene


def read_moveit_yaml(
    cls: type[Scene],
    path: PathLike,
    *,
    package_dirs: Sequence[PathLike] = (),
    frames: Mapping[str, Pose] | None = None,
) -> Scene:
    """Read a MoveIt ``PlanningScene`` (or ``collision_objects``) YAML file, YAML 1.2 numbers."""
    p = Path(path)
    data = read_yaml12(p)
    return scene_from_moveit_dict(
        cls,
        data,
        source=f"scene file {p}",
        name=p.stem,
        base_dir=p.parent,
        package_dirs=package_dirs,
        frames=frames,
    )


# ----------------------------------------------------------------------------------- write


def _vector(values: Iterable[float], keys: str, style: PoseStyle) -> Any:
    floats = [float(v) for v in values]
    return floats if style == "list" else dict(zip(keys, floats, strict=True))


def pose_entry(pose: Pose, style: PoseStyle) -> dict[str, Any]:
    """``pose`` as a ``geometry_msgs/Pose`` in the given style."""
    return {
        "position": _vector(pose.position, "xyz", style),
        "orientation": _vector(pose.quat_xyzw(), "xyzw", style),
    }


def _shape_entry(
    shape: Shape, style: PoseStyle, base_dir: PathLike | None, inline: bool
) -> tuple[str, dict[str, Any]]:
    if isinstance(shape, (Box, Sphere, Cylinder)):
        if isinstance(shape, Box):
            kind, dims = "box", list(shape.size)
        elif isinstance(shape, Sphere):
            kind, dims = "sphere", [shape.radius]
        else:
            kind, dims = "cylinder", [shape.length, shape.radius]  # [height, radius]
        code = next(k for k, v in _PRIMITIVES.items() if v == kind)
        return "primitives", {"type": code if style == "map" else kind, "dimensions": dims}
    assert isinstance(shape, Mesh)
    if shape.path is not None and not inline:
        entry: dict[str, Any] = {"resource": relative_path(shape.path, base_dir)}
        if shape.scale != (1.0, 1.0, 1.0):
            entry["dimensions"] = list(shape.scale)
        return "meshes", entry
    vertices, faces = shape.triangle_arrays()
    triangles: list[Any] = faces.tolist()
    if style == "map":
        triangles = [{"vertex_indices": t} for t in triangles]
    return "meshes", {
        "vertices": [_vector(v, "xyz", style) for v in vertices.tolist()],
        "triangles": triangles,
    }


def scene_to_moveit_dict(
    scene: Scene,
    *,
    style: PoseStyle = "map",
    frame_id: str = "world",
    base_dir: PathLike | None = None,
    inline_meshes: bool = False,
) -> dict[str, Any]:
    """``scene`` as a ``moveit_msgs/PlanningScene`` dict; see :meth:`Scene.to_moveit_yaml`."""
    if style not in POSE_STYLES:
        msg = f"style must be one of {', '.join(POSE_STYLES)}, got {style!r}"
        raise SceneError(msg, input="style", value=style)
    if not isinstance(frame_id, str):
        raise SceneError(f"frame_id must be a string, got {frame_id!r}", input="frame_id")
    objects = []
    for o in scene:
        obj: dict[str, Any] = {"header": {"frame_id": frame_id}, "id": o.name}
        for shape, local in primitive_parts(o):
            pose = o.pose * local  # no object pose: robowflex and MoveIt < 1.1 ignore it
            key, entry = _shape_entry(shape, style, base_dir, inline_meshes)
            obj.setdefault(key, []).append(entry)
            poses_key = "primitive_poses" if key == "primitives" else "mesh_poses"
            obj.setdefault(poses_key, []).append(pose_entry(pose, style))
        objects.append(obj)
    return {"name": scene.name, "world": {"collision_objects": objects}}


def moveit_yaml_text(
    scene: Scene, path: Path, *, style: PoseStyle, frame_id: str, inline_meshes: bool
) -> str:
    """The MoveIt YAML text of ``scene`` for the file ``path`` (mesh paths relative to it)."""
    data = scene_to_moveit_dict(
        scene, style=style, frame_id=frame_id, base_dir=path.parent, inline_meshes=inline_meshes
    )
    head = f"# MoveIt PlanningScene written by reftraj ({style} style poses)\n"
    return head + dump_yaml12(data)
