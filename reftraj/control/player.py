"""TrajectoryPlayer: play a time-parameterized trajectory as joint-velocity commands."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from reftraj._validate import check_nq
from reftraj.errors import ConfigError
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = ["TrajectoryPlayer"]

FloatArray = NDArray[np.float64]


class TrajectoryPlayer:
    """Plays ``trajectory`` (e.g. a Ruckig time-parameterization of a path) in the simulator.

    At step ``k`` (``k = 0, 1, ...`` since :meth:`reset`) the command is the velocity that
    takes the robot from its current ``q`` to the trajectory's next sample in one period,
    ``(trajectory.q[k + 1] - q) / dt``; it equals ``trajectory.qd[k + 1]`` when tracking is
    perfect, and corrects any deviation (e.g. from velocity clipping) at the next step. After
    the last sample it commands ``(trajectory.q[-1] - q) / dt``, which holds the final position
    (zero when the robot is on it). Commands are not clipped here: the simulator clips them
    and reports it, so an infeasible trajectory shows in the rollout's ``clipped`` counts.

    Args:
        trajectory: the trajectory; its ``dt`` must equal the simulator's.

    Attributes:
        dt: the trajectory's sampling period [s].
    """

    def __init__(self, trajectory: Trajectory) -> None:
        if not isinstance(trajectory, Trajectory):
            raise ConfigError(
                f"trajectory must be a Trajectory, got {type(trajectory).__name__}",
                input="trajectory",
            )
        self.trajectory = trajectory
        self.dt = trajectory.dt
        self._q = trajectory.q
        self._last = len(trajectory) - 1
        self._inv_dt = 1.0 / self.dt
        self._cmd = np.zeros(trajectory.nq)
        self._k = 0
        self._ready = False

    def reset(self, task: Task) -> None:
        """Restart at the trajectory's first sample (step clock 0).

        Raises:
            ConfigError: the trajectory has another joint count than the task's robot.
        """
        check_nq(task.robot.nq, self.trajectory.nq, "trajectory", task)
        self._k = 0
        self._ready = True

    def act(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """Velocity command [rad/s], shape (nq,).

        ``qd`` is unused. The result is an internal buffer that the next call overwrites.
        """
        if not self._ready:
            raise ConfigError("call reset(task) before act()", input="reset")
        k = self._k + 1
        target = self._q[k] if k <= self._last else self._q[self._last]
        np.subtract(target, q, out=self._cmd)
        self._cmd *= self._inv_dt
        self._k = k
        return self._cmd

    def __repr__(self) -> str:
        return f"TrajectoryPlayer({self.trajectory!r})"
