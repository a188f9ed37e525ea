"""Scenes from other tools: MoveIt YAML (both pose styles, frames, meshes), RViz ``.scene``
files, mesh resources, and ``Scene.transformed``."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reftraj.errors import SceneError
from reftraj.scene import Box, Capsule, Cylinder, Mesh, Obstacle, Pose, Scene, Sphere

DATA = Path(__file__).parent / "data"
CUBE = DATA / "unit_cube.obj"
BOOKSHELF = DATA / "bookshelf_list_style.yaml"
TOL = 1e-12
S = math.sqrt(0.5)


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def se3(xyz: list[float], quat_xyzw: list[float]) -> pin.SE3:
    return pin.XYZQUATToSE3(np.array([*xyz, *quat_xyzw], dtype=float))


def assert_pose(pose: Pose, expected: pin.SE3, atol: float = TOL) -> None:
    np.testing.assert_allclose(pose.position, expected.translation, rtol=0, atol=atol)
    np.testing.assert_allclose(pose.rotation, expected.rotation, rtol=0, atol=atol)


def assert_same_scene(a: Scene, b: Scene, atol: float = 1e-12) -> None:
    assert a.names == b.names
    for x, y in zip(a, b, strict=True):
        assert x.shape == y.shape, x.name
        assert_pose(y.pose, x.pose.to_se3(), atol)


# ----------------------------------------------------------------------------- transformed


def test_transformed_applies_rotation_then_translation() -> None:
    scene = Scene(name="s")
    scene.add(Obstacle("b", Box((0.1, 0.2, 0.3)), Pose.from_xyz_rpy([1.0, 0.0, 0.0], [0, 0, 0.3])))
    scene.add_sphere("ball", 0.1, [0.0, 2.0, 0.5])
    pose = Pose.from_xyz_rpy([0.5, -0.2, 0.1], [0.1, 0.2, math.pi / 2])
    moved = scene.transformed(pose)
    assert moved.name == "s" and moved.names == scene.names and moved is not scene
    for before, after in zip(scene, moved, strict=True):
        assert after.shape == before.shape
        assert_pose(after.pose, pose.to_se3() * before.pose.to_se3())
    # yaw 90 degrees turns x into y: the box at x = 1 lands at y = 1 (plus the offset)
    np.testing.assert_allclose(moved["b"].pose.position[:2], [0.5, 0.8], atol=0.05)
    assert scene.transformed(Pose()) == scene
    with pytest.raises(SceneError, match=r"pose must be a reftraj\.scene\.Pose, got \[1, 2, 3\]"):
        scene.transformed([1, 2, 3])  # type: ignore[arg-type]


# ------------------------------------------------------------------- MoveIt YAML, read


def test_bookshelf_list_style_with_frames() -> None:
    scene = Scene.from_file(BOOKSHELF)
    assert scene.name == "bookshelf"
    assert scene.names == (
        "table", "side_left", "side_right", "back", "boards/0", "boards/1", "boards/2", "book",
    )  # fmt: skip
    identity = [0.0, 0.0, 0.0, 1.0]
    shelf = se3([0.8, 0.0, 0.0], [0.0, 0.0, math.sin(math.pi / 12), math.cos(math.pi / 12)])
    assert_pose(scene["table"].pose, se3([0.0, 0.0, -0.01], identity))
    assert_pose(scene["side_left"].pose, shelf * se3([0.0, 0.4, 0.6], identity))
    assert_pose(scene["back"].pose, shelf * se3([0.15, 0.0, 0.6], identity))  # "/shelf_frame"
    for k, z in enumerate((0.3, 0.7, 1.19)):
        assert scene[f"boards/{k}"].shape == Box((0.3, 0.8, 0.02))
        assert_pose(scene[f"boards/{k}"].pose, shelf * se3([0.0, 0.0, z], identity))
    book = scene["book"]
    assert book.shape == Cylinder(radius=0.03, length=0.2)  # MoveIt: [height, radius]
    assert_pose(book.pose, shelf * se3([0.0, 0.1, 0.34], [S, 0.0, 0.0, S]))
    # the shelf frame is 30 degrees about z: the left side's centre is off the y axis
    np.testing.assert_allclose(scene["side_left"].pose.position, [0.6, 0.3464, 0.6], atol=1e-4)


def test_frames_argument_places_frames_and_wins_over_the_file() -> None:
    elsewhere = Pose.from_xyz_rpy([0.0, 1.0, 0.0], [0.0, 0.0, math.pi])
    scene = Scene.from_file(BOOKSHELF, frames={"shelf_frame": elsewhere})
    assert_pose(scene["back"].pose, elsewhere.to_se3() * se3([0.15, 0.0, 0.6], [0, 0, 0, 1]))
    lifted = Scene.from_file(BOOKSHELF, frames={"world": Pose((0.0, 0.0, 1.0))})  # type: ignore[arg-type]
    np.testing.assert_allclose(lifted["table"].pose.position, [0.0, 0.0, 0.99], atol=TOL)


def moveit_text(obj: str, top: str = "") -> str:
    return f"{top}world:\n  collision_objects:\n{obj}"


BOX_OBJECT = """\
    - id: crate
      header: {{frame_id: {frame}}}
      pose: {pose}
      primitives: [{{type: box, dimensions: [0.1, 0.2, 0.3]}}]
"""


Q = "0.7071067811865476"


@pytest.mark.parametrize(
    "pose",
    [
        f"{{position: [0.1, 0.2, 0.3], orientation: [0.0, 0.0, {Q}, {Q}]}}",
        f"{{position: {{x: 0.1, y: 0.2, z: 0.3}}, orientation: {{x: 0, y: 0, z: {Q}, w: {Q}}}}}",
        f"{{position: [0.1, 0.2, 0.3], orientation: {{x: 0, y: 0, z: {Q}, w: {Q}}}}}",
    ],
)
def test_both_pose_styles_read_the_same(tmp_path: Path, pose: str) -> None:
    path = write(tmp_path / "s.yaml", moveit_text(BOX_OBJECT.format(frame="world", pose=pose)))
    crate = Scene.from_file(path)["crate"]
    assert_pose(crate.pose, se3([0.1, 0.2, 0.3], [0.0, 0.0, S, S]))


def test_map_keys_missing_are_zero_as_in_a_ros_message(tmp_path: Path) -> None:
    pose = "{position: {x: 0.5}, orientation: {z: 1}}"
    path = write(tmp_path / "s.yaml", moveit_text(BOX_OBJECT.format(frame="world", pose=pose)))
    crate = Scene.from_file(path)["crate"]
    assert_pose(crate.pose, se3([0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]))
    half = BOX_OBJECT.format(frame="world", pose="{orientation: {z: 0.7071}}")  # w forgotten
    with pytest.raises(SceneError, match=r"pose: orientation .* unit quaternion .*norm 0\.7071"):
        Scene.from_file(write(tmp_path / "h.yaml", moveit_text(half)))


def test_frame_id_resolved_and_unknown_frame_named(tmp_path: Path) -> None:
    pose = "{position: [1, 0, 0]}"
    path = write(tmp_path / "s.yaml", moveit_text(BOX_OBJECT.format(frame="base_link", pose=pose)))
    with pytest.raises(SceneError) as info:
        Scene.from_file(path)
    text = str(info.value)
    assert text.startswith(f"scene file {path}: collision object 'crate': header.frame_id ")
    assert "'base_link' is not a known frame; known frames: '', 'world'" in text
    base = Pose.from_xyz_rpy([0.0, 0.0, 0.5], [0.0, 0.0, math.pi / 2])
    crate = Scene.from_file(path, frames={"base_link": base})["crate"]
    np.testing.assert_allclose(crate.pose.position, [0.0, 1.0, 0.5], atol=TOL)
    no_header = write(
        tmp_path / "n.yaml",
        "collision_objects: [{id: a, primitives: [{type: sphere, dimensions: [1]}]}]\n",
    )
    assert Scene.from_file(no_header)["a"].pose == Pose()
    with pytest.raises(SceneError, match=r"frames must map frame names \(str\) to Pose"):
        Scene.from_file(path, frames={"base_link": [0, 0, 0]})  # type: ignore[dict-item]


# ------------------------------------------------------------------------------ round trips

TETRA_V = [[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, 0.4]]
TETRA_T = [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]


def rich_scene() -> Scene:
    """Every shape, most of them turned, a mesh file with a scale and an inline mesh."""
    scene = Scene(name="cell")
    turned = Pose.from_xyz_rpy([0.5, -0.2, 0.3], [0.3, -0.4, 1.2])
    scene.add(Obstacle("crate", Box((0.1, 0.2, 0.3)), turned))
    scene.add(Obstacle("ball", Sphere(0.05), Pose.from_xyz_rpy([0.1, 0.2, 0.3])))
    scene.add(Obstacle("can", Cylinder(0.04, 0.3), Pose.from_xyz_rpy([0.4, 0.3, 0.2], [1, 0, 0])))
    scene.add(
        Obstacle("post", Capsule(0.02, 0.5), Pose.from_xyz_rpy([0.3, 0.2, 0.1], [0.3, 0.1, 0.2]))
    )
    scene.add(
        Obstacle("cube", Mesh(str(CUBE), (0.5, 0.5, 2.0)), Pose.from_xyz_rpy([0, 1, 0], [0, 0, 1]))
    )
    scene.add(Obstacle("wedge", Mesh(vertices=TETRA_V, triangles=TETRA_T), turned))  # type: ignore[arg-type]
    return scene


def without_capsules(scene: Scene, *, inline_meshes: bool = False) -> Scene:
    """What a format without capsules (MoveIt, .scene) reads back: a capsule as 3 shapes."""
    out = Scene(name=scene.name)
    for o in scene:
        if isinstance(o.shape, Capsule):
            half = o.shape.length / 2
            local = [(Cylinder(o.shape.radius, o.shape.length), 0.0)]
            local += [(Sphere(o.shape.radius), half), (Sphere(o.shape.radius), -half)]
            for k, (shape, z) in enumerate(local):
                out.add(Obstacle(f"{o.name}/{k}", shape, o.pose * Pose((0.0, 0.0, z))))  # type: ignore[arg-type]
        elif isinstance(o.shape, Mesh) and inline_meshes:
            out.add(Obstacle(o.name, Mesh.from_triangles(*o.shape.triangle_arrays()), o.pose))
        else:
            out.add(o)
    return out


@pytest.mark.parametrize("style", ["map", "list"])
def test_moveit_yaml_round_trip(tmp_path: Path, style: str) -> None:
    scene = rich_scene()
    path = tmp_path / "out" / "cell.yaml"
    scene.to_moveit_yaml(path, style=style)  # type: ignore[arg-type]
    text = path.read_text()
    assert ("position: [" in text) == (style == "list") and "resource: ../" in text
    assert "dimensions: [0.3, 0.04]" in text  # CYLINDER is [height, radius]
    # map: MoveIt's message YAML (SolidPrimitive numbers); list: robowflex (names)
    assert ("- type: 3\n" in text) == (style == "map") and ("type: cylinder" in text) == (
        style == "list"
    )
    back = Scene.from_file(path)
    assert_same_scene(without_capsules(scene), back)
    assert [o.name for o in back if isinstance(o.shape, Sphere)] == ["ball", "post/1", "post/2"]
    # no object pose: robowflex and MoveIt before 1.1 read only the shapes' poses
    objects = scene.to_moveit_dict(style=style)["world"]["collision_objects"]  # type: ignore[arg-type]
    assert all("pose" not in obj for obj in objects) and len(objects) == len(scene)
    # with the mesh file's triangles inline: plain shape_msgs/Mesh, which MoveIt reads
    scene.to_moveit_yaml(path, style=style, inline_meshes=True)  # type: ignore[arg-type]
    assert "resource" not in path.read_text()
    assert_same_scene(without_capsules(scene, inline_meshes=True), Scene.from_file(path))


def test_rviz_scene_round_trip(tmp_path: Path) -> None:
    scene = rich_scene()
    path = tmp_path / "cell.scene"
    scene.to_file(path)
    lines = path.read_text().splitlines()
    pose = scene["crate"].pose
    position, quat = (" ".join(map(repr, v.tolist())) for v in (pose.position, pose.quat_xyzw()))
    assert lines[:4] == [
        "cell",
        "* crate",
        position,
        quat,
    ]
    assert lines[-1] == "." and "cylinder" in lines and "mesh" in lines
    can = lines.index("cylinder")
    assert lines[can + 1] == "0.04 0.3"  # .scene cylinders are "radius length"
    assert_same_scene(without_capsules(scene, inline_meshes=True), Scene.from_file(path))


def test_round_trip_through_every_format(tmp_path: Path) -> None:
    scene = rich_scene().transformed(Pose.from_xyz_rpy([0.1, -0.3, 0.2], [0.2, 0.1, -0.5]))
    scene.to_file(tmp_path / "a.toml")
    step = Scene.from_file(tmp_path / "a.toml")
    assert_same_scene(scene, step)
    for name, kwargs in [("b.yaml", {"style": "list"}), ("c.scene", {}), ("d.yml", {})]:
        (step.to_moveit_yaml if kwargs else step.to_file)(tmp_path / name, **kwargs)  # type: ignore[operator]
        step = Scene.from_file(tmp_path / name)
    step.to_file(tmp_path / "e.toml")
    assert_same_scene(
        without_capsules(scene, inline_meshes=True), Scene.from_file(tmp_path / "e.toml")
    )


def test_writer_arguments_checked(tmp_path: Path) -> None:
    scene = rich_scene()
    with pytest.raises(SceneError, match=r"style must be one of map, list, got 'flow'"):
        scene.to_moveit_yaml(tmp_path / "s.yaml", style="flow")  # type: ignore[arg-type]
    with pytest.raises(SceneError, match=r"MoveIt YAML needs the suffix \.yaml or \.yml"):
        scene.to_moveit_yaml(tmp_path / "s.toml")
    with pytest.raises(SceneError, match=r"RViz format needs the suffix \.scene"):
        scene.to_rviz_scene(tmp_path / "s.yaml")
    spaced = Scene([Obstacle("two\nlines", Sphere(1.0))])
    with pytest.raises(SceneError, match=r"obstacle name 'two\\nlines' cannot be written"):
        spaced.to_file(tmp_path / "s.scene")
    assert sorted(p.name for p in tmp_path.iterdir()) == []
    scene.to_moveit_yaml(tmp_path / "s.yaml", frame_id="base_link")
    with pytest.raises(SceneError, match="'base_link' is not a known frame"):
        Scene.from_file(tmp_path / "s.yaml")
    back = Scene.from_file(tmp_path / "s.yaml", frames={"base_link": Pose()})
    assert_same_scene(without_capsules(scene), back)


# --------------------------------------------------------------------------- mesh resources


@pytest.fixture
def workspace(tmp_path: Path) -> Path:
    """A ROS-like workspace: ws/src/cell_pkg (with package.xml) holding meshes/cube.obj."""
    pkg = tmp_path / "ws" / "src" / "cell_pkg"
    write(pkg / "package.xml", "<package><name>cell_pkg</name></package>\n")
    (pkg / "meshes").mkdir()
    (pkg / "meshes" / "cube.obj").write_bytes(CUBE.read_bytes())
    return tmp_path


def mesh_yaml(resource: str) -> str:
    return moveit_text(
        f"    - id: part\n      meshes: [{{resource: '{resource}', dimensions: [2, 2, 2]}}]\n"
        "      mesh_poses: [{position: [0, 0, 1], orientation: [0, 0, 0, 1]}]\n"
    )


def mesh_toml(path: str) -> str:
    return f'[[obstacle]]\nname = "part"\ntype = "mesh"\npath = "{path}"\nscale = [2, 2, 2]\n'


@pytest.mark.parametrize("fmt", ["yaml", "toml"])
def test_mesh_resources_three_kinds(
    workspace: Path, fmt: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    target = (workspace / "ws" / "src" / "cell_pkg" / "meshes" / "cube.obj").resolve()
    make = mesh_yaml if fmt == "yaml" else mesh_toml
    scenes = workspace / "scenes"
    write(scenes / "meshes" / "cube.obj", CUBE.read_text())
    monkeypatch.chdir(workspace)  # relative paths start at the scene file, not here
    cases = [
        ("package://cell_pkg/meshes/cube.obj", [workspace / "ws" / "src"]),  # pkg inside a dir
        ("package://cell_pkg/meshes/cube.obj", [workspace / "ws"]),  # found by its package.xml
        ("package://cell_pkg/meshes/cube.obj", [workspace / "ws" / "src" / "cell_pkg"]),
        (target.as_uri(), []),  # file:///abs
        (str(target), []),  # an absolute path
        ("meshes/cube.obj", []),  # relative to the scene file
    ]
    for k, (ref, dirs) in enumerate(cases):
        path = write(scenes / f"s{k}.{fmt}", make(ref))
        part = Scene.from_file(path, package_dirs=dirs)["part"]
        assert isinstance(part.shape, Mesh) and part.shape.scale == (2.0, 2.0, 2.0)
        expected = target if k < 5 else (scenes / "meshes" / "cube.obj").resolve()
        assert part.shape.path == str(expected), ref
        if fmt == "yaml":
            np.testing.assert_allclose(part.pose.position, [0.0, 0.0, 1.0])


@pytest.mark.parametrize("fmt", ["yaml", "toml"])
@pytest.mark.parametrize(
    ("ref", "dirs", "why"),
    [
        (
            "package://cell_pkg/meshes/none.obj",
            ["ws/src"],
            r"'meshes/none\.obj' is not in package 'cell_pkg' at .*cell_pkg",
        ),
        (
            "package://other/x.obj",
            ["ws/src"],
            r"package 'other' is in none of the package_dirs: .*ws/src",
        ),
        (
            "package://cell_pkg/meshes/cube.obj",
            [],
            r"no package_dirs were given \(pass package_dirs=",
        ),
        ("package://cell_pkg", ["ws/src"], "must be package://PACKAGE/path/to/file"),
        ("file:///nowhere/cube.obj", [], r"file '/nowhere/cube\.obj' does not exist"),
        ("file://host/cube.obj", [], r"must be file:///absolute/path \(no host\)"),
        ("http://example.com/cube.obj", [], "unsupported URI scheme 'http'"),
        ("meshes/none.obj", [], r"file '.*scenes/meshes/none\.obj' does not exist"),
    ],
)
def test_missing_mesh_names_file_object_and_field(
    workspace: Path, fmt: str, ref: str, dirs: list[str], why: str
) -> None:
    path = write(
        workspace / "scenes" / f"s.{fmt}", (mesh_yaml if fmt == "yaml" else mesh_toml)(ref)
    )
    with pytest.raises(SceneError, match=why) as info:
        Scene.from_file(path, package_dirs=[workspace / d for d in dirs])
    where = (
        "collision object 'part': meshes[0]: resource" if fmt == "yaml" else "obstacle 'part': path"
    )
    assert str(info.value).startswith(f"scene file {path}: {where} {ref!r}: ")


def test_mesh_scale_spellings(tmp_path: Path) -> None:
    ref = CUBE.resolve().as_uri()
    path = write(tmp_path / "s.yaml", mesh_yaml(ref).replace("dimensions", "scale"))
    assert Scene.from_file(path)["part"].shape == Mesh(str(CUBE), (2.0, 2.0, 2.0))
    both = mesh_yaml(ref).replace(
        "dimensions: [2, 2, 2]", "dimensions: [2, 2, 2], scale: [1, 1, 1]"
    )
    with pytest.raises(SceneError, match=r"meshes\[0\]: give either dimensions or scale"):
        Scene.from_file(write(tmp_path / "b.yaml", both))


@pytest.mark.parametrize("style", ["map", "list"])
def test_inline_mesh_in_moveit_yaml(tmp_path: Path, style: str) -> None:
    if style == "map":
        vertices = ", ".join(f"{{x: {x}, y: {y}, z: {z}}}" for x, y, z in TETRA_V)
        triangles = ", ".join(f"{{vertex_indices: {t}}}" for t in TETRA_T)
    else:
        vertices, triangles = str(TETRA_V)[1:-1], str(TETRA_T)[1:-1]
    text = moveit_text(
        f"    - id: wedge\n      meshes: [{{vertices: [{vertices}], triangles: [{triangles}]}}]\n"
    )
    wedge = Scene.from_file(write(tmp_path / "s.yaml", text))["wedge"]
    assert wedge.shape == Mesh(vertices=TETRA_V, triangles=TETRA_T)  # type: ignore[arg-type]
    hull = np.asarray(wedge.shape.to_coal().points())
    np.testing.assert_allclose(hull.max(axis=0), [0.2, 0.3, 0.4])


def test_inline_mesh_validation() -> None:
    with pytest.raises(SceneError, match=r"mesh triangles\[1\] = \[0, 1, 9\] indexes past the 4"):
        Mesh(vertices=TETRA_V, triangles=[[0, 1, 2], [0, 1, 9]])  # type: ignore[arg-type]
    with pytest.raises(SceneError, match=r"mesh triangles\[0\] must be 3 vertex indices"):
        Mesh(vertices=TETRA_V, triangles=[[0.0, 1, 2]])  # type: ignore[arg-type]
    with pytest.raises(SceneError, match=r"mesh vertices\[2\] must be 3 finite numbers"):
        Mesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1], [0, 0, 1]], triangles=TETRA_T)  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="at least 4"):
        Mesh(vertices=TETRA_V[:3], triangles=TETRA_T[:1])  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="either path or vertices and triangles"):
        Mesh(str(CUBE), vertices=TETRA_V, triangles=TETRA_T)  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="mesh needs a path, or vertices and triangles"):
        Mesh()
    flat = Mesh(
        vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], triangles=[[0, 1, 2], [1, 3, 2]]
    )  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="inline mesh cannot be loaded: its 4 vertices do not"):
        flat.to_coal()  # a flat mesh has no 3-D convex hull: qhull crashed the process


def test_flat_mesh_file_is_refused_not_a_crash(tmp_path: Path) -> None:
    square = write(
        tmp_path / "square.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n"
    )
    with pytest.raises(SceneError, match=r"square\.obj' cannot be loaded: its 4 vertices do not"):
        Mesh(str(square)).to_coal()


# ------------------------------------------------------------------------------ bad inputs

GOOD_BOX = "{type: box, dimensions: [1, 1, 1]}"
IDENT = "{position: [0, 0, 0], orientation: [0, 0, 0, 1]}"


@pytest.mark.parametrize(
    ("obj", "where", "why"),
    [
        (
            "- id: a\n  primitives: [{type: box}]",
            "primitives[0]: ",
            r"box dimensions \[x, y, z\] must be 3 .*got None",
        ),
        (
            "- id: a\n  primitives: [{type: torus, dimensions: [1]}]",
            "primitives[0]: ",
            "unknown primitive type 'torus'; valid: box",
        ),
        (
            "- id: a\n  primitives: [{type: cylinder, dimensions: [1]}]",
            "primitives[0]: ",
            r"cylinder dimensions \[height, radius\] must be 2",
        ),
        (
            f"- id: a\n  primitives: [{GOOD_BOX}]\n"
            "  primitive_poses: [{orientation: [0, 0, 0, 2]}]",
            "primitive_poses[0]: ",
            r"orientation \(x, y, z, w\) must be a unit quaternion .*norm 2",
        ),
        (
            f"- id: a\n  primitives: [{GOOD_BOX}]\n  pose: {{position: [0, 0]}}",
            "pose: ",
            r"position must be 3 finite numbers, got \[0, 0\]",
        ),
        (
            f"- id: a\n  primitives: [{GOOD_BOX}]\n"
            "  pose: {position: [0, 0, 0], orientaton: [0, 0, 0, 1]}",
            "pose: ",
            r"unknown keys \['orientaton'\]",
        ),
        (
            f"- id: a\n  header: {{frame_id: table}}\n  primitives: [{GOOD_BOX}]",
            "",
            "header.frame_id 'table' is not a known frame; known frames: '', 'world'",
        ),
        (
            f"- id: a\n  primitives: [{GOOD_BOX}]\n  meshes: [{{triangles: [[0, 1, 2]]}}]",
            "meshes[0]: ",
            "mesh needs a 'vertices' list",
        ),
        (
            f"- id: a\n  meshes: [{{resource: nowhere.stl}}]\n  mesh_poses: [{IDENT}, {IDENT}]",
            "",
            "has 1 meshes but 2 mesh_poses",
        ),
    ],
)
def test_bad_moveit_yaml_names_file_object_and_field(
    tmp_path: Path, obj: str, where: str, why: str
) -> None:
    body = "\n".join("    " + line for line in obj.splitlines()) + "\n"
    path = write(tmp_path / "bad.yaml", moveit_text(body))
    with pytest.raises(SceneError, match=why) as info:
        Scene.from_file(path)
    assert str(info.value).startswith(f"scene file {path}: collision object 'a': {where}")


def test_bad_fixed_frame_transforms(tmp_path: Path) -> None:
    top = "fixed_frame_transforms:\n"
    top += "  - {header: {frame_id: nowhere}, child_frame_id: f, transform: {}}\n"
    path = write(
        tmp_path / "bad.yaml", moveit_text(f"    - {{id: a, primitives: [{GOOD_BOX}]}}\n", top)
    )
    with pytest.raises(SceneError, match=r"fixed_frame_transforms\[0\]: header.frame_id 'nowhere'"):
        Scene.from_file(path)


# -------------------------------------------------------------------------------- .scene

MOVEIT_SCENE = """\
(noname)+
* shelf
0.8 0 0.4
0 0 0.707107 0.707107
2
box
0.3 1 0.02
0 0 -0.2
0 0 0 1
0.5 0.5 0.5 1
cylinder
0.02 0.4
0.1 0 0
1 0 0 0
0 0 0 0
1
grasp_point
0 0 0.1
0 0 0 1
* ball
0 0 1
0 0 0 1
1
sphere
0.1
0 0 0
0 0 0 1
0 0 0 0
0
.
"""

OLD_SCENE = """\
old_cell
* shelf
1
box
0.3 1 0.02
0.8 0 0.2
0 0 0 1
0 0 0 0
* ball
1
sphere
0.1
0 0 1
0 0 0 1
0 0 0 0
.
"""


def test_rviz_scene_as_moveit_writes_it(tmp_path: Path) -> None:
    scene = Scene.from_file(write(tmp_path / "kitchen.scene", MOVEIT_SCENE))
    assert scene.name == "kitchen"  # "(noname)+" is MoveIt's name for an unnamed scene
    assert scene.names == ("shelf/0", "shelf/1", "ball")
    assert scene["shelf/0"].shape == Box((0.3, 1.0, 0.02))
    assert scene["shelf/1"].shape == Cylinder(radius=0.02, length=0.4)  # radius, length
    obj = se3(
        [0.8, 0.0, 0.4], (np.array([0.0, 0.0, 0.707107, 0.707107]) / (0.707107 * S * 2)).tolist()
    )
    assert_pose(scene["shelf/0"].pose, obj * se3([0.0, 0.0, -0.2], [0, 0, 0, 1]), atol=1e-9)
    assert_pose(scene["shelf/1"].pose, obj * se3([0.1, 0.0, 0.0], [1, 0, 0, 0]), atol=1e-9)
    np.testing.assert_allclose(scene["ball"].pose.position, [0.0, 0.0, 1.0])


def test_rviz_scene_old_format(tmp_path: Path) -> None:
    scene = Scene.from_file(write(tmp_path / "old.scene", OLD_SCENE))
    assert scene.name == "old_cell" and scene.names == ("shelf", "ball")
    np.testing.assert_allclose(scene["shelf"].pose.position, [0.8, 0.0, 0.2])
    assert scene["ball"].shape == Sphere(0.1)


def test_rviz_object_given_twice_replaces_it(tmp_path: Path) -> None:
    again = OLD_SCENE.replace("* ball\n1\nsphere\n0.1", "* shelf\n1\nsphere\n0.1")
    scene = Scene.from_file(write(tmp_path / "twice.scene", again))
    assert scene.names == ("shelf",) and scene["shelf"].shape == Sphere(0.1)


@pytest.mark.parametrize(
    ("edit", "line", "why"),
    [
        (
            lambda t: t[: t.index("* ball")],
            19,
            r"ends before the final '\.' line \(the file is truncated\)",
        ),
        (
            lambda t: t[: t.index("0.02 0.4")],
            11,
            r"object 'shelf': shape 1: ends before cylinder radius length",
        ),
        (
            lambda t: t.replace("cylinder", "cone"),
            11,
            r"object 'shelf': shape 1: cone shapes are not supported",
        ),
        (
            lambda t: t.replace("cylinder", "torus"),
            11,
            "shape 1: unknown shape type 'torus'; valid: box",
        ),
        (
            lambda t: t.replace("0.3 1 0.02", "0.3 1 abc"),
            7,
            r"shape 0: box size x y z must be 3 finite numbers, .*entry 2 is a string",
        ),
        (
            lambda t: t.replace("0.3 1 0.02", "0.3 1"),
            8,
            r"shape 0: box size must be 3 positive .*got \(0\.3, 1\.0, 0\.0\)",
        ),
        (
            lambda t: t.replace("0 0 0.707107 0.707107", "0 0 0.7 0.5"),
            4,
            r"object 'shelf': object pose: orientation .* norm 0\.86",
        ),
        (
            lambda t: t.replace("2\nbox", "two\nbox"),
            5,
            r"object 'shelf': the number of shapes must be a count",
        ),
        (
            lambda t: t.replace("* ball", "# ball"),
            20,
            r"unknown marker '#'; expected '\* object_id'",
        ),
    ],
)
def test_bad_rviz_scene_names_file_line_object_and_field(
    tmp_path: Path, edit, line: int, why: str
) -> None:
    path = write(tmp_path / "bad.scene", edit(MOVEIT_SCENE))
    with pytest.raises(SceneError, match=why) as info:
        Scene.from_file(path)
    assert str(info.value).startswith(f"scene file {path}, line {line}: ")


# ------------------------------------------------------------------ property: round trips

sizes = st.floats(1e-3, 5.0, allow_nan=False)
coords = st.floats(-3.0, 3.0, allow_nan=False)
angles = st.floats(-math.pi, math.pi, allow_nan=False)


@st.composite
def obstacles(draw: st.DrawFn, name: str) -> Obstacle:
    kind = draw(st.sampled_from(["box", "sphere", "cylinder", "capsule"]))
    if kind == "box":
        shape: Box | Sphere | Cylinder | Capsule = Box(tuple(draw(sizes) for _ in range(3)))  # type: ignore[arg-type]
    elif kind == "sphere":
        shape = Sphere(draw(sizes))
    else:
        shape = (Cylinder if kind == "cylinder" else Capsule)(draw(sizes), draw(sizes))
    xyz, rpy = [draw(coords) for _ in range(3)], [draw(angles) for _ in range(3)]
    return Obstacle(name, shape, Pose.from_xyz_rpy(xyz, rpy))


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=st.data(), suffix=st.sampled_from(["map.yaml", "list.yaml", "x.scene"]))
def test_random_scenes_round_trip(tmp_path: Path, data: st.DataObject, suffix: str) -> None:
    n = data.draw(st.integers(1, 4))
    scene = Scene([data.draw(obstacles(f"o{k}")) for k in range(n)], name="random")
    path = tmp_path / suffix
    if suffix.endswith(".yaml"):
        scene.to_moveit_yaml(path, style=suffix.split(".")[0])  # type: ignore[arg-type]
    else:
        scene.to_file(path)
    assert_same_scene(without_capsules(scene), Scene.from_file(path), atol=1e-12)


def test_scenes_page_code_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The python blocks of docs/scenes.md run in order in one namespace, and print what the
    page says they print."""
    monkeypatch.chdir(tmp_path)
    text = (Path(__file__).parents[1] / "docs" / "scenes.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert len(blocks) == 3
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"scenes.md block {k + 1}", "exec"), namespace)
    scene = namespace["scene"]
    assert isinstance(scene, Scene) and scene.names[:2] == ("board", "bottle")
    placed = namespace["on_table"]
    assert isinstance(placed, Scene)
    np.testing.assert_allclose(placed["board"].pose.position, [-0.8, 0.0, 1.1], atol=1e-12)
    again = namespace["again"]
    assert isinstance(again, Scene) and again.names[-3:] == ("rail/0", "rail/1", "rail/2")


def test_written_scenes_collide_as_the_original(tmp_path: Path) -> None:
    """A capsule as cylinder + 2 spheres, a mesh file as its triangles: the same clearance."""
    from reftraj import CollisionChecker, Robot

    robot = Robot.load("melfa_rv4frl")
    scene = Scene(name="cell")
    scene.add_capsule("post", 0.05, 0.4, (0.35, 0.25, 0.45), (0.4, 0.3, 0.2))
    cube = Mesh(str(CUBE), (0.2, 0.3, 0.1))
    scene.add(Obstacle("crate", cube, Pose.from_xyz_rpy([0.3, -0.35, 0.3], [0.2, 0.0, 0.7])))
    scene.to_file(tmp_path / "cell.scene")
    scene.to_moveit_yaml(tmp_path / "cell.yaml", style="list")
    checkers = [
        CollisionChecker(robot, s) for s in (scene, Scene.from_file(tmp_path / "cell.scene"))
    ]
    checkers.append(CollisionChecker(robot, Scene.from_file(tmp_path / "cell.yaml")))
    rng = np.random.default_rng(3)
    lower, upper = robot.limits.lower, robot.limits.upper
    for q in rng.uniform(lower, upper, size=(20, robot.nq)):
        original, *written = (c.clearance(q) for c in checkers)
        np.testing.assert_allclose(written, original, rtol=0, atol=1e-6)


def test_moveit_remove_all_and_names_that_look_like_numbers(tmp_path: Path) -> None:
    objects = f"    - {{id: a, primitives: [{GOOD_BOX}]}}\n    - {{id: '', operation: remove}}\n"
    objects += f"    - {{id: b, primitives: [{GOOD_BOX}]}}\n"
    assert Scene.from_file(write(tmp_path / "s.yaml", moveit_text(objects))).names == ("b",)
    # YAML 1.2 (MoveIt, and the reader here) reads a bare 1e-1 or 0o17 as a number
    names = ("1e-1", "0o17", "true", "null", ".5", "yes", "plain")
    scene = Scene([Obstacle(n, Sphere(1.0)) for n in names], name="2e3")
    scene.to_moveit_yaml(tmp_path / "n.yaml")
    back = Scene.from_file(tmp_path / "n.yaml")
    assert back.name == "2e3" and back.names == names


@pytest.mark.parametrize("fmt", ["yaml", "toml"])
def test_package_dirs_must_be_a_list(workspace: Path, fmt: str) -> None:
    path = write(workspace / f"s.{fmt}", (mesh_yaml if fmt == "yaml" else mesh_toml)("x.obj"))
    with pytest.raises(
        SceneError, match=r"package_dirs must be a list of folders, got '.*src' \(one"
    ):
        Scene.from_file(path, package_dirs=str(workspace / "ws" / "src"))  # type: ignore[arg-type]


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    cut=st.integers(0, len(MOVEIT_SCENE)),
    junk=st.sampled_from(["", "x", "-1", "nan", "1e400", "99999999999", "* a", ".", "\n"]),
    keep_tail=st.booleans(),
)
def test_edited_rviz_scene_loads_or_is_a_scene_error(
    tmp_path: Path, cut: int, junk: str, keep_tail: bool
) -> None:
    """Any cut or insertion gives a scene or a SceneError, never another exception."""
    text = MOVEIT_SCENE[:cut] + junk + (MOVEIT_SCENE[cut:] if keep_tail else "")
    path = write(tmp_path / "edited.scene", text)
    try:
        scene = Scene.from_file(path)
    except SceneError as exc:
        assert str(exc).startswith(f"scene file {path}")
    else:
        assert all(isinstance(o, Obstacle) for o in scene)
