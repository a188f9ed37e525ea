"""Validators shared across subpackages (internal).

Small checks that several modules make on their inputs, each raising a
:class:`~reftraj.errors.ReftrajError` subclass that names the input.
"""

from __future__ import annotations

import contextlib
import math
import numbers
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import CommandError, ConfigError, ReftrajError

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = [
    "as_real",
    "as_vector",
    "check_nq",
    "finite_float",
    "not_a_number",
    "real_vector",
    "shown",
]

FloatArray = NDArray[np.float64]


def shown(value: Any, width: int = 60) -> str:
    """``repr(value)`` cut to ``width`` characters (a 400-digit integer stays readable)."""
    text = repr(value.tolist() if isinstance(value, np.ndarray) else value)
    return text if len(text) <= width else f"{text[: width - 15]}...({len(text)} chars)"


def finite_float(value: Any) -> float | None:
    """``value`` as a float if it is a real number with a finite float value, else None.

    Booleans (``True == 1`` in Python), strings, complex numbers, None, integers too large for
    a float (``OverflowError``) and integers a float cannot hold exactly (beyond 2**53, e.g.
    9007199254740993) give None: nothing is converted or rounded silently.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        return None
    try:
        out = float(value)
    except (OverflowError, TypeError, ValueError):
        return None
    if isinstance(value, numbers.Integral) and math.isfinite(out) and int(out) != value:
        return None
    return out if math.isfinite(out) else None


def not_a_number(value: Any) -> str:
    """What ``value`` is, when :func:`finite_float` refuses it, for a message.

    "a boolean", "a string", "an integer too large for a float", "an integer a float cannot hold
    exactly", "NaN or infinite" or "a <type>".
    """
    if isinstance(value, bool | np.bool_):
        return "a boolean"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, numbers.Real):
        try:
            out = float(value)
        except OverflowError:
            return "an integer too large for a float"
        if math.isfinite(out):
            return "an integer a float cannot hold exactly"
        return "NaN or infinite"
    return f"a {type(value).__name__}"


def as_real(
    value: Any,
    name: str,
    *,
    positive: bool = False,
    unit: str = "",
    error: type[ReftrajError] = ConfigError,
) -> float:
    """``value`` as a finite float (> 0 if ``positive``), or raise ``error`` naming ``name``.

    See :func:`finite_float` for what is refused.

    Args:
        value: the value to check.
        name: the input's name, for the message.
        positive: also require > 0.
        unit: shown after "number" in the message, e.g. ``" [m]"``.
        error: the ReftrajError subclass to raise.
    """
    out = finite_float(value)
    if out is None or (positive and not out > 0.0):
        kind = "a positive finite number" if positive else "a finite number"
        why = f" ({not_a_number(value)})" if out is None else ""
        msg = f"{name} must be {kind}{unit}, got {shown(value)}{why}"
        raise error(msg, input=name, value=value)
    return out


#: what numpy would convert to float64 but is no real number: its dtype kind -> what it is
_NOT_REAL = {
    "b": "booleans",
    "c": "complex numbers",
    "U": "strings",
    "S": "bytes",
    "M": "datetimes",
    "m": "timedeltas",
    "V": "raw records",
}


def _not_real(raw: NDArray[Any]) -> str | None:
    """Why the entries of ``raw`` are not all real float-sized numbers (None when they are)."""
    kind = raw.dtype.kind
    if kind in "iuf":
        return None
    if kind != "O":
        return _NOT_REAL.get(kind, f"values of dtype {raw.dtype}")
    for i, x in enumerate(raw.flat):  # Python numbers in an object array: each a float-sized real
        if finite_float(x) is None and not (isinstance(x, float) and not math.isfinite(x)):
            where = f"entry {i} is " if raw.ndim else ""
            return f"{where}{not_a_number(x)}" + (
                f" ({len(str(abs(x)))} digits)" if isinstance(x, int) and abs(x) > 2**64 else ""
            )
    return None


def as_vector(value: ArrayLike, n: int, name: str, *, finite: bool = True) -> FloatArray:
    """Convert ``value`` to a float64 vector of shape ``(n,)`` or raise a clear ConfigError.

    Booleans (``True == 1``), strings, complex numbers (the imaginary part would be dropped),
    ``None`` and other objects, and integers too large for a float or beyond what a float holds
    exactly are refused, not converted; an object array of real numbers is accepted.

    Args:
        value: anything array-like.
        n: expected length.
        name: the argument's name, used in the error message.
        finite: also reject NaN and infinite entries.

    Returns:
        A new float64 array of shape ``(n,)``.
    """
    expected = f"{name} must be real finite numbers (int or float), shape ({n},)"
    try:
        raw = value if isinstance(value, np.ndarray) else np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged nesting, odd objects
        raise ConfigError(
            f"{expected}; got {shown(value)} ({exc})", input=name, value=value
        ) from None
    why = _not_real(raw)
    if why is None and raw is not value and raw.dtype.kind in "iuf" and raw.size <= 4096:
        # numpy turns [True, 1.0] into floats: look at the Python entries themselves
        with contextlib.suppress(TypeError, ValueError):
            why = _not_real(np.asarray(value, dtype=object))
    if why is not None:
        raise ConfigError(f"{expected}; got {why}: {shown(value)}", input=name, value=value)
    arr = raw.astype(np.float64, copy=raw is value)  # always a new array
    if arr.ndim == 0 and n == 1:
        arr = arr.reshape(1)
    if arr.shape != (n,):
        raise ConfigError(
            f"{name} must have shape ({n},), got shape {arr.shape}", input=name, value=value
        )
    if finite and not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite, got {arr.tolist()}", input=name, value=value)
    return arr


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
