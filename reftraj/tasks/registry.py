"""Registry of named tasks: ``make_task("bookshelf-1")``.

The built-in tasks are the task files shipped in ``reftraj/tasks/data/`` (the paper's seven:
``bookshelf-1`` .. ``bookshelf-6``, ``open-computer``), registered under their file names, in
file-name order; :func:`register_task_file` adds the user's, :func:`register_task` any factory.
:func:`resolve_task` turns what ``reftraj run`` and ``reftraj tasks`` accept (a registered name,
a task-file path, a :class:`~reftraj.tasks.Task` or a :class:`~reftraj.tasks.TaskFile`) into a
TaskFile.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from reftraj.errors import ConfigError, TaskError, UnknownNameError
from reftraj.tasks.task import Task
from reftraj.tasks.taskfile import TaskFile, load_task_file

__all__ = [
    "TASK_DATA",
    "available_tasks",
    "make_task",
    "make_task_file",
    "register_task",
    "register_task_file",
    "resolve_task",
]

#: The folder of the built-in task files (and their scene files, in ``scenes/``).
TASK_DATA = Path(__file__).resolve().parent / "data"

_FACTORIES: dict[str, Callable[[], Task | TaskFile]] = {}


def register_task(
    name: str, factory: Callable[[], Task | TaskFile], *, overwrite: bool = False
) -> None:
    """Register a task factory under ``name``.

    Register a task factory (called with no argument, returning a :class:`Task` or a
    :class:`TaskFile`) under ``name``.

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


def register_task_file(
    path: str | os.PathLike[str], name: str | None = None, *, overwrite: bool = False
) -> str:
    """Register the task file ``path`` under ``name`` (default: its file name without ``.toml``).

    The file is read (and validated) each time the task is made, so an edit shows at once.

    Returns:
        The name registered.

    Raises:
        ConfigError: as :func:`register_task`, or ``path`` is not a file.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"task file {p} does not exist", input="path", value=str(p))
    key = p.stem if name is None else name
    register_task(key, lambda: load_task_file(p), overwrite=overwrite)
    return key


def available_tasks() -> tuple[str, ...]:
    """Names accepted by :func:`make_task`, in registration order."""
    return tuple(_FACTORIES)


def make_task_file(name: str) -> TaskFile:
    """Build a registered task with its settings (a bare Task gets :meth:`TaskFile.from_task`).

    Raises:
        TaskError: ``name`` is not a string, or its factory did not return a Task or TaskFile.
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
    made = factory()
    if isinstance(made, TaskFile):
        return made
    if not isinstance(made, Task):
        raise TaskError(
            f"the factory registered for task {name!r} returned {type(made).__name__}, not a Task",
            input="name",
            value=name,
        )
    return TaskFile.from_task(made)


def make_task(name: str) -> Task:
    """Build a registered task (a new Task each call; a robot is loaded once per process).

    Raises:
        TaskError: ``name`` is not a string, or its factory did not return a Task.
        UnknownNameError: the name is not registered; the message lists the valid ones.
    """
    return make_task_file(name).task


def resolve_task(task: str | os.PathLike[str] | Task | TaskFile) -> TaskFile:
    """What ``reftraj run`` and ``reftraj tasks`` accept, as a :class:`TaskFile`.

    A TaskFile as it is; a Task with :meth:`TaskFile.from_task`; a registered name with
    :func:`make_task_file`; a path (anything else that names an existing file, or ends in
    ``.toml``) with :func:`~reftraj.tasks.load_task_file`.

    Raises:
        UnknownNameError: a string that is neither a registered name nor a file (the message
            lists the names).
        TaskError: a bad task file (named) or an object of another type.
    """
    if isinstance(task, TaskFile):
        return task
    if isinstance(task, Task):
        return TaskFile.from_task(task)
    if isinstance(task, str) and task in _FACTORIES:
        return make_task_file(task)
    if isinstance(task, str | os.PathLike):
        p = Path(task)
        if p.is_file() or p.suffix.lower() == ".toml":
            return load_task_file(p)
        raise UnknownNameError(
            "task (neither a registered name nor a task file)",
            str(task),
            list(_FACTORIES),
            input="task",
        )
    raise TaskError(
        f"task must be a registered name, a task-file path, a Task or a TaskFile; got "
        f"{type(task).__name__}",
        input="task",
    )


for _path in sorted(TASK_DATA.glob("*.toml")):
    register_task_file(_path)
