"""Registry of named tasks: ``make_task("bookshelf-1")``."""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

from reftraj.errors import UnknownNameError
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
    """Register a task factory under ``name`` (a ValueError if taken, unless ``overwrite``)."""
    if name in _FACTORIES and not overwrite:
        raise ValueError(f"task {name!r} is already registered")
    _FACTORIES[name] = factory


def available_tasks() -> tuple[str, ...]:
    """Names accepted by :func:`make_task`, in registration order."""
    return tuple(_FACTORIES)


def make_task(name: str) -> Task:
    """Build a registered task (a new Task each call; the robot is loaded once per process).

    Raises:
        UnknownNameError: the name is not registered; the message lists the valid ones.
    """
    factory = _FACTORIES.get(name)
    if factory is None:
        raise UnknownNameError("task", name, list(_FACTORIES), input="name")
    return factory()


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
