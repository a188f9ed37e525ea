"""Tasks: robot + scene + start + goal, the paper's environments and a registry."""

from reftraj.tasks.bookshelf import BOOKSHELF_GOALS_DEG, BOOKSHELF_START_DEG, bookshelf_scene
from reftraj.tasks.goals import GoalRegion, GoalSample, GoalSet, sample_goals
from reftraj.tasks.open_computer import (
    OPEN_COMPUTER_GOAL_DEG,
    OPEN_COMPUTER_START_DEG,
    open_computer_scene,
)
from reftraj.tasks.registry import available_tasks, make_task, register_task
from reftraj.tasks.task import (
    DEFAULT_GOAL_RADIUS,
    Task,
    reach_time_bound,
    rest_time_bound,
    velocity_time_bound,
)

__all__ = [
    "BOOKSHELF_GOALS_DEG",
    "BOOKSHELF_START_DEG",
    "DEFAULT_GOAL_RADIUS",
    "OPEN_COMPUTER_GOAL_DEG",
    "OPEN_COMPUTER_START_DEG",
    "GoalRegion",
    "GoalSample",
    "GoalSet",
    "Task",
    "available_tasks",
    "bookshelf_scene",
    "make_task",
    "open_computer_scene",
    "reach_time_bound",
    "register_task",
    "rest_time_bound",
    "sample_goals",
    "velocity_time_bound",
]
