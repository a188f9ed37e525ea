"""Validators shared across subpackages (internal).

Small checks that several modules make on their inputs, each raising a
:class:`~reftraj.errors.ReftrajError` subclass that names the input.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = ["check_nq"]


def check_nq(n_expected: int, n_given: int, what: str, task: Task) -> None:
    """Raise a ConfigError when ``what`` has ``n_given`` joints but ``task``'s robot has
    ``n_expected``."""
    if n_given != n_expected:
        raise ConfigError(
            f"{what} has {n_given} joints but task {task.name!r} (robot {task.robot.name!r}) "
            f"has {n_expected}",
            input=what,
            value=n_given,
        )
