"""The references of :class:`~reftraj.env.ReachEnv`: their checks, starts on them, episode length.

A reference must start at the task's start and end near its goal (the goal is then appended);
an episode may start at one of its subdivision points outside the goal region; with
``EnvConfig.max_steps=None`` the episode length follows from the references' Ruckig time
(:func:`~reftraj.env.episode_length.episode_steps_for`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj.env.episode_length import episode_steps_for
from reftraj.env.reward import PathProgress
from reftraj.errors import ConfigError
from reftraj.planning.path import Path

if TYPE_CHECKING:
    from reftraj.env.reach import ReachEnv

__all__ = ["check_goal_index", "episode_steps", "make_progress", "reference_point"]

FloatArray = NDArray[np.float64]


def make_progress(env: ReachEnv, reference: Path, goal: FloatArray, name: str) -> PathProgress:
    """``reference`` checked against ``env``'s task and ``goal``, subdivided for the reward.

    Raises:
        ConfigError: not a Path, another joint count, a start farther than
            ``start_tolerance`` from the task's start or an end farther than the end tolerance
            from ``goal`` (``name`` in the message).
    """
    if not isinstance(reference, Path):
        raise ConfigError(
            f"{name} must be a reftraj Path, got {type(reference).__name__}", input=name
        )
    if reference.nq != env._n:
        raise ConfigError(f"{name} has {reference.nq} joints, the robot {env._n}", input=name)
    cfg = env.config
    d0 = float(np.linalg.norm(reference.start - env.task.start))
    if d0 > cfg.start_tolerance:
        raise ConfigError(
            f"{name} starts {d0:.4f} rad from the task start (tolerance {cfg.start_tolerance})",
            input=name,
            value=d0,
        )
    d1 = float(np.linalg.norm(reference.end - goal))
    if d1 > cfg.reference_end_tolerance:
        raise ConfigError(
            f"{name} ends {d1:.4f} rad from its goal (tolerance {cfg.reference_end_tolerance})",
            input=name,
            value=d1,
        )
    if d1 > 0.0:
        reference = Path(np.vstack([reference.waypoints, goal]))
    return PathProgress(reference, cfg.reward.path_step, env._max_step)


def check_goal_index(env: ReachEnv, k: Any, name: str) -> int:
    """``k`` as an index of ``env.goals``, or a ConfigError naming ``name``."""
    m = len(env.goals)
    if isinstance(k, bool | np.bool_) or not isinstance(k, int | np.integer):
        raise ConfigError(
            f"{name} must be an int in [0, {m}), got {type(k).__name__} {k!r}",
            input="goal_index",
            value=k,
        )
    if not 0 <= k < m:
        raise ConfigError(f"{name} must be in [0, {m}), got {k}", input="goal_index", value=k)
    return int(k)


def reference_point(env: ReachEnv, prog: PathProgress, u: float) -> FloatArray:
    """The start on the reference for ``u`` in [0, 1).

    The subdivision point at ``floor(u * count)`` among those outside the episode's goal region
    (the task's start when there is none).
    """
    pts = prog.points
    far = np.linalg.norm(pts - env._goal, axis=1) > env._radius
    candidates = np.flatnonzero(far)
    if candidates.size == 0:
        return env.task.start
    return pts[candidates[min(int(u * candidates.size), candidates.size - 1)]].copy()


def episode_steps(env: ReachEnv) -> int:
    """The episode length [actions] of ``env``: ``max_steps``, or from its references.

    With ``max_steps=None``: the longest :func:`episode_steps_for` over the goals, in actions
    of ``action_repeat`` plant steps (rounded up).
    """
    cfg, task = env.config, env.task
    if cfg.max_steps is not None:
        return int(cfg.max_steps)
    tasks = (task if np.array_equal(g, task.goal) else task.with_goal(g) for g in env.goals)
    plant_steps = max(
        episode_steps_for(t, p.reference, cfg.plant, cfg.episode_factor, dt=cfg.dt)
        for t, p in zip(tasks, env._progress, strict=True)
    )
    return -(-plant_steps // cfg.action_repeat)
