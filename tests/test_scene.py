"""Tests for reftraj.scene: shapes, poses, the Scene container and scene files."""

from __future__ import annotations

import math
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from reftraj.errors import SceneError, UnknownNameError
from reftraj.scene import Box, Capsule, Cylinder, Mesh, Obstacle, Pose, Scene, Sphere

DATA = Path(__file__).parent / "data"
CUBE = DATA / "unit_cube.obj"
TOL = 1e-12  # numerical tolerance of pose conversions


def write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


# ------------------------------------------------------------------------------- shapes


def test_shapes_to_coal_types_and_dimensions() -> None:
    box = Box((1.0, 2.0, 3.0)).to_coal()
    assert isinstance(box, coal.Box)
    np.testing.assert_allclose(box.halfSide, [0.5, 1.0, 1.5])
    sphere = Sphere(0.2).to_coal()
    assert isinstance(sphere, coal.Sphere) and sphere.radius == pytest.approx(0.2)
    cyl = Cylinder(0.1, 0.6).to_coal()
    assert isinstance(cyl, coal.Cylinder)
    assert (cyl.radius, cyl.halfLength) == pytest.approx((0.1, 0.3))
    cap = Capsule(0.05, 0.4).to_coal()
    assert isinstance(cap, coal.Capsule)
    assert (cap.radius, cap.halfLength) == pytest.approx((0.05, 0.2))


def test_shapes_coerce_to_floats() -> None:
    assert Box([1, 2, 3]).size == (1.0, 2.0, 3.0)
    assert Box(np.array([1, 2, 3])) == Box((1.0, 2.0, 3.0))
    assert isinstance(Sphere(1).radius, float)


def test_mesh_uses_convex_hull_with_scale() -> None:
    mesh = Mesh(str(CUBE), scale=(2.0, 1.0, 1.0))
    assert Path(mesh.path).is_absolute()
    geom = mesh.to_coal()
    assert isinstance(geom, coal.Convex)
    points = np.asarray(geom.points())
    np.testing.assert_allclose(points.max(axis=0), [1.0, 0.5, 0.5])
    np.testing.assert_allclose(points.min(axis=0), [-1.0, -0.5, -0.5])


def test_mesh_missing_file(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"mesh path.*nope\.stl.*does not exist"):
        Mesh(str(tmp_path / "nope.stl"))


def test_mesh_unreadable_file(tmp_path: Path) -> None:
    bad = write(tmp_path / "bad.stl", "this is not a mesh")
    with pytest.raises(SceneError, match=r"bad\.stl.*cannot be loaded"):
        Mesh(str(bad)).to_coal()


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: Box((1.0, -2.0, 3.0)), "box size"),
        (lambda: Box((1.0, 0.0, 3.0)), "box size"),
        (lambda: Box((1.0, math.nan, 3.0)), "box size"),
        (lambda: Box((1.0, math.inf, 3.0)), "box size"),
        (lambda: Box((1.0, 2.0)), "box size"),
        (lambda: Box(("1", 2.0, 3.0)), "box size"),
        (lambda: Box(1.0), "box size"),
        (lambda: Sphere(0.0), "sphere radius"),
        (lambda: Sphere(-1.0), "sphere radius"),
        (lambda: Sphere(math.nan), "sphere radius"),
        (lambda: Sphere(True), "sphere radius"),
        (lambda: Cylinder(0.1, -1.0), "cylinder length"),
        (lambda: Cylinder(math.nan, 1.0), "cylinder radius"),
        (lambda: Capsule(0.0, 1.0), "capsule radius"),
        (lambda: Capsule(0.1, math.inf), "capsule length"),
        (lambda: Mesh(str(CUBE), scale=(1.0, 0.0, 1.0)), "mesh scale"),
    ],
)
def test_shape_validation_names_field(make, field: str) -> None:
    with pytest.raises(SceneError, match=field):
        make()


def test_shape_error_shows_value() -> None:
    with pytest.raises(SceneError) as info:
        Box([1, -2, 3])
    assert "box size must be 3 positive finite numbers [m], got [1, -2, 3]" in str(info.value)


# --------------------------------------------------------------------------------- pose


def test_pose_identity_and_se3() -> None:
    pose = Pose.identity()
    np.testing.assert_array_equal(pose.position, np.zeros(3))
    np.testing.assert_array_equal(pose.rotation, np.eye(3))
    se3 = Pose.from_xyz_rpy([1.0, 2.0, 3.0], [0.1, 0.2, 0.3]).to_se3()
    assert isinstance(se3, pin.SE3)
    np.testing.assert_allclose(se3.translation, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(se3.rotation, pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), atol=TOL)


def test_pose_rpy_matches_pinocchio_and_round_trips() -> None:
    rng = np.random.default_rng(0)
    for _ in range(20):
        rpy = rng.uniform([-math.pi, -1.5, -math.pi], [math.pi, 1.5, math.pi])
        pose = Pose.from_xyz_rpy(rng.normal(size=3), rpy)
        np.testing.assert_allclose(pose.rotation, pin.rpy.rpyToMatrix(*rpy), atol=TOL)
        np.testing.assert_allclose(pose.rpy(), rpy, atol=1e-9)
        quat = pose.quat_xyzw()
        assert quat[3] >= 0.0 and np.linalg.norm(quat) == pytest.approx(1.0)
        back = Pose.from_xyz_quat(pose.position, quat)
        np.testing.assert_allclose(back.rotation, pose.rotation, atol=TOL)


def test_pose_rpy_is_urdf_convention() -> None:
    # yaw 90 deg maps x to y; roll 90 deg maps y to z
    yaw = Pose.from_xyz_rpy([0, 0, 0], [0.0, 0.0, math.pi / 2])
    np.testing.assert_allclose(yaw.rotation @ [1, 0, 0], [0, 1, 0], atol=TOL)
    roll = Pose.from_xyz_rpy([0, 0, 0], [math.pi / 2, 0.0, 0.0])
    np.testing.assert_allclose(roll.rotation @ [0, 1, 0], [0, 0, 1], atol=TOL)


def test_pose_from_quat_normalises() -> None:
    s = math.sqrt(0.5)
    pose = Pose.from_xyz_quat([0, 0, 0], [0.0, 0.0, 3 * s, 3 * s])  # yaw 90 deg, norm 3
    np.testing.assert_allclose(pose.rpy(), [0.0, 0.0, math.pi / 2], atol=TOL)
    np.testing.assert_allclose(pose.quat_xyzw(), [0.0, 0.0, s, s], atol=TOL)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Pose.from_xyz_quat([0, 0, 0], [0, 0, 0, 0]), "quat_xyzw must be a non-zero"),
        (lambda: Pose.from_xyz_quat([0, 0, 0], [0, 0, 1]), "quat_xyzw must be 4"),
        (lambda: Pose.from_xyz_rpy([0, 0], [0, 0, 0]), "position must be 3"),
        (lambda: Pose.from_xyz_rpy([0, 0, math.nan]), "position must be 3 finite"),
        (lambda: Pose.from_xyz_rpy([0, 0, 0], [0, 0]), "rpy must be 3"),
        (lambda: Pose(np.zeros(3), np.diag([1.0, 1.0, -1.0])), "det \\+1"),
        (lambda: Pose(np.zeros(3), 2 * np.eye(3)), "orthonormal"),
        (lambda: Pose(np.zeros(3), np.eye(2)), "3x3"),
        (lambda: Pose(np.zeros(3), "eye"), "3x3"),
    ],
)
def test_pose_validation(make, match: str) -> None:
    with pytest.raises(SceneError, match=match):
        make()


def test_pose_reorthonormalises_small_error_and_is_immutable() -> None:
    rotation = pin.rpy.rpyToMatrix(0.1, 0.2, 0.3) + 1e-8
    pose = Pose(np.zeros(3), rotation)
    np.testing.assert_allclose(pose.rotation.T @ pose.rotation, np.eye(3), atol=1e-14)
    with pytest.raises(ValueError):
        pose.position[0] = 1.0


def test_pose_equality_and_composition() -> None:
    a = Pose.from_xyz_rpy([0.1, 0.2, 0.3], [0.3, -0.2, 1.0])
    assert a == Pose.from_xyz_quat([0.1, 0.2, 0.3], a.quat_xyzw())
    assert a != Pose.from_xyz_rpy([0.1, 0.2, 0.3 + 1e-3], [0.3, -0.2, 1.0])
    b = Pose.from_xyz_rpy([-1.0, 0.5, 2.0], [1.0, 0.4, -0.7])
    expected = a.to_se3() * b.to_se3()
    ab = a * b
    np.testing.assert_allclose(ab.position, expected.translation, atol=TOL)
    np.testing.assert_allclose(ab.rotation, expected.rotation, atol=TOL)
    np.testing.assert_allclose(a.translated([1, 0, 0]).position, [1.1, 0.2, 0.3])


# ------------------------------------------------------------------------------ obstacle


@pytest.mark.parametrize("name", ["", "   ", None, 3])
def test_obstacle_bad_name(name) -> None:
    with pytest.raises(SceneError, match="obstacle name"):
        Obstacle(name, Sphere(0.1))


def test_obstacle_bad_shape_and_pose() -> None:
    with pytest.raises(SceneError, match="shape must be"):
        Obstacle("a", coal.Sphere(0.1))  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="pose must be a Pose"):
        Obstacle("a", Sphere(0.1), pin.SE3.Identity())  # type: ignore[arg-type]


# --------------------------------------------------------------------------------- scene


def make_scene() -> Scene:
    scene = Scene(name="cell")
    scene.add_box("table", (0.8, 1.2, 0.05), (0.6, 0.0, 0.4))
    scene.add_sphere("ball", 0.05, (0.4, -0.2, 0.45))
    scene.add_cylinder("post", 0.02, 0.5, (0.4, 0.0, 0.25), rpy=(0.0, 0.3, 0.0))
    scene.add_capsule("bar", 0.03, 0.4, (0.2, 0.3, 0.5), rpy=(0.1, 0.2, 0.3))
    return scene


def test_scene_add_query_remove_revision() -> None:
    scene = make_scene()
    assert len(scene) == 4 and scene.revision == 4
    assert scene.names == ("table", "ball", "post", "bar")
    assert [o.name for o in scene] == list(scene.names)
    assert "ball" in scene and "nope" not in scene
    assert scene["post"].shape == Cylinder(0.02, 0.5)
    np.testing.assert_allclose(scene["post"].pose.rpy(), [0.0, 0.3, 0.0], atol=TOL)
    removed = scene.remove("ball")
    assert removed.shape == Sphere(0.05)
    assert scene.names == ("table", "post", "bar") and scene.revision == 5
    added = scene.add(Obstacle("ball", Sphere(0.1)))
    assert scene["ball"] is added and scene.revision == 6
    assert scene.names[-1] == "ball"


def test_scene_duplicate_name() -> None:
    scene = make_scene()
    with pytest.raises(SceneError, match="already has an obstacle named 'table'"):
        scene.add_sphere("table", 0.1, (0, 0, 0))
    assert scene.revision == 4


def test_scene_unknown_name() -> None:
    scene = make_scene()
    for action in (scene.remove, scene.__getitem__):
        with pytest.raises(UnknownNameError, match="unknown obstacle 'nope'") as info:
            action("nope")
        assert isinstance(info.value, KeyError)
        assert info.value.valid == ("ball", "bar", "post", "table")
    assert scene.revision == 4


def test_scene_copy_and_translated() -> None:
    scene = make_scene()
    copy = scene.copy()
    assert copy == scene and copy is not scene
    copy.remove("table")
    assert "table" in scene
    moved = scene.translated((1.0, 0.0, -0.5))
    assert moved.names == scene.names and moved.name == "cell"
    for a, b in zip(scene, moved, strict=True):
        np.testing.assert_allclose(b.pose.position, a.pose.position + np.array([1.0, 0.0, -0.5]))
        np.testing.assert_array_equal(b.pose.rotation, a.pose.rotation)
        assert a.shape == b.shape
    with pytest.raises(SceneError, match="offset"):
        scene.translated((1.0, 0.0))


def test_scene_rejects_non_obstacle_and_bad_name() -> None:
    with pytest.raises(SceneError, match="expected an Obstacle"):
        Scene().add(Sphere(0.1))  # type: ignore[arg-type]
    with pytest.raises(SceneError, match="scene name"):
        Scene(name=" ")


# ---------------------------------------------------------------------------- TOML files


def assert_same_scene(a: Scene, b: Scene) -> None:
    assert a.name == b.name and a.names == b.names
    for x, y in zip(a, b, strict=True):
        assert x.shape == y.shape
        np.testing.assert_allclose(x.pose.position, y.pose.position, rtol=0, atol=1e-9)
        np.testing.assert_allclose(x.pose.rotation, y.pose.rotation, rtol=0, atol=1e-9)


def test_toml_round_trip(tmp_path: Path) -> None:
    scene = make_scene()
    scene.add(Obstacle("cube", Mesh(str(CUBE), (0.5, 0.5, 2.0)), Pose.from_xyz_rpy([0, 1, 0])))
    path = tmp_path / "sub" / "cell.toml"
    scene.to_file(path)
    text = path.read_text()
    assert "quat_xyzw" in text and "rpy_deg" not in text
    loaded = Scene.from_file(path)
    assert_same_scene(scene, loaded)
    assert loaded == scene
    assert loaded["cube"].shape.path == str(CUBE.resolve())  # type: ignore[union-attr]
    assert Scene.from_dict(scene.to_dict(base_dir=tmp_path), base_dir=tmp_path) == scene


def test_toml_human_written(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "cube.obj").write_bytes(CUBE.read_bytes())
    path = write(
        tmp_path / "shelf.toml",
        """
name = "bookshelf"
[[obstacle]]
name = "shelf_0"
type = "box"
size = [1.0, 0.3, 0.02]
position = [0.0, -0.55, 0.1]
rpy_deg = [0, 0, 90]
[[obstacle]]
name = "ball"
type = "sphere"
radius = 0.05
[[obstacle]]
name = "post"
type = "capsule"
radius = 0.02
length = 0.5
quat_xyzw = [0, 0, 0, 2]
[[obstacle]]
name = "bracket"
type = "mesh"
path = "meshes/cube.obj"
""",
    )
    scene = Scene.from_file(path)
    assert scene.name == "bookshelf" and scene.names == ("shelf_0", "ball", "post", "bracket")
    shelf = scene["shelf_0"]
    assert shelf.shape == Box((1.0, 0.3, 0.02))
    np.testing.assert_allclose(shelf.pose.position, [0.0, -0.55, 0.1])
    np.testing.assert_allclose(shelf.pose.rpy(), [0.0, 0.0, math.pi / 2], atol=TOL)
    assert scene["ball"].pose == Pose.identity()
    assert scene["post"].shape == Capsule(0.02, 0.5) and scene["post"].pose == Pose.identity()
    bracket = scene["bracket"].shape
    assert isinstance(bracket, Mesh) and bracket.scale == (1.0, 1.0, 1.0)
    assert Path(bracket.path) == (tmp_path / "meshes" / "cube.obj").resolve()


def obstacle_toml(body: str) -> str:
    return f'name = "s"\n[[obstacle]]\nname = "shelf_0"\n{body}\n'


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ('type = "cone"\nsize = [1, 1, 1]', "unknown type 'cone'; valid types are: box, sphere"),
        ("size = [1, 1, 1]", "unknown type None"),
        (
            'type = "box"\nsize = [1, 2]',
            r"size must be 3 positive finite numbers \[m\], got \[1, 2\]",
        ),
        ('type = "box"\nsize = [1, -2, 3]', r"got \[1, -2, 3\]"),
        ('type = "box"\nsize = [1, 0, 3]', "size must be 3 positive"),
        ('type = "box"\nsize = [1, nan, 3]', "size must be 3 positive"),
        ('type = "sphere"\nradius = -0.1', "sphere radius must be a positive"),
        ('type = "cylinder"\nradius = 0.1', "cylinder needs key 'length'"),
        ('type = "box"', "box needs key 'size'"),
        ('type = "sphere"\nradius = 0.1\nsize = [1, 1, 1]', r"unknown keys \['size'\]"),
        ('type = "sphere"\nradius = 0.1\nquat_xyzw = [0, 0, 0, 0]', "non-zero quaternion"),
        ('type = "sphere"\nradius = 0.1\nrpy_deg = [0, 0]', "rpy_deg must be 3"),
        ('type = "sphere"\nradius = 0.1\nposition = [0, 0]', "position must be 3"),
        (
            'type = "sphere"\nradius = 0.1\nrpy_deg = [0, 0, 0]\nquat_xyzw = [0, 0, 0, 1]',
            "either rpy_deg or quat_xyzw",
        ),
        ('type = "mesh"\npath = "missing.stl"', "missing.stl.*does not exist"),
    ],
)
def test_toml_bad_obstacle(tmp_path: Path, body: str, match: str) -> None:
    path = write(tmp_path / "x.toml", obstacle_toml(body))
    with pytest.raises(SceneError, match=match) as info:
        Scene.from_file(path)
    assert f"scene file {path}: obstacle 'shelf_0': " in str(info.value)


def test_toml_bad_files(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"scene file .*missing\.toml does not exist"):
        Scene.from_file(tmp_path / "missing.toml")
    bad = write(tmp_path / "bad.toml", "name = \n[[obstacle")
    with pytest.raises(SceneError, match=r"bad\.toml is not valid TOML"):
        Scene.from_file(bad)
    dup = write(
        tmp_path / "dup.toml",
        obstacle_toml('type = "sphere"\nradius = 0.1')
        + obstacle_toml('type = "sphere"\nradius = 1')[10:],
    )
    with pytest.raises(SceneError, match=r"dup\.toml: obstacle 'shelf_0': .*already has"):
        Scene.from_file(dup)
    extra = write(tmp_path / "extra.toml", 'name = "s"\nobstacles = []\n')
    with pytest.raises(SceneError, match=r"extra\.toml: unknown keys \['obstacles'\]"):
        Scene.from_file(extra)
    unnamed = write(tmp_path / "unnamed.toml", '[[obstacle]]\ntype = "sphere"\nradius = 1\n')
    with pytest.raises(SceneError, match=r"obstacle #0: obstacle name must be a non-empty"):
        Scene.from_file(unnamed)


def test_bad_suffix(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"unsupported suffix '\.json'; supported: \.toml, \.yaml"):
        Scene.from_file(tmp_path / "scene.json")
    with pytest.raises(SceneError, match=r"unsupported suffix '\.json'.*\(to write\)"):
        make_scene().to_file(tmp_path / "scene.json")
    assert not (tmp_path / "scene.json").exists()


def test_to_file_failure_leaves_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "cell.toml"
    make_scene().to_file(path)
    before = path.read_bytes()
    # unserializable state: the text is built before anything is written
    monkeypatch.setattr(Scene, "to_dict", lambda self, base_dir=None: {"name": object()})
    with pytest.raises(SceneError, match=r"cannot write scene file .*cell\.toml"):
        Scene(name="other").to_file(path)
    monkeypatch.undo()
    # failure at the final rename
    import reftraj._io as io_mod

    def fail(src: str, dst: str) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(io_mod.os, "replace", fail)
    with pytest.raises(SceneError, match="disk full"):
        Scene(name="other").to_file(path)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cell.toml"]  # no temp file left


def test_to_file_bad_path(tmp_path: Path) -> None:
    blocker = write(tmp_path / "file", "not a folder")
    with pytest.raises(SceneError, match="cannot write scene file"):
        make_scene().to_file(blocker / "cell.toml")
    assert blocker.read_text() == "not a folder"


# -------------------------------------------------------------------------- MoveIt YAML


def test_moveit_yaml_loads_with_composed_poses() -> None:
    scene = Scene.from_file(DATA / "moveit_scene.yaml")
    assert scene.name == "melfa_cell"
    assert scene.names == ("table", "bottle", "ball", "bracket/0", "bracket/1")
    table = scene["table"]
    assert table.shape == Box((0.8, 1.2, 0.05))
    np.testing.assert_allclose(table.pose.position, [0.6, 0.0, 0.4], atol=TOL)
    bottle = scene["bottle"]
    assert bottle.shape == Cylinder(radius=0.04, length=0.3)  # MoveIt order: height, radius
    np.testing.assert_allclose(bottle.pose.position, [0.5, 0.3, 0.55], atol=TOL)
    assert scene["ball"].shape == Sphere(0.05)
    # bracket: object pose (yaw 90 deg) composed with each primitive pose
    s = math.sqrt(0.5)
    obj = pin.XYZQUATToSE3(np.array([0.3, 0.5, 0.6, 0.0, 0.0, s, s]))
    prims = [
        pin.XYZQUATToSE3(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0])),
        pin.XYZQUATToSE3(np.array([0.0, 0.0, 0.05, s, 0.0, 0.0, s])),
    ]
    for k, prim in enumerate(prims):
        expected = obj * prim
        pose = scene[f"bracket/{k}"].pose
        np.testing.assert_allclose(pose.position, expected.translation, atol=TOL)
        np.testing.assert_allclose(pose.rotation, expected.rotation, atol=TOL)
    np.testing.assert_allclose(scene["bracket/0"].pose.position, [0.3, 0.6, 0.6], atol=TOL)
    assert scene["bracket/1"].shape == Box((0.2, 0.1, 0.02))


def test_moveit_dict_top_level_collision_objects() -> None:
    data = {
        "collision_objects": [
            {
                "id": "box",
                "primitives": [{"type": "box", "dimensions": [1, 1, 1]}],
                "operation": "ADD",
            }
        ]
    }
    scene = Scene.from_moveit_dict(data, name="mine")
    assert scene.name == "mine" and scene["box"].pose == Pose.identity()


def moveit_object(**fields) -> dict:
    obj = {
        "id": "thing",
        "primitives": [{"type": "box", "dimensions": [1.0, 1.0, 1.0]}],
        "primitive_poses": [{"position": {"x": 0, "y": 0, "z": 0}}],
    }
    obj.update(fields)
    return {"world": {"collision_objects": [obj]}}


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        (
            {"primitives": [{"type": "cone", "dimensions": [1, 1]}]},
            "cone primitives are not supported",
        ),
        ({"primitives": [{"type": 4, "dimensions": [1, 1]}]}, "cone primitives are not supported"),
        ({"primitives": [{"type": "torus", "dimensions": [1]}]}, "unknown primitive type 'torus'"),
        ({"primitives": [{"type": 3, "dimensions": [1, 1, 1]}]}, r"\[height, radius\] must be 2"),
        ({"primitives": [{"type": 2, "dimensions": [-1]}]}, "sphere dimensions .* positive"),
        ({"primitives": [{"type": 1, "dimensions": [1, math.nan, 1]}]}, "box dimensions"),
        ({"meshes": [{"vertices": []}]}, r"meshes\[0\]: mesh needs a 'triangles' list"),
        ({"planes": [{"coef": [0, 0, 1, 0]}]}, "planes in MoveIt YAML are not supported"),
        ({"operation": 3}, "operation 3 is not supported"),
        ({"primitives": [], "primitive_poses": None}, "non-empty 'primitives' or 'meshes'"),
        ({"primitive_poses": []}, "1 primitives but 0 primitive_poses"),
        (
            {"pose": {"orientation": {"x": 0, "y": 0, "z": 0, "w": 0}}},
            r"pose: orientation \(x, y, z, w\) must be a unit quaternion .*norm 0",
        ),
        ({"pose": {"position": {"x": 0, "y": 0, "Z": 1}}}, r"pose: unknown keys \['Z'\]"),
        ({"pose": [0, 0, 0]}, "pose must be {position"),
        ({"id": ""}, "id must be a non-empty string"),
    ],
)
def test_moveit_bad_objects(fields: dict, match: str) -> None:
    with pytest.raises(SceneError, match=match) as info:
        Scene.from_moveit_dict(moveit_object(**fields), source="scene file m.yaml")
    assert str(info.value).startswith("scene file m.yaml: collision object ")


def test_moveit_bad_files(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match=r"missing\.yaml does not exist"):
        Scene.from_file(tmp_path / "missing.yaml")
    bad = write(tmp_path / "bad.yml", "world: {collision_objects: [\n  - id: a\n")
    with pytest.raises(SceneError, match=r"bad\.yml is not valid YAML"):
        Scene.from_file(bad)
    flat = write(tmp_path / "flat.yaml", "- 1\n- 2\n")
    with pytest.raises(SceneError, match=r"flat\.yaml: expected a mapping at the top level"):
        Scene.from_file(flat)
    empty = write(tmp_path / "empty.yaml", "name: x\n")
    with pytest.raises(SceneError, match=r"empty\.yaml: expected a 'world.collision_objects'"):
        Scene.from_file(empty)
    dup = write(
        tmp_path / "dup.yaml",
        "collision_objects:\n"
        + "  - {id: a, primitives: [{type: sphere, dimensions: [0.1]}]}\n" * 2,
    )
    with pytest.raises(SceneError, match=r"dup\.yaml: collision object 'a': .*already has"):
        Scene.from_file(dup)
