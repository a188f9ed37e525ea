"""The paper's OpenComputer environment: reach into an opened desktop computer case.

The arm starts just above a connector tray on the desk (tool pointing down) and must bring the
connector to a socket on the motherboard inside a tower case that stands on the desk with its
side panel removed, the open side facing the robot (tool axis horizontal, -y, at the goal).

Layout (robot base frame, metres): the desk top is at z = 0.2; the case spans
x in [-0.23, 0.23], y in [-0.56, -0.345] (open face at y = -0.345), z in [0.2, 0.68]; the
motherboard lines its back wall; the socket sits on it 20 mm behind the goal's tool centre point
(0, -0.495, 0.445), between two rows of memory modules, under the power supply and above a
graphics card that sticks out of the board, so the tool must come in level through a gap.
"""

from __future__ import annotations

from pathlib import Path

from reftraj.scene import Scene

__all__ = ["OPEN_COMPUTER_GOAL_DEG", "OPEN_COMPUTER_START_DEG", "SCENE_FILE", "open_computer_scene"]

#: Start angles [deg]: just above the connector (paper).
OPEN_COMPUTER_START_DEG = (-47.0, -8.0, 113.0, 0.0, 75.0, -138.0)
#: Goal angles [deg]: near the socket (paper).
OPEN_COMPUTER_GOAL_DEG = (-90.0, -1.0, 138.0, -180.0, 46.0, 88.0)

#: The scene file (the task files ``open-computer.toml`` place it).
SCENE_FILE = Path(__file__).resolve().parent / "data" / "scenes" / "open_computer.toml"


def open_computer_scene() -> Scene:
    """Desk, opened tower case (motherboard, socket, memory, graphics card, power supply) and tray.

    Read from :data:`SCENE_FILE` (a new Scene each call).
    """
    return Scene.from_file(SCENE_FILE)
