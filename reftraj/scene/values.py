"""Checked numbers and names for scene inputs: every refusal is a SceneError naming the input."""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, TypeAlias

import numpy as np
from numpy.typing import NDArray

from reftraj.errors import SceneError
from reftraj.limits import as_real, finite_float, not_a_number, shown

FloatArray = NDArray[np.float64]
PathLike: TypeAlias = str | os.PathLike[str]
#: The zero vector (position or angles), shape (3,).
ZERO3 = (0.0, 0.0, 0.0)


def numbers(value: Any, n: int, what: str, *, positive: bool = False) -> tuple[float, ...]:
    """Return ``value`` as ``n`` finite floats (each > 0 if ``positive``) or raise SceneError.

    Booleans, strings and integers too large for a float are refused, not converted; the
    message says which entry is what.
    """
    ok = isinstance(value, (list, tuple, np.ndarray)) and len(value) == n
    out = tuple(finite_float(v) for v in value) if ok else ()
    if not ok or not all(v is not None and (v > 0.0 or not positive) for v in out):
        kind = "positive finite numbers [m]" if positive else "finite numbers"
        why = ""
        if ok:
            bad = next(k for k, v in enumerate(out) if v is None or (positive and not v > 0.0))
            why = "" if out[bad] is not None else f" (entry {bad} is {not_a_number(value[bad])})"
            why += yaml_hint(value[bad])
        raise SceneError(
            f"{what} must be {n} {kind}, got {shown(value, 120)}{why}", input=what, value=value
        )
    return out  # type: ignore[return-value]


def yaml_hint(value: Any) -> str:
    """A note for a string that reads as a number: PyYAML's YAML 1.1 reads 1e-1 as text."""
    if isinstance(value, str) and YAML12_FLOAT.fullmatch(value.strip()):
        return (
            f"; {value!r} is text because YAML 1.1 (yaml.safe_load) reads exponents without a "
            "dot as strings: load the file with Scene.from_file, which reads YAML 1.2 numbers, "
            "or write 1.0e-1"
        )
    return ""


def positive_length(value: Any, what: str) -> float:
    """Return ``value`` as a positive finite float or raise SceneError naming ``what``."""
    return as_real(value, what, positive=True, unit=" [m]", error=SceneError)


def check_name(name: Any, what: str) -> str:
    """Return ``name`` if it is a non-empty, non-blank string, else raise SceneError."""
    if not isinstance(name, str) or not name.strip():
        raise SceneError(f"{what} must be a non-empty string, got {name!r}", input=what, value=name)
    return name


@contextmanager
def error_context(prefix: str) -> Iterator[None]:
    """Prefix the message of any SceneError raised inside with ``prefix`` (file, object...)."""
    try:
        yield
    except SceneError as exc:
        raise SceneError(f"{prefix}: {exc}", input=exc.input, value=exc.value) from exc


#: A YAML 1.2 core-schema float (anchored at the end; PyYAML matches at the start).
YAML12_FLOAT = re.compile(
    r"(?:[-+]?(\.[0-9]+|[0-9]+(\.[0-9]*)?)([eE][-+]?[0-9]+)?|[-+]?\.(inf|Inf|INF)"
    r"|\.(nan|NaN|NAN))$"
)
