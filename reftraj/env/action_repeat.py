"""A controller that holds each command for k control periods, as an env with action repeat does.

A policy trained with ``EnvConfig.action_repeat`` = k decided once every k plant steps; run by
:func:`~reftraj.rollout.rollout` (one :meth:`act` per ``dt``) it must do the same, or it would
be asked for decisions in states it never saw between two of its own.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.control.controller import Controller
    from reftraj.tasks.task import Task

__all__ = ["HeldController", "check_repeat", "held"]


class HeldController:
    """``inner``'s command, asked for once every ``repeat`` control periods and held between.

    A :class:`~reftraj.control.Controller`; the wrapped controller's other attributes
    (``plant``, ``dt``, ``name``, ...) are its own.

    Args:
        inner: the controller (e.g. a trained :class:`~reftraj.learners.Policy`).
        repeat: control periods each command is held for, >= 1.
    """

    def __init__(self, inner: Controller, repeat: int) -> None:
        self.inner = inner
        self.repeat = check_repeat(repeat)
        self._k = 0
        self._cmd: NDArray[np.float64] | None = None

    def reset(self, task: Task) -> None:
        """Reset the wrapped controller and the step clock."""
        self.inner.reset(task)
        self._k = 0
        self._cmd = None

    def act(self, q: NDArray[np.float64], qd: NDArray[np.float64]) -> NDArray[np.float64]:
        """The held command [rad/s], shape (nq,): a new one every ``repeat`` periods."""
        if self._k % self.repeat == 0 or self._cmd is None:
            self._cmd = np.array(self.inner.act(q, qd), dtype=np.float64)
        self._k += 1
        return self._cmd

    def __getattr__(self, name: str) -> Any:
        if name in ("inner", "repeat", "_k", "_cmd"):  # not yet set (copy, pickle)
            raise AttributeError(name)
        return getattr(self.inner, name)


def check_repeat(repeat: Any, name: str = "repeat") -> int:
    """``repeat`` as an int >= 1 [control periods]; ConfigError naming ``name`` otherwise."""
    if isinstance(repeat, bool) or not isinstance(repeat, int | np.integer) or repeat < 1:
        raise ConfigError(
            f"{name} must be an integer >= 1 [control periods], got {repeat!r}",
            input=name,
            value=repeat,
        )
    return int(repeat)


def held(controller: Any, repeat: int) -> Any:
    """``controller`` itself for ``repeat`` = 1, else a :class:`HeldController` of it."""
    return controller if repeat == 1 else HeldController(controller, repeat)
