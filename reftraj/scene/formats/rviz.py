"""The ``.scene`` text format of MoveIt's RViz plugin (``PlanningScene::saveGeometryToStream``).

Read and written as MoveIt reads and writes it (``loadGeometryFromStream``)::

    bookshelf            <- the scene name (MoveIt writes "(noname)+" for an unnamed scene)
    * shelf              <- an object: "* " and its id
    0.8 0 0.4            <- the object pose: x y z [m] (not in the old format, see below)
    0 0 0 1              <-   and its quaternion x y z w
    2                    <- the number of shapes
    box                  <- a shape: box | sphere | cylinder | cone | plane | mesh
    0.3 1.0 0.02         <-   dimensions: box x y z; sphere radius; cylinder radius length;
    0 0 -0.2             <-   the shape's pose in the object frame, position
    0 0 0 1              <-   and quaternion
    0 0 0 0              <-   colour r g b a (0 0 0 0: none; ignored here)
    ...                  <- the second shape
    0                    <- the number of subframes (name, position, quaternion each; ignored)
    .                    <- the end

A mesh is ``mesh``, then ``V T`` (vertex and triangle counts), V lines ``x y z`` and T lines
``i j k``. Files written before MoveIt 1.1 have no object pose and no subframe count; as MoveIt
does, the format is told by the line after the first ``*`` line: with spaces (a position) it is
the new format, without (a shape count) the old one. Note the cylinder's order here, ``radius
length``, the reverse of MoveIt's YAML ``[height, radius]``.

Every shape is an obstacle, ``{id}`` for one shape, ``{id}/0``, ``{id}/1``, ... for several,
placed by ``object pose * shape pose``. An object given twice replaces the first (as in MoveIt).
Cones and planes are SceneErrors (reftraj has no such shapes); quaternions must have norm 1
within 1e-3. Written: the new format, full float precision, one object per obstacle; a capsule
as three shapes (cylinder and two end spheres), a mesh as its scaled triangles.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING

from reftraj.errors import SceneError
from reftraj.scene.formats._common import part_name, primitive_parts, unit_pose
from reftraj.scene.shapes import Box, Cylinder, Mesh, Obstacle, Pose, Shape, Sphere
from reftraj.scene.values import PathLike, error_context, numbers

if TYPE_CHECKING:
    from reftraj.scene.scene import Scene

#: MoveIt's name for a scene without one (``"(noname)"``, a ``+`` added per diff).
_NONAME = re.compile(r"\(noname\)\+*")
_TOKEN = re.compile(r"\S+")


class _Reader:
    """Whitespace-separated tokens of a text, as C++ ``operator>>`` reads them, with lines."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.at = 0

    @property
    def line(self) -> int:
        return self.text.count("\n", 0, self.at) + 1

    def token(self, what: str) -> str:
        match = _TOKEN.search(self.text, self.at)
        if match is None:
            raise SceneError(f"ends before {what} (the file is truncated)", input=what)
        self.at = match.end()
        return match.group()

    def rest_of_line(self) -> str:
        end = self.text.find("\n", self.at)
        end = len(self.text) if end < 0 else end
        rest, self.at = self.text[self.at : end], min(end + 1, len(self.text))
        return rest.strip()

    def floats(self, n: int, what: str) -> tuple[float, ...]:
        words = [self.token(what) for _ in range(n)]
        values: list[object] = []
        for w in words:
            try:
                values.append(float(w))
            except ValueError:
                values.append(w)
        return numbers(values, n, what)

    def count(self, what: str) -> int:
        word = self.token(what)
        if not word.isdigit():
            raise SceneError(f"{what} must be a count (0, 1, 2, ...), got {word!r}", input=what)
        return int(word)

    def pose(self, what: str) -> Pose:
        xyz = self.floats(3, f"{what} position x y z")
        quat = self.floats(4, f"{what} quaternion x y z w")
        with error_context(what):
            return unit_pose(xyz, quat)


def _shape(reader: _Reader) -> Shape:
    kind = reader.token("the shape type")
    if kind == "box":
        return Box(reader.floats(3, "box size x y z"))  # type: ignore[arg-type]
    if kind == "sphere":
        return Sphere(reader.floats(1, "sphere radius")[0])
    if kind == "cylinder":
        radius, length = reader.floats(2, "cylinder radius length")
        return Cylinder(radius=radius, length=length)
    if kind == "mesh":
        n_vertices = reader.count("mesh vertex count")
        n_triangles = reader.count("mesh triangle count")
        vertices = [reader.floats(3, f"mesh vertex {k}") for k in range(n_vertices)]
        triangles = []
        for k in range(n_triangles):
            tri = [reader.count(f"mesh triangle {k} index") for _ in range(3)]
            triangles.append(tuple(tri))
        return Mesh(vertices=tuple(vertices), triangles=tuple(triangles))  # type: ignore[arg-type]
    if kind in ("cone", "plane"):
        msg = f"{kind} shapes are not supported (reftraj has no such shape); use a box or mesh"
    else:
        msg = f"unknown shape type {kind!r}; valid: box, sphere, cylinder, mesh (cone, plane)"
    raise SceneError(msg, input="shape type", value=kind)


def _new_format(text: str) -> bool:
    """Whether the line after the first ``*`` line has a space (an object pose), as MoveIt."""
    lines = text.splitlines()[1:]
    for k, line in enumerate(lines):
        if line.startswith("*"):
            return k + 1 < len(lines) and " " in lines[k + 1].strip()
    return False


def _read_object(reader: _Reader, scene: Scene, new_format: bool) -> None:
    object_id = reader.rest_of_line()
    if not object_id:
        raise SceneError("an object line '*' has no object id", input="object id")
    with error_context(f"object {object_id!r}"):
        base = reader.pose("object pose") if new_format else Pose()
        count = reader.count("the number of shapes")
        placed = []
        for k in range(count):
            with error_context(f"shape {k}"):
                shape = _shape(reader)
                pose = reader.pose("shape pose")
                reader.floats(4, "colour r g b a")
            placed.append((shape, base * pose))
        if new_format:
            for k in range(reader.count("the number of subframes")):
                reader.token(f"subframe {k} name")
                reader.pose(f"subframe {k} pose")
        if count:
            for name in [n for n in scene.names if n == object_id or n.startswith(f"{object_id}/")]:
                scene.remove(name)
        for k, (shape, pose) in enumerate(placed):
            scene.add(Obstacle(part_name(object_id, k, count), shape, pose))


def read_rviz_scene(cls: type[Scene], path: PathLike) -> Scene:
    """Read a ``.scene`` file as ``cls``; SceneError naming the file, line, object and field."""
    p = Path(path)
    if not p.is_file():
        raise SceneError(f"scene file {p} does not exist", input=str(p))
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(f"scene file {p} cannot be read: {exc}", input=str(p)) from exc
    reader = _Reader(text)
    name = reader.rest_of_line()
    scene = cls(name=p.stem if not name or _NONAME.fullmatch(name) else name)
    new_format = _new_format(text)
    while True:
        try:
            marker = reader.token("the final '.' line")
            if marker == ".":
                return scene
            if marker != "*":
                msg = f"unknown marker {marker!r}; expected '* object_id' or the final '.'"
                raise SceneError(msg, input="marker", value=marker)
            _read_object(reader, scene, new_format)
        except SceneError as exc:
            msg = f"scene file {p}, line {reader.line}: {exc}"
            raise SceneError(msg, input=exc.input, value=exc.value) from exc


def _pose_lines(pose: Pose) -> list[str]:
    return [" ".join(repr(float(v)) for v in vec) for vec in (pose.position, pose.quat_xyzw())]


def _shape_lines(shape: Shape) -> list[str]:
    if isinstance(shape, Box):
        return ["box", " ".join(repr(v) for v in shape.size)]
    if isinstance(shape, Sphere):
        return ["sphere", repr(shape.radius)]
    if isinstance(shape, Cylinder):
        return ["cylinder", f"{shape.radius!r} {shape.length!r}"]
    assert isinstance(shape, Mesh)
    vertices, faces = shape.triangle_arrays()
    lines = ["mesh", f"{len(vertices)} {len(faces)}"]
    lines += [" ".join(repr(float(x)) for x in v) for v in vertices]
    lines += [" ".join(str(int(i)) for i in f) for f in faces]
    return lines


def rviz_scene_text(scene: Scene) -> str:
    """``scene`` in the ``.scene`` format (the new one, with object poses and subframes)."""
    for what, name in [("scene name", scene.name), *(("obstacle name", o.name) for o in scene)]:
        if name != name.strip() or "\n" in name or "\r" in name:
            msg = f"{what} {name!r} cannot be written to a .scene file: it is read as one line"
            raise SceneError(f"{msg}, stripped of surrounding spaces", input=what, value=name)
    lines = [scene.name]
    for o in scene:
        parts = primitive_parts(o)
        lines += [f"* {o.name}", *_pose_lines(o.pose), str(len(parts))]
        for shape, pose in parts:
            lines += [*_shape_lines(shape), *_pose_lines(pose), "0 0 0 0"]
        lines.append("0")
    lines.append(".")
    return "\n".join(lines) + "\n"
