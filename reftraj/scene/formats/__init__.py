"""Scene files in and out, chosen by the file's suffix.

========================  ===============================================  ==============
suffix                    format                                           module
========================  ===============================================  ==============
``.toml``                 the own format                                   :mod:`.own`
``.yaml``, ``.yml``       MoveIt's ``PlanningScene`` YAML (both pose       :mod:`.moveit`
                          styles, ``header.frame_id``, meshes)
``.scene``                MoveIt RViz plugin's text format                 :mod:`.rviz`
========================  ===============================================  ==============

Mesh files are named by a path relative to the scene file, ``file:///abs/x.stl`` or
``package://pkg/x.stl`` (``pkg`` searched in ``package_dirs``, see
:func:`~reftraj.scene.formats._common.resolve_resource`), in the own format and MoveIt YAML; a
``.scene`` file carries its meshes' triangles inline.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from reftraj.errors import SceneError
from reftraj.scene.formats._common import DEFAULT_FRAMES, QUATERNION_TOLERANCE, write_text
from reftraj.scene.formats.moveit import (
    POSE_STYLES,
    PoseStyle,
    moveit_yaml_text,
    read_moveit_yaml,
    scene_from_moveit_dict,
    scene_to_moveit_dict,
)
from reftraj.scene.formats.own import read_toml_scene, scene_from_dict, scene_to_dict, toml_text
from reftraj.scene.formats.rviz import read_rviz_scene, rviz_scene_text
from reftraj.scene.shapes import Pose
from reftraj.scene.values import PathLike

if TYPE_CHECKING:
    from reftraj.scene.scene import Scene

__all__ = [
    "DEFAULT_FRAMES",
    "POSE_STYLES",
    "QUATERNION_TOLERANCE",
    "SUFFIXES",
    "PoseStyle",
    "read_moveit_yaml",
    "read_rviz_scene",
    "read_scene_file",
    "scene_from_dict",
    "scene_from_moveit_dict",
    "scene_to_dict",
    "scene_to_moveit_dict",
    "write_scene_file",
]

#: Suffix -> format name, for reading and writing.
SUFFIXES = {".toml": "toml", ".yaml": "moveit", ".yml": "moveit", ".scene": "rviz"}


def _format(p: Path, verb: str) -> str:
    kind = SUFFIXES.get(p.suffix.lower())
    if kind is None:
        listing = ", ".join(SUFFIXES)
        msg = f"scene file {p}: unsupported suffix {p.suffix!r}; supported: {listing} (to {verb})"
        raise SceneError(msg, input=str(p), value=p.suffix)
    return kind


def read_scene_file(
    cls: type[Scene],
    path: PathLike,
    *,
    package_dirs: Sequence[PathLike] = (),
    frames: Mapping[str, Pose] | None = None,
) -> Scene:
    """Read a scene file as ``cls``, the format chosen by the suffix (see the table above).

    ``frames`` places MoveIt's ``header.frame_id`` frames; the own format and ``.scene`` files
    have none and ignore it.
    """
    p = Path(path)
    kind = _format(p, "read")
    if kind == "toml":
        return read_toml_scene(cls, p, package_dirs)
    if kind == "moveit":
        return read_moveit_yaml(cls, p, package_dirs=package_dirs, frames=frames)
    return read_rviz_scene(cls, p)


def write_scene_file(scene: Scene, path: PathLike, **options: Any) -> None:
    """Write ``scene`` atomically in the format of the suffix (see the table above).

    On any failure an existing file is untouched. ``options`` go to the MoveIt writer
    (``style``, ``frame_id``, ``inline_meshes``) and are refused for the other formats.
    """
    p = Path(path)
    kind = _format(p, "write")
    if options and kind != "moveit":
        msg = f"scene file {p}: options {sorted(options)} apply to MoveIt YAML only"
        raise SceneError(msg, input=str(p), value=sorted(options))
    try:
        if kind == "toml":
            text = toml_text(scene, p)
        elif kind == "moveit":
            opts = {"style": "map", "frame_id": "world", "inline_meshes": False, **options}
            text = moveit_yaml_text(scene, p, **opts)
        else:
            text = rviz_scene_text(scene)
    except SceneError:
        raise
    except (TypeError, ValueError) as exc:
        raise SceneError(f"cannot write scene file {p}: {exc}", input=str(p)) from exc
    write_text(p, text)
