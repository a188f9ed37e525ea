"""The scene sections of a task file: ``[[scene]]`` files, inline ``[[obstacle]]``, allowed pairs.

:func:`read_scene` reads every ``[[scene]]`` file (own TOML, MoveIt YAML or RViz ``.scene``,
:meth:`reftraj.scene.Scene.from_file`) placed by its pose, adds the inline obstacles (in the
robot's base frame) and returns one scene; :func:`read_pairs` reads ``allowed_collisions``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from reftraj.limits import shown
from reftraj.tasks.taskfile_reader import POSE_KEYS, TaskFileReader

if TYPE_CHECKING:
    from reftraj.scene import Scene

__all__ = ["SCENE_KEYS", "read_pairs", "read_scene"]

#: The keys of a ``[[scene]]`` table.
SCENE_KEYS = ("file", *POSE_KEYS, "package_dirs", "frames")


def read_scene(r: TaskFileReader, data: Mapping[str, Any], task_name: str) -> Scene:
    """The task's scene: the ``[[scene]]`` files placed by their poses and the ``[[obstacle]]``.

    Named after the one scene file when there is only that, else ``task_name``. The inline
    obstacles' ``package://`` meshes are searched in the top-level ``package_dirs``.
    """
    from reftraj.errors import SceneError
    from reftraj.scene import Scene

    entries = data.get("scene", [])
    if isinstance(entries, dict):
        entries = [entries]
    if not isinstance(entries, list):
        raise r.error("scene", f"must be an array of tables ([[scene]]), got {shown(entries)}")
    parts: list[Scene] = []
    for i, raw in enumerate(entries):
        key = f"scene[{i}]"
        t = r.table(raw, key, SCENE_KEYS)
        if "file" not in t:
            raise r.error(key, 'needs file = "path/to/scene.toml|.yaml|.scene"')
        path = r.path(t["file"], f"{key}.file")
        pose = r.pose(t, key)
        dirs = r.paths(t.get("package_dirs", []), f"{key}.package_dirs")
        frames = {
            name: r.pose(r.table(v, f"{key}.frames.{name}", POSE_KEYS), f"{key}.frames.{name}")
            for name, v in r.table(t.get("frames", {}), f"{key}.frames").items()
        }
        try:
            scene = Scene.from_file(path, package_dirs=dirs, frames=frames or None)
        except SceneError as exc:
            raise r.error(f"{key}.file", str(exc), exc.value) from None
        parts.append(scene.transformed(pose))
    inline_dirs = r.paths(data.get("package_dirs", []), "package_dirs")
    if "obstacle" in data:
        try:
            inline = Scene.from_dict(
                {"obstacle": data["obstacle"]},
                base_dir=r.base,
                source="inline",
                package_dirs=inline_dirs,
            )
        except SceneError as exc:
            raise r.error("obstacle", str(exc).removeprefix("inline: "), exc.value) from None
        parts.append(inline)
    name = parts[0].name if len(parts) == 1 and "obstacle" not in data else task_name
    combined = Scene(name=name)
    for i, part in enumerate(parts):
        for o in part:
            try:
                combined.add(o)
            except SceneError as exc:
                where = "obstacle" if i == len(parts) - 1 and "obstacle" in data else f"scene[{i}]"
                raise r.error(where, str(exc), o.name) from None
    return combined


def read_pairs(r: TaskFileReader, raw: Any) -> list[tuple[str, str]]:
    """``allowed_collisions``: a list of ``[name, name]`` pairs (the names checked later)."""
    if not isinstance(raw, list):
        raise r.error(
            "allowed_collisions", f"must be a list of [name, name] pairs, got {shown(raw)}", raw
        )
    pairs = []
    for i, p in enumerate(raw):
        if not (isinstance(p, list) and len(p) == 2 and all(isinstance(x, str) and x for x in p)):
            raise r.error(
                f"allowed_collisions[{i}]",
                f'must be a pair of names ["link", "obstacle or link"], got {shown(p)}',
                p,
            )
        pairs.append((p[0], p[1]))
    return pairs
