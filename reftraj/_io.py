"""Small file helpers shared by the modules that read and write files (internal)."""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

from reftraj.errors import ConfigError, ReftrajError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["atomic_write_bytes", "atomic_write_text", "json_dumps", "jsonable", "read_toml"]


def read_toml(
    path: str | Path, *, what: str = "file", error: type[ReftrajError] = ConfigError
) -> dict[str, Any]:
    """Read a TOML file, raising ``error`` naming the file on a missing or malformed file."""
    p = Path(path)
    if not p.is_file():
        raise error(f"{what} {p} does not exist", input=str(p))
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{what} {p} is not valid TOML: {exc}", input=str(p)) from exc


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: a temporary file in the same folder, then rename.

    A crash or an exception part-way leaves the old file (if any) untouched.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp makes 0600; honour the umask like open()
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))


def _umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def jsonable(obj: Any) -> Any:
    """``obj`` with non-finite floats replaced by None and NumPy values by Python ones, so that
    it serializes as strict JSON (no bare ``NaN``/``Infinity``)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if hasattr(obj, "tolist") and not isinstance(obj, str | bytes):  # numpy arrays and scalars
        return jsonable(obj.tolist())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def json_dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON of ``obj`` (see :func:`jsonable`): missing numbers are ``null``; values JSON
    cannot hold are written with ``str`` (``default=str``). Keyword arguments go to
    :func:`json.dumps`."""
    kwargs.setdefault("default", str)
    return json.dumps(jsonable(obj), allow_nan=False, **kwargs)
