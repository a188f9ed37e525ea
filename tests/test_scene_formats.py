"""Scenes from other tools: MoveIt YAML (both pose styles, frames, meshes), RViz ``.scene``
files, mesh resources, and ``Scene.transformed``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from reftraj.errors import SceneError
from reftraj.scene import Box, Cylinder, Obstacle, Pose, Scene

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
