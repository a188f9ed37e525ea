"""Our own task family: a UR5 and a Panda in front of our bookshelf (reftraj/tasks/data)."""

from __future__ import annotations

import sys
from pathlib import Path as FsPath

import numpy as np
import pinocchio as pin
import pytest
import yaml
from paper_facts import TASK_NAMES

from reftraj.collision import CollisionChecker
from reftraj.errors import CollisionModelError
from reftraj.scene import Scene
from reftraj.tasks import Task, available_tasks, make_task

ROOT = FsPath(__file__).resolve().parents[1]
DATA = ROOT / "reftraj" / "tasks" / "data"
SCENE = DATA / "scenes" / "own_bookshelf.yaml"
FAMILY = tuple(f"{arm}-bookshelf-{k}" for arm in ("ur5", "panda") for k in (1, 2, 3))
BASE_LINK = {"ur5": "base_link", "panda": "panda_link0"}
sys.path.insert(0, str(ROOT / "benchmarks"))


@pytest.fixture(scope="module")
def family() -> dict[str, Task]:
    return {name: make_task(name) for name in FAMILY}


def test_the_family_is_registered_beside_the_papers_tasks(family):
    names = available_tasks()
    assert names[:7] == TASK_NAMES
    assert set(names[7:]) == set(FAMILY)
    for name, task in family.items():
        arm = name.split("-")[0]
        assert task.robot.name == arm
        assert task.scene.names[0] == "table"
        assert len(task.scene) == 10  # table, 4 shelves, 3 sides, back, plinth
        assert task.checker.allowed == ((BASE_LINK[arm], "table"),)


def test_scene_file_is_moveit_yaml_with_list_poses_and_rotated_boards():
    from make_own_tasks import own_scene, scene_yaml

    text = SCENE.read_text()
    assert text == scene_yaml(own_scene())  # the file is what the generator writes
    assert Scene.from_file(SCENE) == own_scene()
    data = yaml.safe_load(text)
    objects = data["world"]["collision_objects"]
    poses = [o["primitive_poses"][0] for o in objects]
    assert all(len(p["position"]) == 3 and len(p["orientation"]) == 4 for p in poses)
    turned = [o["id"] for o, p in zip(objects, poses, strict=True) if p["orientation"][2] != 0]
    assert len(turned) == 9  # every board of the bookcase, not the table


def test_starts_and_goals_valid_only_with_the_allowed_pair(family):
    for name, task in family.items():
        c = task.checker
        for q in (task.start, task.goal):
            assert c.is_valid(q)
            assert c.clearance(q) >= 0.02, name
        # the base stands on the table: without the allowed pair the scene is refused
        with pytest.raises(CollisionModelError, match="table"):
            CollisionChecker(task.robot, task.scene)


def _cube_of(task: Task, point: np.ndarray) -> tuple[int, int] | None:
    """(row, column) of the bookcase cube whose free inside holds ``point``, else None."""
    shelves = [task.scene[f"shelf_{k}"] for k in range(4)]
    sides = [task.scene[f"side_{k}"] for k in range(3)]
    frame = shelves[0].pose  # the boards share the bookcase's rotation
    local = frame.rotation.T @ (point - frame.position)
    half_depth = shelves[0].shape.size[0] / 2  # type: ignore[attr-defined]
    if not -half_depth < local[0] < half_depth:
        return None
    z = [frame.rotation.T @ (s.pose.position - frame.position) for s in shelves]
    y = [frame.rotation.T @ (s.pose.position - frame.position) for s in sides]
    board = shelves[0].shape.size[2]  # type: ignore[attr-defined]
    rows = [r for r in range(3) if z[r][2] + board / 2 < local[2] < z[r + 1][2] - board / 2]
    cols = [c for c in range(2) if y[c][1] + board / 2 < local[1] < y[c + 1][1] - board / 2]
    return (rows[0], cols[0]) if rows and cols else None


def test_goals_inside_the_shelf_cubes_and_lines_collide(family):
    for arm in ("ur5", "panda"):
        cubes, blocked = set(), 0
        for k in (1, 2, 3):
            task = family[f"{arm}-bookshelf-{k}"]
            model, data = task.robot.model, task.robot.model.createData()
            fid = model.getFrameId(task.robot.tcp_frame)
            found = []
            for q in (task.goal, task.start):
                pin.framesForwardKinematics(model, data, q)
                found.append(_cube_of(task, data.oMf[fid].translation.copy()))
            assert found[0] is not None and found[1] is None, (task.name, found)
            cubes.add(found[0])
            blocked += not task.checker.segment_free(task.start, task.goal)
        assert len(cubes) == 3  # three different cubes
        assert blocked >= 2  # the straight joint line collides for most goals


def test_plan_and_ruckig_baseline_verified(family):
    from reftraj.bench.methods import run_baseline
    from reftraj.planning import plan_reference

    task = family["panda-bookshelf-2"]
    ref = plan_reference(task, np.random.default_rng(0))
    assert task.checker.path_free(ref.path.waypoints)
    result = run_baseline("rrt-ruckig-stop", task, ref.path, max_steps=3000)
    assert result.metrics is not None and result.metrics.success, result.details
    assert result.metrics.time_to_rest >= task.rest_time_bound(0.0035)


def test_docs_page_code_runs():
    """The python blocks of docs/own_tasks.md run, in order, in one namespace."""
    import re

    text = (ROOT / "docs" / "own_tasks.md").read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert blocks
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"own_tasks.md block {k + 1}", "exec"), namespace)
    assert namespace["task"].name == "panda-bookshelf-2"  # type: ignore[attr-defined]


def test_docs_page_shows_the_shipped_task_file():
    """The task file printed on docs/own_tasks.md is the shipped one (comments aside)."""
    text = (ROOT / "docs" / "own_tasks.md").read_text(encoding="utf-8")
    shown = text.split("```toml\n", 1)[1].split("```", 1)[0]
    shipped = (DATA / "ur5-bookshelf-1.toml").read_text(encoding="utf-8")
    assert (
        shown.strip()
        == "\n".join(line for line in shipped.splitlines() if not line.startswith("#")).strip()
    )
