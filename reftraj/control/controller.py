"""Controller: the one interface of everything that moves the robot.

A controller turns the simulator state into a joint-velocity command, one control period at a
time. The PID tracker, the trajectory player and (later) trained policies all implement it, so
one :func:`reftraj.rollout.rollout` runs any of them in the same simulator.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = ["Controller"]

FloatArray = NDArray[np.float64]


@runtime_checkable
class Controller(Protocol):
    """Anything that commands joint velocities from the current state.

    A controller keeps its own step clock: :meth:`reset` sets it to step 0 and each
    :meth:`act` call advances it by one control period. Controllers that need the period
    expose it as an attribute ``dt`` [s]; :func:`reftraj.rollout.rollout` then checks it against
    the simulator's.
    """

    def reset(self, task: Task) -> None:
        """Prepare for a new episode of ``task`` (the robot starts at ``task.start``, at rest).

        Raises:
            ConfigError: the controller does not fit the task (e.g. wrong number of joints).
        """
        ...

    def act(self, q: FloatArray, qd: FloatArray) -> FloatArray:
        """The joint-velocity command [rad/s], shape (nq,), for the current state.

        Args:
            q: current joint positions [rad], shape (nq,).
            qd: current (last executed) joint velocities [rad/s], shape (nq,).

        Returns:
            The command. Controllers may return an internal buffer that the next call
            overwrites: copy it to keep it.
        """
        ...
