"""Scoped torch settings of the learner's update (package-private).

Torch's intra-op thread count and denormal flushing, restored when the block ends.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import torch

_THREAD_LOCK = threading.Lock()


@contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``n`` torch intra-op threads (None: as set), restoring them after."""
    if n is None or n == torch.get_num_threads():
        yield
        return
    with _THREAD_LOCK:
        previous = torch.get_num_threads()
        torch.set_num_threads(n)
        try:
            yield
        finally:
            torch.set_num_threads(previous)


def denormals_flushed() -> bool:
    """Whether this thread flushes denormal floats (a denormal survives a multiply otherwise)."""
    return float(torch.tensor([1e-39]).mul_(1.0)) == 0.0


@contextmanager
def flush_denormal(on: bool) -> Iterator[None]:
    """With ``on``, flush denormal floats to zero in the block (a setting already on is kept)."""
    if not on or denormals_flushed():
        yield
        return
    supported = torch.set_flush_denormal(True)
    try:
        yield
    finally:
        if supported:
            torch.set_flush_denormal(False)
