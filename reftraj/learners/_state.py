"""Validation helpers shared by the learners' buffers and TD3 (package-private).

Two families, both raising errors that name the offending input:

* ``check_*``: constructor and call arguments, :class:`~reftraj.errors.ConfigError`;
* :func:`check_state`: a ``state_dict`` being loaded, checked against the object's own, one
  generic pass for every learner class (:class:`~reftraj.errors.CheckpointError`).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray
from torch import Tensor

from reftraj.errors import CheckpointError, ConfigError
from reftraj.limits import as_real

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
    """``value`` as a finite float, or a ConfigError naming ``name``.

    :func:`reftraj.limits.as_real`: booleans, strings and integers too large for a float are
    refused, not converted.
    """
    return as_real(value, name)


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
    if not np.isfinite(arr).all():
        raise ConfigError(f"{name} must be finite (no NaN or inf)", input=name)
    return arr


# --------------------------------------------------------------------------------------------
# checkpoints


def check_state(
    state: Any,
    template: Mapping[str, Any],
    where: str,
    *,
    equal: tuple[str, ...] = (),
    opaque: tuple[str, ...] = (),
) -> None:
    """Check a ``state_dict`` being loaded against ``template``.

    A fresh object's own ``state_dict()``; change nothing, raise a CheckpointError naming the first
    bad key.

    Recursively, by the template's value at each key:

    * a dict: a dict with exactly the same keys (a missing or an unexpected key is named);
      a NumPy generator state (a dict with ``"bit_generator"``): one that generator accepts;
    * a NumPy array or a torch tensor: the same kind, dtype and number of dimensions, each
      dimension equal to the template's except where that is 0 (an empty buffer: any length;
      the owner checks the lengths against each other), finite if floating;
    * a bool: a bool; an int: an integer >= 0 (counts and sizes); a float: a finite number; a
      str: a str; None: None; a list: a list of the same length, item by item.

    Args:
        state: what was loaded.
        template: what this object's ``state_dict()`` returns (the types and shapes it expects).
        where: the owner, for the message ("TD3", "UniformReplay").
        equal: dotted keys whose value must equal the template's (sizes, hyperparameters).
        opaque: dotted keys that must be present but are checked by the caller.

    Raises:
        CheckpointError: the first key that does not fit; ``input`` is its dotted path.
    """

    def fail(name: str, why: str) -> CheckpointError:
        return CheckpointError(f"{where} checkpoint key {name!r} {why}", input=name)

    def check(value: Any, like: Any, name: str) -> None:
        if name in opaque:
            return
        kind = type(value).__name__
        if isinstance(like, Mapping) and "bit_generator" in like:
            bits = getattr(np.random, str(like["bit_generator"]))()
            try:
                bits.state = value
            except (TypeError, ValueError, KeyError) as exc:
                raise fail(name, f"is not a valid {type(bits).__name__} state: {exc}") from exc
        elif isinstance(like, Mapping):
            if not isinstance(value, Mapping):
                raise fail(name or "state", f"must be a dict, got {kind}")
            missing, extra = sorted(set(like) - set(value)), sorted(set(value) - set(like), key=str)
            if missing or extra:
                key = (missing or extra)[0]
                why = "is missing" if missing else "is unexpected"
                raise fail(
                    f"{name}.{key}" if name else str(key), f"{why} (has {sorted(map(str, value))})"
                )
            for key, sub in like.items():
                check(value[key], sub, f"{name}.{key}" if name else key)
        elif isinstance(like, np.ndarray | Tensor):
            if not isinstance(value, type(like)):
                raise fail(name, f"must be a {type(like).__name__}, got {kind}")
            shape, want = tuple(value.shape), tuple(like.shape)
            fits = len(shape) == len(want) and all(
                w in (0, s) for s, w in zip(shape, want, strict=True)
            )
            if value.dtype != like.dtype or not fits:
                raise fail(
                    name,
                    f"has shape {shape} and dtype {value.dtype}, expected {want} (0: any "
                    f"length) and {like.dtype}",
                )
            if isinstance(value, Tensor):
                bad = value.dtype.is_floating_point and not bool(torch.isfinite(value).all())
            else:
                arr: NDArray[Any] = value
                bad = arr.dtype.kind == "f" and not bool(np.isfinite(arr).all())
            if bad:
                raise fail(name, "contains NaN or inf")
        elif isinstance(like, bool | str) or like is None:
            if type(value) is not type(like):
                raise fail(name, f"must be a {type(like).__name__}, got {value!r}")
        elif isinstance(like, int | np.integer):
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise fail(name, f"must be an integer >= 0, got {value!r}")
        elif isinstance(like, float):
            if isinstance(value, bool) or not isinstance(value, int | float | np.floating):
                raise fail(name, f"must be a number, got {value!r}")
            if not math.isfinite(value):
                raise fail(name, f"must be finite, got {value!r}")
        elif isinstance(like, list | tuple):
            if not isinstance(value, list | tuple) or len(value) != len(like):
                raise fail(name, f"must be a list of {len(like)} items, got {kind}")
            for i, (v, sub) in enumerate(zip(value, like, strict=True)):
                check(v, sub, f"{name}[{i}]")
        if name in equal and not _same(value, like):
            raise fail(name, f"is {value!r}, this {where} has {like!r}")

    check(state, template, "")


def _same(a: Any, b: Any) -> bool:
    return bool(a == b) if not isinstance(b, np.ndarray | Tensor) else False


def torch_generator_state(value: Any, where: str, name: str) -> None:
    """Check that ``value`` is a state a CPU ``torch.Generator`` accepts.

    Raises a CheckpointError naming ``name`` (in ``where``'s checkpoint) otherwise.
    """
    try:
        torch.Generator().set_state(value)
    except (TypeError, RuntimeError, ValueError) as exc:
        raise CheckpointError(
            f"{where} checkpoint key {name!r} is not a torch generator state: {exc}", input=name
        ) from exc
