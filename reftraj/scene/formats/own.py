"""The own scene format (TOML): read and write.

An array of ``[[obstacle]]`` tables; unknown keys are errors::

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
    type = "mesh"                 # mesh: a path relative to this file, file:///abs/x.stl or
    path = "meshes/bracket.stl"   # package://pkg/x.stl (searched in package_dirs)
    scale = [0.001, 0.001, 0.001] # optional
    [[obstacle]]
    name = "wedge"
    type = "mesh"                 # or the triangles inline
    vertices = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]]
    triangles = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]

:meth:`reftraj.scene.Scene.to_file` writes ``position`` and ``quat_xyzw`` (omitted for the
identity) at full float precision, so a written scene reads back equal to within 1e-12; a mesh
file's path is written relative to the scene file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import tomli_w

from reftraj._io import read_toml
from reftraj.errors import SceneError
from reftraj.scene.formats._common import (
    check_package_dirs,
    mesh_from_entry,
    no_extra,
    relative_path,
)
from reftraj.scene.shapes import SHAPE_KEYS, SHAPE_TYPES, Mesh, Obstacle, Pose, Shape
from reftraj.scene.values import ZERO3, PathLike, error_context, numbers

if TYPE_CHECKING:
    from reftraj.scene.scene import Scene

_POSE_KEYS = ("name", "type", "position", "rpy_deg", "quat_xyzw")
_MESH_KEYS = ("path", "scale", "vertices", "triangles")


def obstacle_from_entry(
    entry: Any, base_dir: Path, package_dirs: Sequence[PathLike] = ()
) -> Obstacle:
    """One ``[[obstacle]]`` table as an Obstacle; SceneError naming the key that is wrong."""
    if not isinstance(entry, Mapping):
        raise SceneError(f"must be a table, got {entry!r}", value=entry)
    kind = entry.get("type")
    if not isinstance(kind, str) or kind not in SHAPE_TYPES:
        msg = f"unknown type {kind!r}; valid types are: {', '.join(SHAPE_TYPES)}"
        raise SceneError(msg, input="type", value=kind)
    if kind == "mesh":
        no_extra(entry, (*_POSE_KEYS, *_MESH_KEYS))
        shape: Shape = mesh_from_entry(entry, "path", base_dir, package_dirs)
    else:
        keys = SHAPE_KEYS[kind]
        no_extra(entry, (*_POSE_KEYS, *keys))
        for key in (k for k in keys if k not in entry):
            raise SceneError(f"{kind} needs key {key!r}", input=key)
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


def obstacle_to_entry(o: Obstacle, base_dir: PathLike | None) -> dict[str, Any]:
    """The ``[[obstacle]]`` table of ``o``; a mesh file's path relative to ``base_dir``."""
    kind = next(k for k, t in SHAPE_TYPES.items() if type(o.shape) is t)
    entry: dict[str, Any] = {"name": o.name, "type": kind}
    if isinstance(o.shape, Mesh):
        if o.shape.path is not None:
            entry["path"] = relative_path(o.shape.path, base_dir)
        else:
            entry["vertices"] = [list(v) for v in o.shape.vertices or ()]
            entry["triangles"] = [list(t) for t in o.shape.triangles or ()]
        if o.shape.scale != (1.0, 1.0, 1.0):
            entry["scale"] = list(o.shape.scale)
    else:
        for key in SHAPE_KEYS[kind]:
            value = getattr(o.shape, key)
            entry[key] = list(value) if isinstance(value, tuple) else value
    entry["position"] = o.pose.position.tolist()
    if not np.array_equal(o.pose.rotation, np.eye(3)):
        entry["quat_xyzw"] = o.pose.quat_xyzw().tolist()
    return entry


def scene_from_dict(
    cls: type[Scene],
    data: Mapping[str, Any],
    *,
    base_dir: PathLike | None,
    source: str,
    package_dirs: Sequence[PathLike] = (),
) -> Scene:
    """Build a ``cls`` scene from the parsed own format; see :meth:`Scene.from_dict`."""
    with error_context(source):
        if not isinstance(data, Mapping):
            raise SceneError(f"expected a table, got {type(data).__name__}")
        package_dirs = check_package_dirs(package_dirs)
        no_extra(data, ("name", "obstacle"))
        entries = data.get("obstacle", [])
        if not isinstance(entries, list):
            raise SceneError("'obstacle' must be an array of tables", input="obstacle")
        scene = cls(name=data.get("name", "scene"))
    for i, entry in enumerate(entries):
        named = isinstance(entry, Mapping) and isinstance(entry.get("name"), str)
        with error_context(f"{source}: obstacle " + (repr(entry["name"]) if named else f"#{i}")):
            scene.add(obstacle_from_entry(entry, Path(base_dir or "."), package_dirs))
    return scene


def scene_to_dict(scene: Scene, *, base_dir: PathLike | None) -> dict[str, Any]:
    """The own format as plain data; mesh paths are written relative to ``base_dir``."""
    return {"name": scene.name, "obstacle": [obstacle_to_entry(o, base_dir) for o in scene]}


def read_toml_scene(cls: type[Scene], path: Path, package_dirs: Sequence[PathLike]) -> Scene:
    """Read the own format from ``path``; mesh paths relative to its folder."""
    data = read_toml(path, what="scene file", error=SceneError)
    return cls.from_dict(
        data, base_dir=path.parent, source=f"scene file {path}", package_dirs=package_dirs
    )


def toml_text(scene: Scene, path: Path) -> str:
    """The own format of ``scene`` as TOML text for the file ``path``."""
    return tomli_w.dumps(scene.to_dict(base_dir=path.parent))
