"""The images of a :class:`~reftraj.env.ReachEnv`: its render modes, frames and window.

``"rgb_array"``: an offscreen image of the arm in its scene, the episode's goal marked by a green
ball at its tool centre point, drawn by :class:`reftraj.viz.Renderer` (numpy only); ``"human"``:
that image shown in a matplotlib window (where a display exists).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from reftraj.errors import ConfigError
from reftraj.tasks.task import Task

__all__ = ["RENDER_MODES", "RENDER_SIZE", "EnvView"]

FloatArray = NDArray[np.float64]

#: the render modes of :class:`~reftraj.env.ReachEnv` (besides None: no images)
RENDER_MODES = ("rgb_array", "human")
#: (width, height) [pixels] of the images :meth:`ReachEnv.render` returns
RENDER_SIZE = (480, 360)


def _check_render_mode(mode: Any) -> str | None:
    """``mode`` if it is a valid render mode, else a ConfigError.

    ``mode`` if it is None or one of ReachEnv's render modes, else a ConfigError; "human" also
    needs a display.
    """
    modes = RENDER_MODES
    if mode is not None and mode not in modes:
        raise ConfigError(
            f"render_mode must be None or one of {', '.join(map(repr, modes))}, got {mode!r}",
            input="render_mode",
            value=mode,
        )
    if mode == "human":
        from reftraj.viz.render import has_display

        if not has_display():
            raise ConfigError(
                "render_mode 'human' needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                "use render_mode='rgb_array' for offscreen images",
                input="render_mode",
                value=mode,
            )
    return str(mode) if mode is not None else None


class EnvView:
    """The renderer and the ``"human"`` window of one env, both built when first needed.

    Args:
        task: the env's task (robot, scene, name).
        goals: the env's goals [rad], each (nq,); goal ``k`` is marked at its tool centre point.
        dt: the control period [s]: how long the window shows each image.
    """

    def __init__(self, task: Task, goals: list[FloatArray], dt: float) -> None:
        self._task = task
        self._goals = goals
        self._dt = dt
        self._renderer: Any = None  # a reftraj.viz.Renderer, built at the first frame
        self._window: Any = None  # a reftraj.viz.HumanWindow ("human")
        self._goal_marks: dict[int, FloatArray] = {}  # goal index -> its tool centre point [m]

    def frame(self, q: FloatArray, goal_index: int) -> NDArray[np.uint8]:
        """The (height, width, 3) uint8 image of the arm at ``q``, goal ``goal_index`` marked."""
        robot = self._task.robot
        if self._renderer is None:  # the meshes and the camera, once
            from reftraj.viz import Renderer

            width, height = RENDER_SIZE
            self._renderer = Renderer(robot, self._task.scene, width, height)
        k = goal_index
        if k not in self._goal_marks:
            self._goal_marks[k] = robot.frame_position(self._goals[k])
        image: NDArray[np.uint8] = self._renderer.render(q, goal=self._goal_marks[k])
        return image

    def show(self, q: FloatArray, goal_index: int) -> NDArray[np.uint8]:
        """:meth:`frame`, also shown in the window (opened at the first call)."""
        if self._window is None:
            from reftraj.viz import HumanWindow

            self._window = HumanWindow(f"reftraj: {self._task.name}")
        image = self.frame(q, goal_index)
        self._window.show(image, pause=self._dt)
        return image

    def close(self) -> None:
        """Close the window (if open)."""
        if self._window is not None:
            self._window.close()
            self._window = None
