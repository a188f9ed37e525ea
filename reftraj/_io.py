"""Small file helpers shared by the modules that read and write files (internal)."""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from reftraj.errors import ConfigError, ReftrajError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "atomic_write_bytes",
    "atomic_write_text",
    "json_dumps",
    "jsonable",
    "read_toml",
    "remove_orphan_temporaries",
]

#: Name of a temporary file of :func:`atomic_write_bytes`: ``.<name>.<8 random chars>.tmp``
#: (``tempfile.mkstemp``'s random part: lower-case letters, digits and ``_``).
_TEMPORARY = re.compile(r"\.(?P<name>.+)\.[a-z0-9_]{8}\.tmp")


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
    except UnicodeDecodeError as exc:
        raise error(f"{what} {p} is not UTF-8 text: {exc}", input=str(p)) from exc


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


def remove_orphan_temporaries(folder: str | Path, names: Iterable[str] | None = None) -> list[Path]:
    """Delete the temporary files that interrupted atomic writes left in ``folder``.

    Delete the temporary files that :func:`atomic_write_bytes` leaves in ``folder`` when the
    process is killed mid-write (``.<name>.<random>.tmp``); only those of the files in ``names``
    when given. Call it when a program (re)starts writing in a folder it owns: a concurrent
    writer's temporary file would be removed too.

    Returns:
        The removed paths, sorted (empty when ``folder`` does not exist).
    """
    p = Path(folder)
    if not p.is_dir():
        return []
    wanted = None if names is None else set(names)
    removed: list[Path] = []
    for entry in sorted(p.iterdir()):
        m = _TEMPORARY.fullmatch(entry.name)
        if m is None or (wanted is not None and m["name"] not in wanted):
            continue
        if entry.is_file() and not entry.is_symlink():
            with contextlib.suppress(FileNotFoundError):
                entry.unlink()
                removed.append(entry)
    return removed


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically; see :func:`atomic_write_bytes`."""
    atomic_write_bytes(path, text.encode("utf-8"))


def _umask() -> int:
    """The process's umask (read by setting and restoring it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def jsonable(obj: Any) -> Any:
    """``obj`` made strict-JSON serializable.

    ``obj`` with non-finite floats replaced by None and NumPy values by Python ones, so that
    it serializes as strict JSON (no bare ``NaN``/``Infinity``).
    """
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
    """Strict JSON text of ``obj``.

    Strict JSON of ``obj`` (see :func:`jsonable`): missing numbers are ``null``; values JSON
    cannot hold are written with ``str`` (``default=str``). Keyword arguments go to
    :func:`json.dumps`.
    """
    kwargs.setdefault("default", str)
    return json.dumps(jsonable(obj), allow_nan=False, **kwargs)
