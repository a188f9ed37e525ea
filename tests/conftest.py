"""Shared fixtures of the test suite: robots, registered tasks and the BookShelf checker.

Everything here is session-scoped and loaded once, so treat the objects as read-only: a test
that changes a scene, a robot or a task builds its own (tests that need a private copy call
``Robot.load`` / ``make_task`` themselves).
"""

from __future__ import annotations

import numpy as np
import pytest

from reftraj import _jit
from reftraj.collision import CollisionChecker
from reftraj.planning.path import Path
from reftraj.planning.reference import plan_reference
from reftraj.robot import Robot
from reftraj.tasks import Task, available_tasks, make_task


@pytest.fixture(scope="session")
def melfa() -> Robot:
    """The bundled MELFA RV-4FRL (its own instance, not the one the task registry shares)."""
    return Robot.load("melfa_rv4frl")


@pytest.fixture(scope="session")
def ur5() -> Robot:
    """UR5 from example-robot-data."""
    return Robot.load("ur5")


@pytest.fixture(scope="session")
def panda() -> Robot:
    """Franka Panda from example-robot-data, fingers locked (nq = 7)."""
    return Robot.load("panda")


@pytest.fixture(scope="session")
def tasks() -> dict[str, Task]:
    """Every registered task, built once: name -> Task."""
    return {name: make_task(name) for name in available_tasks()}


@pytest.fixture(scope="session")
def bookshelf2(tasks: dict[str, Task]) -> Task:
    """BookShelf task 2 (middle left cube)."""
    return tasks["bookshelf-2"]


@pytest.fixture(scope="session")
def bookshelf2_reference(bookshelf2: Task) -> Path:
    """A reference of BookShelf 2 (RRT + shortcut, seed 0); its start-goal line collides."""
    return plan_reference(bookshelf2, np.random.default_rng(0)).path


@pytest.fixture(scope="session")
def bs2(bookshelf2: Task) -> Task:
    """BookShelf task 2, by a short name."""
    return bookshelf2


@pytest.fixture(scope="session")
def bs2_ref(bookshelf2_reference: Path) -> Path:
    """:func:`bookshelf2_reference`, by a short name."""
    return bookshelf2_reference


@pytest.fixture(scope="session")
def bookshelf_checker(bookshelf2: Task) -> CollisionChecker:
    """The collision checker of the BookShelf scene (margin 0), for ``bookshelf2.robot``."""
    return bookshelf2.checker


@pytest.fixture(scope="session")
def open_computer(tasks: dict[str, Task]) -> Task:
    """The OpenComputer task."""
    return tasks["open-computer"]


@pytest.fixture(params=["jit", "numpy"])
def kernels(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """Run a test with the compiled kernels (skipped without numba) and with the NumPy path:
    objects built inside the test pick their path from ``REFTRAJ_NO_JIT``."""
    if request.param == "jit":
        if not _jit.available():
            pytest.skip("numba is not installed")
        monkeypatch.delenv("REFTRAJ_NO_JIT", raising=False)
    else:
        monkeypatch.setenv("REFTRAJ_NO_JIT", "1")
    assert _jit.enabled() == (request.param == "jit")
    return str(request.param)
