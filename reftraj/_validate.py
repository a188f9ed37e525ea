"""Validators shared across subpackages (internal).

Small checks that several modules make on their inputs, each raising a
:class:`~reftraj.errors.ReftrajError` subclass that names the input.
"""

from __future__ import annotations

import math
import numbers
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import CommandError, ConfigError
from reftraj.limits import as_vector

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = ["check_nq", "real_number", "real_vector"]

FloatArray = NDArray[np.float64]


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


#: what numpy would convert to float64 but is no real number: its kind letter -> what it is
_NOT_REAL = {
    "b": "booleans",
    "c": "complex numbers",
    "U": "strings",
    "S": "bytes",
    "M": "datetimes",
    "m": "timedeltas",
    "V": "raw records",
}


def _short(value: Any, limit: int = 120) -> str:
    text = repr(value)
    return text if len(text) <= limit else f"{text[: limit - 5]} ...)"


def real_number(value: Any, name: str, error: type[ConfigError] = ConfigError) -> float:
    """``value`` as a finite float: a real number (int, float, numpy real scalar), not a bool
    (nor a string, a complex number, an array), or ``error`` naming ``name``."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        raise error(
            f"{name} must be a real finite number, got {type(value).__name__} {_short(value)}",
            input=name,
            value=value,
        )
    try:
        f = float(value)
    except OverflowError:  # an integer beyond the float64 range
        f = math.inf
    if not math.isfinite(f):
        raise error(f"{name} must be finite, got {_short(value)}", input=name, value=value)
    return f


def real_vector(
    value: ArrayLike, n: int, name: str, error: type[ConfigError] = CommandError
) -> FloatArray:
    """``value`` as a new float64 vector of ``n`` real finite numbers, or ``error`` naming it.

    Stricter than :func:`reftraj.limits.as_vector` (which it ends with, for the shape and the
    finiteness): it refuses what numpy would silently turn into numbers, booleans (True = 1),
    complex numbers (the imaginary part dropped), strings (``"1.5"``), ``None`` and other
    objects, and it names integers too large for a float64 instead of an ``OverflowError``.

    Args:
        value: array-like of ints and floats (any real numpy dtype, or Python numbers), shape
            ``(n,)`` (a scalar when ``n == 1``).
        n: expected length.
        name: the input's name, for the message and the error's ``input``.
        error: the :class:`~reftraj.errors.ConfigError` subclass to raise.

    Raises:
        error: naming ``name``, what was given and what was expected.
    """
    expected = f"{name} must be real finite numbers, shape ({n},)"
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged nesting, odd objects
        raise error(f"{expected}; got {_short(value)} ({exc})", input=name, value=value) from None
    kind = arr.dtype.kind
    if kind in _NOT_REAL:
        raise error(f"{expected}; got {_NOT_REAL[kind]} {_short(value)}", input=name, value=value)
    if kind == "O":
        for i, x in enumerate(arr.flat):
            if isinstance(x, bool | np.bool_) or not isinstance(x, numbers.Real):
                where = f"entry {i} is" if arr.ndim else "got"
                raise error(
                    f"{expected}; {where} {type(x).__name__} {_short(x, 40)}",
                    input=name,
                    value=value,
                )
            try:
                float(x)
            except OverflowError:
                what = (
                    f"a {len(str(abs(x)))}-digit integer" if isinstance(x, int) else _short(x, 40)
                )
                raise error(
                    f"{expected}; entry {i} ({what}) is too large for a float64",
                    input=name,
                    value=value,
                ) from None
    try:
        return as_vector(arr, n, name)
    except ConfigError as exc:
        raise error(str(exc), input=name, value=value) from None
