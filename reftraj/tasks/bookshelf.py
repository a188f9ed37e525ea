"""The paper's BookShelf environment: a two-column, three-row bookcase in front of the arm.

Each cube of the bookcase is 500 mm wide, 200 mm high and 300 mm deep (paper, Sec. VI-B). The
bookcase is placed so that the tool centre point of the MELFA RV-4FRL (0.15 m past the flange)
lands on the centre of each cube for the paper's six goal angles: columns at x in [-0.5, 0] and
[0, 0.5] m, front face at y = -0.403 m, back at y = -0.703 m, shelves (20 mm boards) at
z = 0.1, 0.3, 0.5, 0.7 m, on a plinth. Start and goals then clear the boards by ~50 mm, and the
straight joint-space line from the start collides for five of the six goals (tested).
"""

from __future__ import annotations

from reftraj.scene import Scene

__all__ = ["BOOKSHELF_GOALS_DEG", "BOOKSHELF_START_DEG", "bookshelf_scene"]

#: Start angles [deg] of every BookShelf task (paper).
BOOKSHELF_START_DEG = (0.0, 8.0, 131.0, 0.0, 41.0, 180.0)
#: Goal angles [deg] of tasks 1..6: bottom/middle/top left, bottom/middle/top right (paper).
BOOKSHELF_GOALS_DEG = {
    1: (-52.0, 59.0, 106.0, -141.0, 78.0, 170.0),
    2: (-52.0, 28.0, 111.0, -134.0, 60.0, 152.0),
    3: (-52.0, 13.0, 95.0, -111.0, 42.0, 117.0),
    4: (-128.0, 59.0, 106.0, 141.0, 78.0, 190.0),
    5: (-128.0, 28.0, 111.0, 134.0, 60.0, 208.0),
    6: (-128.0, 13.0, 95.0, 111.0, 42.0, 243.0),
}

BOARD = 0.02  # board thickness [m]
FRONT_Y = -0.403  # front face of the bookcase [m]
DEPTH = 0.3  # depth of a cube [m]
SHELF_Z = (0.1, 0.3, 0.5, 0.7)  # board centre heights [m]
SIDE_X = (-0.5, 0.0, 0.5)  # side board centres [m]


def bookshelf_scene() -> Scene:
    """The bookcase and the floor, in the robot's base frame (z up, robot at the origin)."""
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
