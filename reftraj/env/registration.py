"""Gymnasium registration of the paper's environments.

After ``import reftraj``, ``gymnasium.make(id)`` works for:

* ``reftraj/BookShelf-1-v0`` .. ``reftraj/BookShelf-6-v0`` and ``reftraj/OpenComputer-v0``:
  the task with an RRT-Connect + shortcut reference planned with ``reference_seed``;
* ``reftraj/BookShelfGoals-v0``: goal-conditioned BookShelf task 2, goals sampled by inverse
  kinematics in a W x H mm rectangle in the task-2 cube (default 100 x 100 mm, 10 goals), each
  with its own reference.

Keyword arguments of ``gymnasium.make`` reach :func:`make_reach_env`
(e.g. ``config=EnvConfig(...)``,
``reference_seed=3``, ``render_mode="rgb_array"``). ``gymnasium.make_vec(id, num_envs=4)``
vectorizes them.

Every id is registered with ``max_episode_steps`` = ``EnvConfig().max_steps`` (300): its
``spec.max_episode_steps`` is set and ``gymnasium.make`` wraps the env in Gymnasium's
``TimeLimit``, which truncates the episode (``gymnasium.make(id, max_episode_steps=100)`` for a
shorter one). The env keeps its own limit, ``EnvConfig.max_steps`` (the length of a bare
:class:`ReachEnv`, the same 300 by default): an episode ends at the smaller of the two, so a
longer one needs both (``max_episode_steps=500, max_steps=500``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from reftraj.env.reach import EnvConfig, ReachEnv
from reftraj.errors import UnknownNameError
from reftraj.tasks import make_task

__all__ = [
    "ENV_IDS",
    "MAX_EPISODE_STEPS",
    "make_env",
    "make_goal_env",
    "make_reach_env",
    "register_envs",
]

ENV_IDS: dict[str, str] = {f"reftraj/BookShelf-{k}-v0": f"bookshelf-{k}" for k in range(1, 7)}
ENV_IDS["reftraj/OpenComputer-v0"] = "open-computer"
GOAL_ENV_ID = "reftraj/BookShelfGoals-v0"


def make_reach_env(
    task: str,
    config: EnvConfig | None = None,
    reference_seed: int = 0,
    render_mode: str | None = None,
    **kwargs: Any,
) -> ReachEnv:
    """A :class:`ReachEnv` for a registered task.

    Its reference planned by RRT-Connect + shortcutting with ``reference_seed``. ``kwargs`` go to
    :class:`EnvConfig` when ``config`` is None; ``render_mode``: see :class:`ReachEnv`.
    """
    from reftraj.planning.reference import plan_reference

    t = make_task(task)
    ref = plan_reference(t, np.random.default_rng(reference_seed))
    cfg = config or EnvConfig(**kwargs)
    return ReachEnv(t, ref.path, cfg, render_mode=render_mode)


def make_goal_env(
    task: str = "bookshelf-2",
    width_mm: float = 100.0,
    height_mm: float = 100.0,
    n_goals: int = 10,
    goal_seed: int = 0,
    reference_seed: int = 0,
    config: EnvConfig | None = None,
    render_mode: str | None = None,
) -> ReachEnv:
    """Goal-conditioned env with ``n_goals`` IK goals around the task's goal.

    Goal-conditioned env: ``n_goals`` IK goals in a W x H mm rectangle around the task's goal
    (see :mod:`reftraj.tasks.goals`), each with its own planned reference; ``render_mode``: see
    :class:`ReachEnv`.
    """
    from dataclasses import replace

    from reftraj.planning.reference import plan_reference
    from reftraj.tasks.goals import GoalRegion, sample_goals

    base = make_task(task)
    goal_set = sample_goals(
        base, n_goals, np.random.default_rng(goal_seed), GoalRegion(width_mm, height_mm)
    )
    rng = np.random.default_rng(reference_seed)
    goals = [(t.goal, plan_reference(t, rng).path) for t in goal_set.tasks()]
    cfg = config or EnvConfig(goal_conditioned=True)
    if not cfg.goal_conditioned:
        cfg = replace(cfg, goal_conditioned=True)
    return ReachEnv(base, config=cfg, goals=goals, render_mode=render_mode)


# gymnasium.make reads an entry point's render modes from its ``metadata`` (then it validates
# ``render_mode`` and supports ``"rgb_array_list"`` through its RenderCollection wrapper)
for _factory in (make_reach_env, make_goal_env):
    _factory.__dict__["metadata"] = ReachEnv.metadata


#: ``spec.max_episode_steps`` of the registered ids (Gymnasium's TimeLimit truncates there)
MAX_EPISODE_STEPS = EnvConfig().max_steps


def register_envs() -> None:
    """Register every reftraj environment id with Gymnasium (idempotent).

    Each with ``max_episode_steps`` = :data:`MAX_EPISODE_STEPS`.
    """
    for env_id, task in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(
                env_id,
                entry_point="reftraj.env.registration:make_reach_env",
                kwargs={"task": task},
                max_episode_steps=MAX_EPISODE_STEPS,
                disable_env_checker=False,
            )
    if GOAL_ENV_ID not in gym.registry:
        gym.register(
            GOAL_ENV_ID,
            entry_point="reftraj.env.registration:make_goal_env",
            max_episode_steps=MAX_EPISODE_STEPS,
        )


def make_env(env_id: str, **kwargs: Any) -> gym.Env[Any, Any]:
    """``gymnasium.make`` for reftraj ids, with an error listing the valid ids on a typo."""
    register_envs()
    valid = [*ENV_IDS, GOAL_ENV_ID]
    if env_id not in valid:
        raise UnknownNameError("environment id", env_id, valid, input="env_id")
    return gym.make(env_id, **kwargs)
