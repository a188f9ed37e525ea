"""Episode lengths from the reference: how many steps an episode needs to follow it.

A fixed episode length (the paper's 300 steps, 1.05 s at dt = 3.5 ms) fits the paper's tasks,
whose references take 0.3-0.6 s at full speed, but not a long one: a reference that needs 2.1 s
at full speed cannot be followed in 1.05 s, and the agent never reaches the goal.
:func:`episode_steps_for` derives the length from the reference's Ruckig time (the time-optimal,
jerk-limited motion along it within the robot's limits, :func:`~reftraj.timing.time_parameterize`
in blend mode, the ``rrt-ruckig-blend`` baseline): ``factor`` times that time, never below the
paper's 300 steps. :func:`check_episode_steps` warns (:class:`EpisodeLengthWarning`) when a
length set by hand cannot fit it.
"""

from __future__ import annotations

import math
import warnings

from reftraj.errors import ConfigError, UnknownNameError
from reftraj.limits import as_real
from reftraj.planning.path import Path
from reftraj.sim import DEFAULT_DT, PLANTS
from reftraj.tasks.task import Task

__all__ = [
    "DEFAULT_EPISODE_FACTOR",
    "MIN_EPISODE_STEPS",
    "EpisodeLengthWarning",
    "check_episode_steps",
    "episode_steps_for",
    "reference_time",
]

#: the paper's episode length [steps]: :func:`episode_steps_for` never gives fewer
MIN_EPISODE_STEPS = 300
#: the default multiple of the reference's Ruckig time an episode lasts
DEFAULT_EPISODE_FACTOR = 2.0


class EpisodeLengthWarning(UserWarning):
    """An episode length set by hand is shorter than the reference's Ruckig time."""


def reference_time(task: Task, reference: Path, dt: float = DEFAULT_DT) -> float:
    """The reference's Ruckig time [s].

    The duration of the time-optimal, jerk-limited motion along ``reference`` within the task
    robot's limits, sampled every ``dt`` (blend mode, checked against the task's obstacles: the
    ``rrt-ruckig-blend`` baseline's motion), rest to rest.

    Raises:
        ConfigError: the reference does not match the robot (joint count, position limits).
        PlanningError: Ruckig fails on a segment.
    """
    from reftraj.timing.ruckig import TimingConfig, time_parameterize

    dt = as_real(dt, "dt", positive=True, unit=" [s]")
    if not isinstance(reference, Path):
        raise ConfigError(
            f"reference must be a reftraj Path, got {type(reference).__name__}", input="reference"
        )
    result = time_parameterize(
        reference, task.robot.limits, TimingConfig(mode="blend", dt=dt), checker=task.checker
    )
    return float(sum(result.segment_durations))


def episode_steps_for(
    task: Task,
    reference: Path,
    plant: str,
    factor: float = DEFAULT_EPISODE_FACTOR,
    *,
    dt: float = DEFAULT_DT,
    minimum: int = MIN_EPISODE_STEPS,
) -> int:
    """The episode length [steps] for following ``reference`` on ``task``.

    ``max(minimum, ceil(factor * T / dt))`` with T the reference's Ruckig time
    (:func:`reference_time`): on the paper's tasks (T <= 0.53 s) the paper's 300 steps, on a
    long task ``factor`` times the time the fastest jerk-limited motion along the reference needs.
    The same on every plant (on the velocity plant, which ignores the acceleration limits, the
    agent can be faster than T; the length is then generous).

    Args:
        task: the task (robot limits and obstacles).
        reference: the reference path from the task's start to its goal.
        plant: the simulator's plant (:data:`reftraj.sim.PLANTS`).
        factor: multiple of the Ruckig time, >= 1.
        dt: control period [s], > 0.
        minimum: fewest steps, >= 1 (default: the paper's 300).

    Raises:
        ConfigError: ``factor`` < 1 or not finite, ``dt`` <= 0, ``minimum`` < 1, an unknown
            ``plant`` (UnknownNameError), or a reference that does not match the robot.
    """
    if plant not in PLANTS:
        raise UnknownNameError("plant", str(plant), list(PLANTS), input="plant")
    f = as_real(factor, "factor")
    if f < 1.0:
        raise ConfigError(
            f"factor must be >= 1 (a multiple of the Ruckig time), got {factor!r}",
            input="factor",
            value=factor,
        )
    if isinstance(minimum, bool) or not isinstance(minimum, int) or minimum < 1:
        raise ConfigError(
            f"minimum must be an integer >= 1 [steps], got {minimum!r}",
            input="minimum",
            value=minimum,
        )
    t = reference_time(task, reference, dt)
    # 1e-9: a product that is an integer up to rounding is not one step more
    return max(minimum, math.ceil(f * t / dt - 1e-9))


def check_episode_steps(
    task: Task, reference: Path, steps: int, *, dt: float = DEFAULT_DT, name: str = "max_steps"
) -> float:
    """Warn when ``steps`` periods of ``dt`` cannot fit the reference's Ruckig time.

    Issues :class:`EpisodeLengthWarning` (naming ``name``, the length, the Ruckig time and the
    length :func:`episode_steps_for` would give) when ``steps * dt`` is shorter than the
    reference's Ruckig time; returns that time [s].
    """
    t = reference_time(task, reference, dt)
    if steps * dt < t:
        auto = max(MIN_EPISODE_STEPS, math.ceil(DEFAULT_EPISODE_FACTOR * t / dt - 1e-9))
        warnings.warn(
            f"task {task.name!r}: {name} = {steps} steps ({steps * dt:.3f} s) cannot fit the "
            f"reference, whose fastest motion (Ruckig, within the limits) takes {t:.3f} s: an "
            f"episode reaches the goal only by a shorter way than the reference. Leave the "
            f"length to the reference (max_steps=None: {auto} steps) or set at least "
            f"{math.ceil(t / dt)}",
            EpisodeLengthWarning,
            stacklevel=2,
        )
    return t
