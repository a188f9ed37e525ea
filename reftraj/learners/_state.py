"""Validation helpers shared by the learners' buffers and TD3 (package-private).

Two families, both raising errors that name the offending input:

* ``check_*``: constructor and call arguments, :class:`~reftraj.errors.ConfigError`;
* ``ckpt_*``: entries of a ``state_dict`` being loaded, :class:`~reftraj.errors.CheckpointError`.
  ``where`` names the owner in the message ("UniformReplay", "TD3"); ``prefix`` is the dotted
  path of the sub-dict that holds the key (``"counters."``), prepended to the key both in the
  message and in the error's ``input``.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import CheckpointError, ConfigError

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


# --------------------------------------------------------------------------------------------
# arguments


def check_int(value: Any, name: str, minimum: int = 1) -> int:
    """``value`` as an int >= ``minimum``, or a ConfigError naming ``name``."""
    if isinstance(value, bool):
        raise ConfigError(f"{name} must be an integer, got {value!r}", input=name, value=value)
    try:
        ivalue = operator.index(value)
    except TypeError:
        raise ConfigError(
            f"{name} must be an integer, got {value!r}", input=name, value=value
        ) from None
    if ivalue < minimum:
        raise ConfigError(f"{name} must be >= {minimum}, got {ivalue}", input=name, value=value)
    return ivalue


def check_batch_size(batch_size: Any) -> int:
    """``batch_size`` as a positive int, or a ConfigError."""
    return check_int(batch_size, "batch_size", 1)


def check_float(value: Any, name: str) -> float:
    """``value`` as a finite float, or a ConfigError naming ``name``."""
    try:
        fvalue = float(value)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be a number, got {value!r}", input=name, value=value
        ) from None
    if not math.isfinite(fvalue):
        raise ConfigError(f"{name} must be finite, got {value!r}", input=name, value=value)
    return fvalue


def check_generator(rng: Any, name: str = "rng") -> np.random.Generator:
    """``rng`` if it is a ``numpy.random.Generator``, else a ConfigError."""
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(
            f"{name} must be a numpy.random.Generator (e.g. np.random.default_rng(seed)), "
            f"got {type(rng).__name__}",
            input=name,
        )
    return rng


def check_array(value: ArrayLike, name: str, shape: tuple[int, ...], dtype: type) -> NDArray[Any]:
    """``value`` as an array of ``dtype`` and exactly ``shape``, finite, or a ConfigError."""
    try:
        arr: NDArray[Any] = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be numeric, got {type(value).__name__}", input=name
        ) from None
    if arr.shape != shape:
        raise ConfigError(
            f"{name} must have shape {shape}, got shape {arr.shape}", input=name, value=arr.shape
        )
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be finite (no NaN or inf)", input=name)
    return arr


# --------------------------------------------------------------------------------------------
# checkpoints


def ckpt_get(state: Any, key: str, where: str, prefix: str = "") -> Any:
    """``state[key]``, or a CheckpointError if ``state`` is not a dict or lacks ``key``."""
    if not isinstance(state, Mapping):
        container = prefix.rstrip(".") or "state"
        raise CheckpointError(
            f"{where} checkpoint {container} must be a dict, got {type(state).__name__}",
            input=container,
        )
    if key not in state:
        raise CheckpointError(
            f"{where} checkpoint is missing key {prefix + key!r} (has {sorted(map(str, state))})",
            input=prefix + key,
        )
    return state[key]


def ckpt_int(
    state: Any,
    key: str,
    where: str,
    expected: int | None = None,
    lo: int = 0,
    prefix: str = "",
) -> int:
    """``state[key]`` as an int >= ``lo`` (and == ``expected`` if given)."""
    value = ckpt_get(state, key, where, prefix)
    name = prefix + key
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise CheckpointError(
            f"{where} checkpoint key {name!r} must be an integer, got {value!r}", input=name
        )
    value = int(value)
    if expected is not None and value != expected:
        raise CheckpointError(
            f"{where} checkpoint key {name!r} is {value}, this {where} has {expected}",
            input=name,
        )
    if value < lo:
        raise CheckpointError(
            f"{where} checkpoint key {name!r} must be >= {lo}, got {value}", input=name
        )
    return value


def ckpt_float(state: Any, key: str, where: str, prefix: str = "") -> float:
    """``state[key]`` as a finite float."""
    value = ckpt_get(state, key, where, prefix)
    name = prefix + key
    try:
        fvalue = float(value)
    except (TypeError, ValueError):
        raise CheckpointError(
            f"{where} checkpoint key {name!r} must be a number, got {value!r}", input=name
        ) from None
    if not math.isfinite(fvalue):
        raise CheckpointError(f"{where} checkpoint key {name!r} must be finite", input=name)
    return fvalue


def ckpt_array(
    state: Any, key: str, where: str, shape: tuple[int, ...], dtype: type
) -> NDArray[Any]:
    """``state[key]``: a numpy array of exactly ``shape``, copied as ``dtype``, finite."""
    value = ckpt_get(state, key, where)
    if not isinstance(value, np.ndarray):
        raise CheckpointError(
            f"{where} checkpoint key {key!r} must be a numpy array, got {type(value).__name__}",
            input=key,
        )
    if value.shape != shape:
        raise CheckpointError(
            f"{where} checkpoint key {key!r} has shape {value.shape}, expected {shape}",
            input=key,
        )
    try:
        arr: NDArray[Any] = value.astype(dtype, copy=True)
    except (TypeError, ValueError):
        raise CheckpointError(
            f"{where} checkpoint key {key!r} has dtype {value.dtype}, expected {np.dtype(dtype)}",
            input=key,
        ) from None
    if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        raise CheckpointError(f"{where} checkpoint key {key!r} contains NaN or inf", input=key)
    return arr


def ckpt_rng(
    state: Any, key: str, where: str, like: np.random.Generator, prefix: str = ""
) -> np.random.Generator:
    """A new Generator with ``like``'s kind of bit generator, in the state ``state[key]``."""
    value = ckpt_get(state, key, where, prefix)
    name = prefix + key
    bits = type(like.bit_generator)()
    try:
        bits.state = value
    except (TypeError, ValueError, KeyError) as exc:
        raise CheckpointError(
            f"{where} checkpoint key {name!r} is not a valid {type(bits).__name__} state: {exc}",
            input=name,
        ) from exc
    return np.random.Generator(bits)
