"""Torch plumbing of the fused learner update (package-private).

Scoped settings (torch's intra-op thread count, denormal flushing), restored when the block
ends, and :class:`Staging`: the host arrays a step's inputs are written into and their torch
views on the learner's device.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import torch
from numpy.typing import NDArray
from torch import Tensor

F32 = NDArray[np.float32]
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


class Staging:
    """Host arrays of one step's inputs and their torch views on the learner's device.

    On the CPU the torch tensors share memory with the NumPy arrays (no copies); elsewhere
    :meth:`push` copies the host arrays over.
    """

    def __init__(self, device: torch.device, shapes: dict[str, tuple[int, ...]]) -> None:
        self.cpu = device.type == "cpu"
        self.np: dict[str, F32] = {}
        self.t: dict[str, Tensor] = {}
        for k, s in shapes.items():
            host = torch.zeros(s, dtype=torch.float32)
            self.np[k] = host.numpy()
            self.t[k] = host if self.cpu else host.to(device)
        self._host = {k: torch.from_numpy(v) for k, v in self.np.items()}

    def push(self, *names: str) -> None:
        """Copy the named host arrays to the device (nothing to do on the CPU)."""
        if not self.cpu:
            for k in names:
                self.t[k].copy_(self._host[k], non_blocking=False)
