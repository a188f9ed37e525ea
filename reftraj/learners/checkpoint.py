"""Checkpoint files: written atomically, read with ``torch.load(weights_only=True)``.

A checkpoint is a nested dict of tensors, numbers, strings, lists and dicts. NumPy arrays are
stored as tensors tagged so they come back as arrays. The header (``format``, ``version``,
``kind``) lets a foreign or corrupted file be refused with a clear error before anything is
overwritten.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import torch

from reftraj._io import atomic_write_bytes
from reftraj.errors import CheckpointError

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
VERSION = 1
_NP = "__ndarray__"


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


def save_checkpoint(path: str | Path, kind: str, state: dict[str, Any]) -> None:
    """Write ``state`` to ``path`` atomically (a crash leaves the previous file intact)."""
    payload = {"format": FORMAT, "version": VERSION, "kind": kind, "state": to_storable(state)}
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: str | Path, kind: str) -> dict[str, Any]:
    """Read a checkpoint of ``kind`` written by :func:`save_checkpoint`.

    Raises:
        CheckpointError: missing, unreadable, corrupted, foreign (not a reftraj checkpoint) or of
            another kind or version.
    """
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"checkpoint {p} does not exist", input=str(p))
    try:
        payload = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for corrupted files
        raise CheckpointError(
            f"checkpoint {p} is corrupted or not a torch file: {exc}", input=str(p)
        ) from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{p} is not a reftraj checkpoint", input=str(p))
    if payload.get("version") != VERSION:
        raise CheckpointError(
            f"checkpoint {p} has version {payload.get('version')}, this reftraj reads {VERSION}",
            input=str(p),
        )
    if payload.get("kind") != kind:
        raise CheckpointError(
            f"checkpoint {p} holds a {payload.get('kind')!r}, expected a {kind!r}", input=str(p)
        )
    state = payload.get("state")
    if not isinstance(state, dict):
        raise CheckpointError(f"checkpoint {p} has no state", input=str(p))
    restored: dict[str, Any] = from_storable(state)
    return restored


def save_policy(path: str | Path, learner: str, state: dict[str, Any]) -> None:
    """Write a trained policy file: the learner's name and its ``policy_state()``."""
    save_checkpoint(path, "policy", {"learner": learner, "policy": state})


def load_policy(path: str | Path) -> Any:
    """Read a policy file written by :func:`save_policy` and rebuild the
    :class:`~reftraj.learners.protocol.Policy` (a Controller).

    Raises:
        CheckpointError: not a policy file, or its state does not fit the learner.
        UnknownNameError: no policy loader is registered for its learner.
    """
    from reftraj.learners.protocol import policy_loader

    state = load_checkpoint(path, "policy")
    try:
        name, policy_state = str(state["learner"]), state["policy"]
    except KeyError as exc:
        raise CheckpointError(f"policy file {path} lacks {exc}", input=str(path)) from exc
    return policy_loader(name)(policy_state)
