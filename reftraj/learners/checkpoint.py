r"""Checkpoint files: written atomically, verified before they are read.

A checkpoint is a nested dict of tensors, numbers, strings, lists and dicts. NumPy arrays are
stored as tensors tagged so they come back as arrays.

File format (version 2)::

    reftraj-checkpoint 2 sha256=<64 hex digits of the SHA-256 of everything after this line>\n
    <a torch.save archive of {"format", "version", "kind", "state"}>

:func:`load_checkpoint` reads the whole file, recomputes the hash and compares the first line
byte for byte with the one it would write, *before* ``torch.load`` sees a byte: any change to the
file (a flipped byte in the first line, the archive's tensors or its zip directory, a truncated
or extended file) is refused with a :class:`~reftraj.errors.CheckpointError` naming the file.
The archive is then read with ``torch.load(weights_only=True)`` (no code runs) and its
``format``/``version``/``kind`` checked, so a foreign file is refused with a clear error before
anything is overwritten.

Files of version 1 (a bare torch archive, reftraj before the content hash) are still read, but
only after ``zipfile.ZipFile.testzip`` has checked the CRC-32 of every member: this catches
damage to the stored data, not to every byte of the zip directory. Saving again writes
version 2.
"""

from __future__ import annotations

import hashlib
import io
import re
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from reftraj._io import atomic_write_bytes
from reftraj.errors import CheckpointError

if TYPE_CHECKING:
    from reftraj.env.residual import ResidualSpec

__all__ = [
    "FORMAT",
    "VERSION",
    "from_storable",
    "load_checkpoint",
    "load_policy",
    "save_checkpoint",
    "save_policy",
    "to_storable",
]

FORMAT = "reftraj-checkpoint"
VERSION = 2
_READS = (1, 2)  # versions this reftraj reads
_NP = "__ndarray__"
_MAGIC = FORMAT.encode("ascii") + b" "
_HEADER = re.compile(rb"reftraj-checkpoint (\d{1,4}) sha256=([0-9a-f]{64})\n")
_MAX_HEADER = 128  # bytes; the first line of version 2 is 93


def to_storable(obj: Any) -> Any:
    """Convert NumPy arrays (and numpy scalars) inside ``obj`` to weights_only-safe values."""
    if isinstance(obj, np.ndarray):
        return {_NP: torch.from_numpy(np.ascontiguousarray(obj)).clone(), "dtype": str(obj.dtype)}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {k: to_storable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_storable(v) for v in obj]
    return obj


def from_storable(obj: Any) -> Any:
    """Inverse of :func:`to_storable`."""
    if isinstance(obj, dict):
        if _NP in obj:
            return obj[_NP].numpy().astype(obj["dtype"], copy=False)
        return {k: from_storable(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [from_storable(v) for v in obj]
    return obj


def _header(body: bytes) -> bytes:
    return b"%s%d sha256=%s\n" % (_MAGIC, VERSION, hashlib.sha256(body).hexdigest().encode())


def save_checkpoint(path: str | Path, kind: str, state: dict[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically, with a content hash.

    A crash leaves the previous file intact; :func:`load_checkpoint` verifies the hash before
    reading anything.
    """
    payload = {"format": FORMAT, "version": VERSION, "kind": kind, "state": to_storable(state)}
    buf = io.BytesIO()
    torch.save(payload, buf)
    body = buf.getvalue()
    atomic_write_bytes(path, _header(body) + body)


def _verified_archive(p: Path, data: bytes) -> bytes:
    """The torch archive inside the file's bytes ``data``, once its integrity is checked."""
    if data.startswith(_MAGIC):
        end = data.find(b"\n", 0, _MAX_HEADER)
        first = data[: end + 1] if end >= 0 else data[:_MAX_HEADER]
        body = data[end + 1 :] if end >= 0 else b""
        m = _HEADER.fullmatch(first)
        if m is None or int(m.group(1)) != VERSION:
            found = m.group(1).decode() if m is not None else "unreadable"
            raise CheckpointError(
                f"checkpoint {p} is corrupted or of another version: its first line "
                f"({first[:100]!r}) is not a version-{VERSION} header (version {found})",
                input=str(p),
            )
        if first != _header(body):
            raise CheckpointError(
                f"checkpoint {p} is corrupted: its content does not match the SHA-256 stored "
                f"in its header ({len(data)} bytes; the file was changed or damaged after it "
                "was written)",
                input=str(p),
            )
        return body
    if data.startswith(b"PK\x03\x04"):  # version 1: a bare torch archive, checked by its CRCs
        try:
            with zipfile.ZipFile(io.BytesIO(data)) as zf:
                bad = zf.testzip()
        except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
            raise CheckpointError(
                f"checkpoint {p} is corrupted (unreadable zip archive): {exc}", input=str(p)
            ) from exc
        if bad is not None:
            raise CheckpointError(
                f"checkpoint {p} is corrupted: member {bad!r} fails its CRC check", input=str(p)
            )
        return data
    raise CheckpointError(
        f"checkpoint {p} is corrupted or not a reftraj checkpoint (it starts with {data[:16]!r}, "
        f"expected {_MAGIC.decode()!r})",
        input=str(p),
    )


def load_checkpoint(path: str | Path, kind: str) -> dict[str, Any]:
    """Read a checkpoint of ``kind`` written by :func:`save_checkpoint`.

    Verifying its content hash before anything is unpickled.

    Raises:
        CheckpointError: missing, unreadable, corrupted (any changed byte), foreign (not a
            reftraj checkpoint) or of another kind or version; the message names the file.
    """
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"checkpoint {p} does not exist", input=str(p))
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise CheckpointError(f"checkpoint {p} cannot be read: {exc}", input=str(p)) from exc
    archive = _verified_archive(p, data)
    try:
        payload = torch.load(io.BytesIO(archive), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for corrupted files
        raise CheckpointError(
            f"checkpoint {p} is corrupted or not a torch file: {exc}", input=str(p)
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{p} is not a reftraj checkpoint", input=str(p))
    if payload.get("version") not in _READS:
        raise CheckpointError(
            f"checkpoint {p} has version {payload.get('version')}, this reftraj reads "
            f"{', '.join(map(str, _READS))}",
            input=str(p),
        )
    if payload.get("kind") != kind:
        raise CheckpointError(
            f"checkpoint {p} holds a {payload.get('kind')!r}, expected a {kind!r}", input=str(p)
        )
    state = payload.get("state")
    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint {p} has no state", input=str(p))
    try:
        restored: dict[str, Any] = from_storable(state)
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise CheckpointError(
            f"checkpoint {p} holds a malformed array: {exc}", input=str(p)
        ) from exc
    return restored


def save_policy(
    path: str | Path,
    learner: str,
    state: dict[str, Any],
    action_repeat: int = 1,
    residual: ResidualSpec | None = None,
) -> None:
    """Write a trained policy file.

    The learner's name, its ``policy_state()``, the ``action_repeat`` of its training env
    (``EnvConfig.action_repeat``: control periods each command is held for, >= 1) and, for a
    residual env (``EnvConfig.residual``), the follower its actions are added to
    (:meth:`~reftraj.env.ReachEnv.residual_spec`), in the same verified format as
    :func:`save_checkpoint`.

    Raises:
        ConfigError: ``action_repeat`` is not an integer >= 1, or ``residual`` is not a
            :class:`~reftraj.env.residual.ResidualSpec` or None.
    """
    from reftraj.env.action_repeat import check_repeat
    from reftraj.env.residual import ResidualSpec
    from reftraj.errors import ConfigError

    k = check_repeat(action_repeat, "action_repeat")
    if residual is not None and not isinstance(residual, ResidualSpec):
        raise ConfigError(
            f"residual must be a ResidualSpec or None, got {type(residual).__name__}",
            input="residual",
        )
    body: dict[str, Any] = {"learner": learner, "policy": state, "action_repeat": k}
    if residual is not None:
        body["residual"] = residual.to_dict()
    save_checkpoint(path, "policy", body)


def load_policy(path: str | Path) -> Any:
    """Read a policy file written by :func:`save_policy` and rebuild the policy.

    The result is the learner's :class:`~reftraj.learners.protocol.Policy`, a Controller,
    rebuilt by the policy loader registered for the learner named in the file, as its training
    env ran it (:func:`~reftraj.env.residual.as_trained`): a residual policy wrapped in a
    :class:`~reftraj.env.residual.ResidualController` on its follower, a policy trained with
    ``action_repeat`` k > 1 in a :class:`~reftraj.env.HeldController` of k (files without the
    fields, written before they were recorded, load as k = 1 and no residual).

    Raises:
        CheckpointError: missing or corrupted file (see :func:`load_checkpoint`), not a policy
            file, or its state does not fit the learner.
        UnknownNameError: no policy loader is registered for its learner.
    """
    from reftraj.env.action_repeat import check_repeat
    from reftraj.env.residual import ResidualSpec, as_trained
    from reftraj.errors import ConfigError
    from reftraj.learners.protocol import policy_loader

    state = load_checkpoint(path, "policy")
    try:
        name, policy_state = str(state["learner"]), state["policy"]
    except KeyError as exc:
        raise CheckpointError(f"policy file {path} lacks {exc}", input=str(path)) from exc
    try:
        repeat = check_repeat(state.get("action_repeat", 1), "action_repeat")
        raw = state.get("residual")
        residual = None if raw is None else ResidualSpec.from_dict(raw)
    except ConfigError as exc:
        raise CheckpointError(f"policy file {path}: {exc}", input=str(path)) from exc
    return as_trained(policy_loader(name)(policy_state), repeat, residual)
