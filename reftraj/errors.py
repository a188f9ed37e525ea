"""Errors raised by reftraj.

Every error derives from :class:`ReftrajError`, so ``except ReftrajError`` catches anything the
library raises on purpose. Each error names the offending input: the message says what was
given, what was expected and why, and the attributes ``input`` (the name of the argument, file or
object) and ``value`` (what was given, where it is small enough to keep) carry the same
information for programs.

The children also derive from the closest built-in exception (``ValueError``, ``KeyError``,
``FileNotFoundError``) so that code written against the standard exceptions keeps working.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "CheckpointError",
    "CollisionModelError",
    "CommandError",
    "ConfigError",
    "IKError",
    "PlanningError",
    "ReftrajError",
    "RobotError",
    "SceneError",
    "TaskError",
    "TrainingDivergedError",
    "UnknownNameError",
]


def _rebuild(cls: type[ReftrajError], args: tuple[Any, ...], state: dict[str, Any]) -> Any:
    """An error of ``cls`` with ``args`` and attributes ``state`` (what unpickling calls)."""
    err = cls.__new__(cls)
    Exception.__init__(err, *args)
    err.__dict__.update(state)
    return err


class ReftrajError(Exception):
    """Root of every error reftraj raises on purpose.

    Every one pickles with its message and attributes (``input``, ``value`` and a subclass's
    own), so it crosses process boundaries intact (a process pool's or Ray's worker).

    Args:
        message: human-readable explanation: what was given, what was expected.
        input: name of the offending input (argument, file path, object name), if any.
        value: the offending value, if it is small enough to keep.
    """

    def __init__(self, message: str, *, input: str | None = None, value: Any = None) -> None:
        super().__init__(message)
        self.input = input
        self.value = value

    def __reduce__(self) -> tuple[Any, ...]:
        # the default rebuilds an exception by calling its class with its args, which fails for
        # the subclasses whose __init__ takes other arguments (UnknownNameError's kind, name,
        # valid): the message and the attributes are restored as they are instead
        return (_rebuild, (type(self), self.args, dict(self.__dict__)))


class ConfigError(ReftrajError, ValueError):
    """A configuration value, argument or array is invalid (wrong shape, NaN, out of range)."""


class UnknownNameError(ReftrajError, KeyError):
    """A name (robot, task, learner, obstacle, env id) is not registered.

    The message lists the valid names. ``valid`` holds them as a tuple.
    """

    def __init__(
        self, kind: str, name: str, valid: list[str] | tuple[str, ...], *, input: str | None = None
    ) -> None:
        self.valid = tuple(sorted(valid))
        listing = ", ".join(self.valid) if self.valid else "(none)"
        super().__init__(
            f"unknown {kind} {name!r}; valid names are: {listing}", input=input or kind, value=name
        )

    def __str__(self) -> str:  # KeyError would otherwise print the repr of the message
        return str(self.args[0])


class RobotError(ReftrajError, ValueError):
    """A robot description (URDF, SRDF, limits file) is missing, malformed or unsupported."""


class SceneError(ReftrajError, ValueError):
    """A scene or obstacle is malformed, or a scene file cannot be read."""


class CollisionModelError(ReftrajError, ValueError):
    """The collision model cannot be built (e.g. the fixed base already collides with the scene)."""


class CommandError(ConfigError):
    """A configuration or command given to the robot or simulator is malformed (shape, NaN)."""


class TaskError(ReftrajError, ValueError):
    """A task is invalid: start or goal out of limits or in collision, or a bad task file."""


class IKError(ReftrajError, ValueError):
    """Inverse kinematics was given an invalid target or could not be set up."""


class PlanningError(ReftrajError, RuntimeError):
    """A planner failed: invalid start/goal, or budget exhausted (the message says how close)."""


class CheckpointError(ReftrajError, ValueError):
    """A checkpoint is missing, corrupted, or belongs to another run or library."""


class TrainingDivergedError(ReftrajError, RuntimeError):
    """Training produced a non-finite number (a loss, a parameter of the learner's state).

    Training stops at once and writes no checkpoint from then on: the last checkpoint on disk
    (if any) is the last good one. ``step`` is the env step at which the value was seen and
    ``quantity`` the name of the value (``"critic_loss"``, ``"learner.actor"``).
    """

    def __init__(
        self, message: str, *, step: int, quantity: str, input: str | None = None, value: Any = None
    ) -> None:
        super().__init__(message, input=input or quantity, value=value)
        self.step = step
        self.quantity = quantity
