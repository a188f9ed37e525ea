"""The shipped task files give exactly the tasks the Python builders of reftraj 0.x built.

The builders (``reftraj/tasks/bookshelf.py`` and ``open_computer.py`` before the tasks became
task files) are kept here verbatim as the reference: same obstacles (shapes and poses to the
bit), start, goal, goal radius, margin, description and robot.
"""

from __future__ import annotations

import numpy as np
import pytest

from reftraj.robot import Robot
from reftraj.scene import Scene
from reftraj.tasks import (
    BOOKSHELF_GOALS_DEG,
    BOOKSHELF_START_DEG,
    OPEN_COMPUTER_GOAL_DEG,
    OPEN_COMPUTER_START_DEG,
    available_tasks,
    make_task,
)
from reftraj.tasks.registry import TASK_DATA, make_task_file
from reftraj.tasks.taskfile import load_task_file

LABELS = {
    1: "bottom left",
    2: "middle left",
    3: "top left",
    4: "bottom right",
    5: "middle right",
    6: "top right",
}
BOARD = 0.02  # board thickness [m]
FRONT_Y = -0.403  # front face of the bookcase [m]
DEPTH = 0.3  # depth of a cube [m]
SHELF_Z = (0.1, 0.3, 0.5, 0.7)  # board centre heights [m]
SIDE_X = (-0.5, 0.0, 0.5)  # side board centres [m]


def bookshelf_scene() -> Scene:
    scene = Scene(name="bookshelf")
    width = SIDE_X[-1] - SIDE_X[0] + BOARD
    y_mid = FRONT_Y - DEPTH / 2
    height = SHELF_Z[-1] - SHELF_Z[0] + BOARD
    z_mid = (SHELF_Z[0] + SHELF_Z[-1]) / 2
    for k, z in enumerate(SHELF_Z):
        scene.add_box(f"shelf_{k}", (width, DEPTH, BOARD), (0.0, y_mid, z))
    for k, x in enumerate(SIDE_X):
        scene.add_box(f"side_{k}", (BOARD, DEPTH, height), (x, y_mid, z_mid))
    scene.add_box("back", (width, BOARD, height), (0.0, FRONT_Y - DEPTH - BOARD / 2, z_mid))
    plinth_h = SHELF_Z[0] - BOARD / 2
    scene.add_box("plinth", (width, DEPTH, plinth_h), (0.0, y_mid, plinth_h / 2))
    scene.add_box("floor", (3.0, 3.0, 0.05), (0.0, 0.0, -0.025 - 0.005))
    return scene


WALL = 0.01  # case wall thickness [m]
X0, X1 = -0.23, 0.23  # case extent along x [m]
Y_OPEN, Y_BACK = -0.345, -0.56  # open face and back of the case [m]
Z0, Z1 = 0.2, 0.68  # bottom and top of the case [m]


def open_computer_scene() -> Scene:
    s = Scene(name="open_computer")
    s.add_box("floor", (3.0, 3.0, 0.05), (0.0, 0.0, -0.03))
    # desk under case and tray: top at z = 0.2
    s.add_box("desk", (0.9, 0.45, 0.03), (0.05, -0.40, 0.185))
    s.add_box("desk_leg", (0.06, 0.06, 0.17), (0.45, -0.58, 0.085))
    w, d, h = X1 - X0, Y_OPEN - Y_BACK, Z1 - Z0
    xm, ym, zm = (X0 + X1) / 2, (Y_OPEN + Y_BACK) / 2, (Z0 + Z1) / 2
    s.add_box("case_bottom", (w, d, WALL), (xm, ym, Z0 + WALL / 2))
    s.add_box("case_top", (w, d, WALL), (xm, ym, Z1 - WALL / 2))
    s.add_box("case_left", (WALL, d, h), (X0 + WALL / 2, ym, zm))
    s.add_box("case_right", (WALL, d, h), (X1 - WALL / 2, ym, zm))
    s.add_box("case_back", (w, WALL, h), (xm, Y_BACK + WALL / 2, zm))
    # inside, on the back wall
    s.add_box("motherboard", (0.40, 0.012, 0.40), (0.0, Y_BACK + WALL + 0.006, 0.43))
    s.add_box("socket", (0.05, 0.025, 0.03), (0.0, -0.5275, 0.445))
    s.add_box("ram_left", (0.012, 0.035, 0.13), (-0.075, -0.52, 0.46))
    s.add_box("ram_right", (0.012, 0.035, 0.13), (0.075, -0.52, 0.46))
    s.add_box("cpu_cooler", (0.09, 0.07, 0.09), (-0.15, -0.50, 0.50))
    s.add_box("graphics_card", (0.30, 0.13, 0.02), (0.02, -0.47, 0.34))
    s.add_box("power_supply", (0.16, 0.14, 0.09), (0.13, -0.48, 0.625))
    s.add_cylinder("cable_bundle", 0.015, 0.30, (-0.20, -0.42, 0.45))
    # the connector waits on a tray under the start pose (tool tip 30 mm above it)
    s.add_box("connector_tray", (0.12, 0.10, 0.04), (0.20, -0.215, 0.235))
    s.add_box("connector", (0.03, 0.02, 0.02), (0.20, -0.215, 0.265))
    return s


#: name -> (scene, start [deg], goal [deg], description): what the Python registry built.
LEGACY = {
    **{
        f"bookshelf-{k}": (
            bookshelf_scene,
            BOOKSHELF_START_DEG,
            BOOKSHELF_GOALS_DEG[k],
            f"BookShelf task {k}: reach the {LABELS[k]} cube",
        )
        for k in range(1, 7)
    },
    "open-computer": (
        open_computer_scene,
        OPEN_COMPUTER_START_DEG,
        OPEN_COMPUTER_GOAL_DEG,
        "OpenComputer: bring the connector from its tray to the motherboard socket",
    ),
}


def test_the_paper_tasks_are_registered_from_the_shipped_files_in_order() -> None:
    assert list(available_tasks())[:7] == list(LEGACY)
    for name in LEGACY:
        assert (TASK_DATA / f"{name}.toml").is_file()


@pytest.mark.parametrize("name", list(LEGACY))
def test_each_shipped_task_equals_the_python_built_one(name: str) -> None:
    make_scene, start_deg, goal_deg, description = LEGACY[name]
    melfa = Robot.load("melfa_rv4frl")
    t = make_task(name)
    assert t.name == name
    assert t.description == description
    assert t.goal_radius == 0.26 and t.margin == 0.0
    np.testing.assert_array_equal(t.start, np.radians(start_deg))
    np.testing.assert_array_equal(t.goal, np.radians(goal_deg))
    old: Scene = make_scene()
    assert t.scene == old
    for a, b in zip(t.scene, old, strict=True):  # to the bit, not np.allclose
        assert a.name == b.name and a.shape == b.shape
        np.testing.assert_array_equal(a.pose.position, b.pose.position)
        np.testing.assert_array_equal(a.pose.rotation, b.pose.rotation)
    r = t.robot
    assert (r.name, r.joint_names, r.tcp_frame) == (melfa.name, melfa.joint_names, melfa.tcp_frame)
    for attr in ("lower", "upper", "velocity", "acceleration", "jerk"):
        np.testing.assert_array_equal(getattr(r.limits, attr), getattr(melfa.limits, attr))
    assert r.disabled_pairs == melfa.disabled_pairs
    assert len(r.collision_model.geometryObjects) == len(melfa.collision_model.geometryObjects)
    # the paper's episode length, the run's plant, no overrides
    tf = make_task_file(name)
    assert tf.episode.steps == 300 and tf.plant is None and not tf.overrides
    assert tf.source == TASK_DATA / f"{name}.toml"
    assert load_task_file(tf.source).text == tf.source.read_text()
