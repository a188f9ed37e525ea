"""Write our own bookshelf task family: the MoveIt YAML scene and the six task files.

Run: ``python benchmarks/make_own_tasks.py [--out reftraj/tasks/data] [--check]``.

The scene (``scenes/own_bookshelf.yaml``) is a two-column, three-row bookcase of our own standing on
the floor in front of a mounting table; the robot's base stands on the table (its top at z = 0,
the robot base frame being the world frame), touching it (the task files allow that pair). The
bookcase is turned 20 deg about z, so every board is a rotated object; the file is written the
way robowflex / MotionBenchMaker write their scenes, with list-style poses
(``position: [x, y, z]``, ``orientation: [x, y, z, w]``).

Each arm (UR5, Panda) gets three goals, each a pose of its tcp frame inside one cube (the tool
axis into the cube), solved by inverse kinematics collision-free with 2 cm clearance from the
obstacles, seeded at the start; the task files record the joint goals (degrees) and, in a
comment, the Cartesian target they solve. ``--check`` only prints the geometry figures
(clearances, whether the straight joint line collides) without writing.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path as FsPath

import numpy as np

from reftraj.collision import CollisionChecker
from reftraj.ik import IKConfig, IKSolver
from reftraj.robot import Robot
from reftraj.scene import Box, Obstacle, Pose, Scene

SCENE_FILE = "scenes/own_bookshelf.yaml"  # relative to the task files

# ------------------------------------------------------------------------- the geometry [m]
BOARD = 0.02  # board thickness
COLUMN = 0.42  # inner width of a column
ROW = 0.28  # board spacing (centre to centre)
DEPTH = 0.32  # depth of the boards
BOTTOM = -0.2  # height of the bottom board's centre (robot base frame)
TABLE = (0.5, 0.5, 0.6)  # mounting table: x, y, height; its top at z = 0
FRONT = 0.55  # distance of the bookcase's front face from the robot base
YAW_DEG = 20.0  # the bookcase's turn about z [deg]
N_COLUMNS, N_ROWS = 2, 3
FLOOR_Z = -TABLE[2]

#: The bookcase frame in the robot's base frame: x into the bookcase (depth), y along its
#: width, z up; origin at the floor, in the middle of the front face.
PLACEMENT = Pose.from_xyz_rpy(
    [FRONT * np.cos(np.radians(YAW_DEG)), FRONT * np.sin(np.radians(YAW_DEG)), FLOOR_Z],
    [0.0, 0.0, np.radians(YAW_DEG)],
)

WIDTH = N_COLUMNS * (COLUMN + BOARD) + BOARD
SIDES_Y = tuple(-WIDTH / 2 + BOARD / 2 + k * (COLUMN + BOARD) for k in range(N_COLUMNS + 1))
SHELVES_Z = tuple(BOTTOM - FLOOR_Z + k * ROW for k in range(N_ROWS + 1))  # in the case frame
TOP_Z = SHELVES_Z[-1] + BOARD / 2


def _boards() -> list[tuple[str, tuple[float, float, float], tuple[float, float, float]]]:
    """(name, size, centre in the bookcase frame) of every board."""
    out = []
    for k, z in enumerate(SHELVES_Z):
        out.append((f"shelf_{k}", (DEPTH, WIDTH, BOARD), (DEPTH / 2, 0.0, z)))
    for k, y in enumerate(SIDES_Y):
        out.append((f"side_{k}", (DEPTH, BOARD, TOP_Z), (DEPTH / 2, y, TOP_Z / 2)))
    out.append(("back", (BOARD, WIDTH, TOP_Z), (DEPTH + BOARD / 2, 0.0, TOP_Z / 2)))
    plinth = SHELVES_Z[0] - BOARD / 2
    out.append(("plinth", (DEPTH, WIDTH, plinth), (DEPTH / 2, 0.0, plinth / 2)))
    return out


def own_scene() -> Scene:
    """The scene in the robot's base frame: the mounting table and the bookcase."""
    scene = Scene(name="own_bookshelf")
    scene.add(Obstacle("table", Box(TABLE), Pose([0.0, 0.0, -TABLE[2] / 2])))  # type: ignore[arg-type]
    for name, size, centre in _boards():
        exact = tuple(round(x, 9) for x in size)  # as written to the file
        scene.add(Obstacle(name, Box(exact), PLACEMENT * Pose(np.array(centre))))
    return scene


def cube(row: int, column: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner of a cube's free inside, in the bookcase frame [m]."""
    lo = (0.0, SIDES_Y[column] + BOARD / 2, SHELVES_Z[row] + BOARD / 2)
    hi = (DEPTH, SIDES_Y[column + 1] - BOARD / 2, SHELVES_Z[row + 1] - BOARD / 2)
    return np.array(lo), np.array(hi)


def into_cube(pitch_deg: float) -> np.ndarray:
    """Tool rotation: z (tool axis) into the bookcase, tilted down by ``pitch_deg``; x down."""
    r = PLACEMENT.rotation
    p = np.radians(pitch_deg)
    z = r @ np.array([np.cos(p), 0.0, -np.sin(p)])
    x = np.cross(r @ np.array([0.0, 1.0, 0.0]), z)
    return np.column_stack([x, np.cross(z, x), z])


# ------------------------------------------------------------------------------ the arms
@dataclass(frozen=True)
class Arm:
    """One arm of the family: its start, the cubes of its goals and how its tool enters."""

    robot: str
    start_deg: tuple[float, ...]
    inset: float  # depth of the tcp behind the front face [m]
    pitch_deg: float  # tool axis tilted down by this much [deg]
    base_link: str  # the link standing on the table (allowed pair)


ARMS = (
    Arm("ur5", (90.0, -90.0, 90.0, -90.0, -90.0, 0.0), 0.06, 30.0, "base_link"),
    Arm("panda", (0.0, -45.0, 0.0, -135.0, 0.0, 90.0, 45.0), 0.10, 0.0, "panda_link0"),
)
#: (row, column) of the three goals; column 0 is on the robot's right.
GOALS = ((0, 0), (1, 1), (2, 0))
LABELS = {(0, 0): "bottom right", (1, 1): "middle left", (2, 0): "top right"}
SHOWN = {"ur5": "UR5", "panda": "Panda"}
CLEARANCE = 0.02  # goals clear the obstacles by this much [m]


def solve_goal(robot: Robot, checker: CollisionChecker, arm: Arm, row: int, column: int):
    """(target position, target rotation, joint goal [rad]) of a cube's goal."""
    lo, hi = cube(row, column)
    local = np.array([arm.inset, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2])
    p = PLACEMENT.rotation @ local + PLACEMENT.position
    r = into_cube(arm.pitch_deg)
    solver = IKSolver(robot, config=IKConfig(restarts=30), checker=checker)
    res = solver.solve(p, r, q_seed=np.radians(arm.start_deg), rng=np.random.default_rng(0))
    if not res.success:
        raise RuntimeError(f"{arm.robot} cube {(row, column)}: {res.message}")
    return p, r, res.q


# ------------------------------------------------------------------------------ the files
def _fmt(xs: object) -> str:
    return "[" + ", ".join(f"{float(x):.9g}" for x in xs) + "]"  # type: ignore[attr-defined]


def scene_yaml(scene: Scene) -> str:
    """The scene as a MoveIt PlanningScene YAML with list-style poses."""
    lines = [
        "# Our own bookshelf scene (reftraj), written by benchmarks/make_own_tasks.py.",
        "# A mounting table (top at z = 0, under the robot's base) and a two-column, three-row",
        f"# bookcase turned {YAW_DEG:g} deg about z, its front face {FRONT} m from the base;",
        f"# cubes {COLUMN} m wide, {ROW - BOARD:.2f} m high, {DEPTH} m deep, boards {BOARD} m.",
        "# Frame: the robot's base frame (z up). Poses list-style: position [x, y, z],",
        "# orientation [x, y, z, w] (the robowflex / MotionBenchMaker style).",
        "name: own_bookshelf",
        "world:",
        "  collision_objects:",
    ]
    for o in scene:
        lines += [
            f"    - id: {o.name}",
            "      header: {frame_id: world}",
            "      primitives:",
            f"        - {{type: box, dimensions: {_fmt(o.shape.size)}}}",  # type: ignore[attr-defined]
            "      primitive_poses:",
            f"        - position: {_fmt(o.pose.position)}",
            f"          orientation: {_fmt(o.pose.quat_xyzw())}",
        ]
    return "\n".join(lines) + "\n"


def task_toml(arm: Arm, k: int, p: np.ndarray, r: np.ndarray, q: np.ndarray, robot: Robot) -> str:
    """The task file of goal ``k`` (1-based) of ``arm``."""
    row, column = GOALS[k - 1]
    quat = Pose(p, r).quat_xyzw()
    return "\n".join(
        [
            f"# {SHOWN[arm.robot]} in front of our own bookshelf (reftraj/tasks/data/{SCENE_FILE}).",
            "# Written by benchmarks/make_own_tasks.py: the goal is the IK solution (collision-free,",
            f"# >= {CLEARANCE * 100:g} cm from the obstacles, seeded at the start) that puts "
            f"{robot.tcp_frame} at",
            f"#   xyz = {_fmt(p)}, quat_xyzw = {_fmt(quat)}",
            f"# inside cube (row {row}, column {column}), the tool axis into the cube.",
            f'name = "{arm.robot}-bookshelf-{k}"',
            f'description = "{SHOWN[arm.robot]} bookshelf {k}: reach into the {LABELS[GOALS[k - 1]]} '
            'cube of our own bookshelf"',
            f'allowed_collisions = [["{arm.base_link}", "table"]]  # the base stands on the table',
            "",
            "[robot]",
            f'name = "{arm.robot}"',
            "",
            "[[scene]]",
            f'file = "{SCENE_FILE}"',
            "",
            "[start]",
            f"deg = {_fmt(np.round(arm.start_deg, 4))}",
            "",
            "[goal]",
            f"deg = {_fmt(np.round(np.degrees(q), 4))}",
            "",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=FsPath, default=FsPath("reftraj/tasks/data"))
    ap.add_argument("--check", action="store_true", help="print the figures, write nothing")
    args = ap.parse_args(argv)
    scene = own_scene()
    files = {SCENE_FILE: scene_yaml(scene)}
    for arm in ARMS:
        robot = Robot.load(arm.robot)
        checker = CollisionChecker(
            robot, scene, margin=CLEARANCE, allowed=[(arm.base_link, "table")]
        )
        plain = CollisionChecker(robot, scene, allowed=[(arm.base_link, "table")])
        start = np.radians(arm.start_deg)
        print(f"{arm.robot}: start clearance {plain.clearance(start) * 1e3:.1f} mm")
        for k, (row, column) in enumerate(GOALS, 1):
            p, r, q = solve_goal(robot, checker, arm, row, column)
            d = plain.distance(q, "scene")
            line = plain.segment_free(start, q)
            print(
                f"  goal {k} cube {(row, column)}: clearance {d.distance * 1e3:.1f} mm {d.pair}, "
                f"straight line {'free' if line else 'collides'}, "
                f"|q - start| {np.linalg.norm(q - start):.2f} rad"
            )
            files[f"{arm.robot}-bookshelf-{k}.toml"] = task_toml(arm, k, p, r, q, robot)
    if not args.check:
        args.out.mkdir(parents=True, exist_ok=True)
        for name, text in files.items():
            (args.out / name).parent.mkdir(parents=True, exist_ok=True)
            (args.out / name).write_text(text, encoding="utf-8")
            print("wrote", args.out / name)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
