"""The paper's BookShelf environment: a two-column, three-row bookcase in front of the arm.

Each cube of the bookcase is 500 mm wide, 200 mm high and 300 mm deep (paper, Sec. VI-B). The
bookcase is placed so that the tool centre point of the MELFA RV-4FRL (0.15 m past the flange)
lands on the centre of each cube for the paper's six goal angles: columns at x in [-0.5, 0] and
[0, 0.5] m, front face at y = -0.403 m, back at y = -0.703 m, shelves (20 mm boards) at
z = 0.1, 0.3, 0.5, 0.7 m, on a plinth. Start and goals then clear the boards by ~50 mm, and the
straight joint-space line from the start collides for five of the six goals (tested).
"""

from __future__ import annotations

from pathlib import Path

from reftraj.scene import Scene

__all__ = ["BOOKSHELF_GOALS_DEG", "BOOKSHELF_START_DEG", "SCENE_FILE", "bookshelf_scene"]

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

#: The scene file (the task files ``bookshelf-1.toml`` .. ``bookshelf-6.toml`` place it).
SCENE_FILE = Path(__file__).resolve().parent / "data" / "scenes" / "bookshelf.toml"


def bookshelf_scene() -> Scene:
    """The bookcase and the floor, in the robot's base frame (z up, robot at the origin).

    Read from :data:`SCENE_FILE` (a new Scene each call).
    """
    return Scene.from_file(SCENE_FILE)
