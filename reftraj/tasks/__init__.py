"""Tasks: robot + scene + start + goal, task files, the paper's environments and a registry."""

from typing import Any

from reftraj.tasks.bookshelf import BOOKSHELF_GOALS_DEG, BOOKSHELF_START_DEG, bookshelf_scene
from reftraj.tasks.goals import GoalRegion, GoalSample, GoalSet, sample_goals
from reftraj.tasks.open_computer import (
    OPEN_COMPUTER_GOAL_DEG,
    OPEN_COMPUTER_START_DEG,
    open_computer_scene,
)
from reftraj.tasks.registry import (
    available_tasks,
    make_task,
    make_task_file,
    register_task,
    register_task_file,
    resolve_task,
)
from reftraj.tasks.task import (
    DEFAULT_GOAL_RADIUS,
    Task,
    reach_time_bound,
    rest_time_bound,
    velocity_time_bound,
)
from reftraj.tasks.taskfile import (
    EpisodeSettings,
    TaskFile,
    load_task,
    load_task_file,
    write_template,
)


def __getattr__(name: str) -> Any:
    """``episode_steps_for``: the env's (:mod:`reftraj.env.episode_length`), on first use."""
    if name == "episode_steps_for":
        from reftraj.env.episode_length import episode_steps_for

        return episode_steps_for
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "BOOKSHELF_GOALS_DEG",
    "BOOKSHELF_START_DEG",
    "DEFAULT_GOAL_RADIUS",
    "OPEN_COMPUTER_GOAL_DEG",
    "OPEN_COMPUTER_START_DEG",
    "EpisodeSettings",
    "GoalRegion",
    "GoalSample",
    "GoalSet",
    "Task",
    "TaskFile",
    "available_tasks",
    "bookshelf_scene",
    "episode_steps_for",
    "load_task",
    "load_task_file",
    "make_task",
    "make_task_file",
    "open_computer_scene",
    "reach_time_bound",
    "register_task",
    "register_task_file",
    "resolve_task",
    "rest_time_bound",
    "sample_goals",
    "velocity_time_bound",
    "write_template",
]
