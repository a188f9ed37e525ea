"""Validators shared across subpackages (internal).

Small checks that several modules make on their inputs, each raising a
:class:`~reftraj.errors.ReftrajError` subclass that names the input.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import CommandError, ConfigError
from reftraj.limits import as_vector

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = ["check_nq", "real_vector"]

FloatArray = NDArray[np.float64]


def check_nq(n_expected: int, n_given: int, what: str, task: Task) -> None:
    """Raise a ConfigError when ``what`` has the wrong number of joints for ``task``'s robot.

    ``n_given`` is what ``what`` has, ``n_expected`` what the robot has; the message names the
    task and the robot.
    """
    if n_given != n_expected:
        raise ConfigError(
            f"{what} has {n_given} joints but task {task.name!r} (robot {task.robot.name!r}) "
            f"has {n_expected}",
            input=what,
            value=n_given,
        )


def real_vector(
    value: ArrayLike, n: int, name: str, error: type[ConfigError] = CommandError
) -> FloatArray:
    """``value`` as a new float64 vector of ``n`` real finite numbers, or ``error`` naming it.

    :func:`reftraj.limits.as_vector` (booleans, complex numbers, strings, ``None`` and other
    objects, integers too large for a float64 refused, not converted) with the error class of
    the caller (the simulator's and the env's inputs raise :class:`~reftraj.errors.CommandError`).

    Args:
        value: array-like of ints and floats (any real numpy dtype, or Python numbers), shape
            ``(n,)`` (a scalar when ``n == 1``).
        n: expected length.
        name: the input's name, for the message and the error's ``input``.
        error: the :class:`~reftraj.errors.ConfigError` subclass to raise.

    Raises:
        error: naming ``name``, what was given and what was expected.
    """
    try:
        return as_vector(value, n, name)
    except ConfigError as exc:
        if type(exc) is error:
            raise
        raise error(str(exc), input=name, value=value) from None
