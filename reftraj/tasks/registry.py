"""Registry of named tasks: ``make_task("bookshelf-1")``."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

from reftraj.errors import ConfigError, TaskError, UnknownNameError
from reftraj.robot import Robot
from reftraj.tasks.bookshelf import BOOKSHELF_GOALS_DEG, BOOKSHELF_START_DEG, bookshelf_scene
from reftraj.tasks.open_computer import (
    OPEN_COMPUTER_GOAL_DEG,
    OPEN_COMPUTER_START_DEG,
    open_computer_scene,
)
from reftraj.tasks.task import Task

__all__ = ["available_tasks", "make_task", "register_task"]

_FACTORIES: dict[str, Callable[[], Task]] = {}


def register_task(name: str, factory: Callable[[], Task], *, overwrite: bool = False) -> None:
    """Register a task factory under ``name``.

    Register a task factory (called with no argument, returning a :class:`Task`) under
    ``name``.

    Raises:
        ConfigError: ``name`` is not a non-empty string, is taken (unless ``overwrite``), or
            ``factory`` is not callable. (ConfigError is also a ValueError.)
    """
    if not isinstance(name, str) or not name:
        raise ConfigError(
            f"task name must be a non-empty string, got {type(name).__name__} {name!r}",
            input="name",
            value=name,
        )
    if not callable(factory):
        raise ConfigError(
            f"task factory for {name!r} must be callable (returning a Task), got "
            f"{type(factory).__name__}",
            input="factory",
        )
    if name in _FACTORIES and not overwrite:
        raise ConfigError(
            f"task {name!r} is already registered (pass overwrite=True to replace it)",
            input="name",
            value=name,
        )
    _FACTORIES[name] = factory


def available_tasks() -> tuple[str, ...]:
    """Names accepted by :func:`make_task`, in registration order."""
    return tuple(_FACTORIES)


def make_task(name: str) -> Task:
    """Build a registered task (a new Task each call; the robot is loaded once per process).

    Raises:
        TaskError: ``name`` is not a string, or its factory did not return a Task.
        UnknownNameError: the name is not registered; the message lists the valid ones.
    """
    if not isinstance(name, str):
        raise TaskError(
            f"task name must be a string, one of {', '.join(_FACTORIES)}; got "
            f"{type(name).__name__} {name!r}",
            input="name",
            value=name,
        )
    factory = _FACTORIES.get(name)
    if factory is None:
        raise UnknownNameError("task", name, list(_FACTORIES), input="name")
    task = factory()
    if not isinstance(task, Task):
        raise TaskError(
            f"the factory registered for task {name!r} returned {type(task).__name__}, not a Task",
            input="name",
            value=name,
        )
    return task


@cache
def _melfa() -> Robot:
    return Robot.load("melfa_rv4frl")


_LABELS = {
    1: "bottom left",
    2: "middle left",
    3: "top left",
    4: "bottom right",
    5: "middle right",
    6: "top right",
}


def _bookshelf(k: int) -> Callable[[], Task]:
    def factory() -> Task:
        return Task.from_degrees(
            f"bookshelf-{k}",
            _melfa(),
            bookshelf_scene(),
            BOOKSHELF_START_DEG,
            BOOKSHELF_GOALS_DEG[k],
            description=f"BookShelf task {k}: reach the {_LABELS[k]} cube",
        )

    return factory


def _open_computer() -> Task:
    return Task.from_degrees(
        "open-computer",
        _melfa(),
        open_computer_scene(),
        OPEN_COMPUTER_START_DEG,
        OPEN_COMPUTER_GOAL_DEG,
        description="OpenComputer: bring the connector from its tray to the motherboard socket",
    )


for _k in range(1, 7):
    register_task(f"bookshelf-{_k}", _bookshelf(_k))
register_task("open-computer", _open_computer)
