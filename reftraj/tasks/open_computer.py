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

from reftraj.scene import Scene

__all__ = ["OPEN_COMPUTER_GOAL_DEG", "OPEN_COMPUTER_START_DEG", "open_computer_scene"]

#: Start angles [deg]: just above the connector (paper).
OPEN_COMPUTER_START_DEG = (-47.0, -8.0, 113.0, 0.0, 75.0, -138.0)
#: Goal angles [deg]: near the socket (paper).
OPEN_COMPUTER_GOAL_DEG = (-90.0, -1.0, 138.0, -180.0, 46.0, 88.0)

WALL = 0.01  # case wall thickness [m]
X0, X1 = -0.23, 0.23  # case extent along x [m]
Y_OPEN, Y_BACK = -0.345, -0.56  # open face and back of the case [m]
Z0, Z1 = 0.2, 0.68  # bottom and top of the case [m]


def open_computer_scene() -> Scene:
    """Desk, opened tower case and connector tray.

    Desk, opened tower case with motherboard, socket, memory, graphics card, power supply,
    and the connector tray under the start pose.
    """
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
