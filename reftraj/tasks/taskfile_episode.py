"""The ``[episode]`` section of a task file: the episode length of training.

``steps`` is an integer or ``"auto"`` (``factor`` times the reference's Ruckig time,
:func:`episode_steps_for`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

from reftraj.errors import ConfigError
from reftraj.limits import as_real, shown

if TYPE_CHECKING:
    from reftraj.planning.path import Path as JointPath
    from reftraj.tasks.task import Task

__all__ = ["DEFAULT_EPISODE_FACTOR", "EPISODE_KEYS", "EpisodeSettings", "episode_steps_for"]

#: Default ``[episode] factor``: the episode lasts this many times the reference's Ruckig time.
DEFAULT_EPISODE_FACTOR = 1.5
#: The keys of ``[episode]``.
EPISODE_KEYS = ("steps", "factor")


@dataclass(frozen=True)
class EpisodeSettings:
    """The episode length of training.

    Attributes:
        steps: env steps per episode, >= 1, or ``"auto"``: ``factor`` times the reference's
            Ruckig time (:func:`episode_steps_for`).
        factor: the multiple of the Ruckig time [-] that ``"auto"`` gives, > 0.
    """

    steps: int | str = "auto"
    factor: float = DEFAULT_EPISODE_FACTOR

    def __post_init__(self) -> None:
        s = self.steps
        if s != "auto" and (isinstance(s, bool) or not isinstance(s, int) or s < 1):
            raise ConfigError(
                f'episode steps must be an integer >= 1 or "auto", got {shown(s)}',
                input="steps",
                value=s,
            )
        object.__setattr__(self, "factor", as_real(self.factor, "factor", positive=True))

    def resolve(self, task: Task, reference: JointPath, plant: str, dt: float) -> int:
        """The episode length [steps] for ``reference``.

        ``steps`` itself (with a :class:`UserWarning` when ``steps * dt`` is shorter than the
        reference's Ruckig time: the episode cannot fit the motion), or the ``"auto"`` length.
        """
        ruckig = reference_time(task, reference, dt)
        if self.steps == "auto":
            return episode_steps_for(task, reference, plant, factor=self.factor, dt=dt)
        steps = int(self.steps)
        if steps * dt < ruckig:
            need = math.ceil(ruckig / dt)
            warnings.warn(
                f"task {task.name!r}: an episode of {steps} steps ({steps * dt:.3f} s) cannot fit "
                f"the reference, whose Ruckig time is {ruckig:.3f} s ({need} steps at dt = "
                f'{dt * 1e3:g} ms); set [episode] steps = "auto" or at least {need}',
                UserWarning,
                stacklevel=2,
            )
        return steps


def reference_time(task: Task, reference: JointPath, dt: float) -> float:
    """The Ruckig time [s] of ``reference``: blended through its waypoints at the robot's limits."""
    from reftraj.timing import TimingConfig, time_parameterize

    timed = time_parameterize(reference, task.robot.limits, TimingConfig(dt=dt), task.checker)
    return float(timed.trajectory.duration)


def episode_steps_for(
    task: Task,
    reference: JointPath,
    plant: str,
    factor: float = DEFAULT_EPISODE_FACTOR,
    *,
    dt: float | None = None,
) -> int:
    """Episode length [steps] for a reference: ``ceil(factor * T / dt)``, at least 1.

    ``T`` is the reference's Ruckig time (:func:`reference_time`: jerk-limited, blended through
    its waypoints at the robot's velocity, acceleration and jerk limits), the time the fastest
    of the baselines takes along it; ``factor`` leaves the learner room to explore around it.

    Args:
        task: the task (its robot's limits and checker).
        reference: the reference path [rad], shape (N, nq).
        plant: the plant of the episode (:data:`reftraj.sim.PLANTS`); every plant gets the same
            length, so the velocity plant's episodes are as long as the executable ones.
        factor: multiple of the Ruckig time, > 0.
        dt: control period [s]; default :data:`reftraj.sim.DEFAULT_DT`.
    """
    from reftraj.sim import DEFAULT_DT, PLANTS

    if plant not in PLANTS:
        from reftraj.errors import UnknownNameError

        raise UnknownNameError("plant", str(plant), list(PLANTS), input="plant")
    f = as_real(factor, "factor", positive=True)
    step = DEFAULT_DT if dt is None else as_real(dt, "dt", positive=True)
    return max(1, math.ceil(f * reference_time(task, reference, step) / step - 1e-9))
