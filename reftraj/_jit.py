"""Compiled kernels: numba (a dependency of reftraj).

The simulator's and the env's hot paths (the env step's reward distances, the plants, the
continuous check's step bound) keep a numpy implementation beside each compiled kernel as its
tested reference; each such module picks one at construction through :func:`enabled`. The
learner's kernels (sum tree, replay sampling, the fast TD3 engine) have no numpy twin.

Set ``REFTRAJ_NO_JIT=1`` to force the numpy paths of the simulator and the env (the tests run
both). Kernels are compiled on first use (about a second each) and cached on disk by numba
(``cache=True``).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["available", "enabled", "njit"]

F = TypeVar("F", bound=Callable[..., Any])

_numba: Any
try:  # pragma: no cover - depends on the installed extras
    import numba as _numba
except ImportError:  # pragma: no cover
    _numba = None


def available() -> bool:
    """Whether numba is importable."""
    return _numba is not None


def enabled() -> bool:
    """Whether compiled kernels are used.

    Numba is installed and ``REFTRAJ_NO_JIT`` is unset (or "0"). Read at each call, so a test can
    switch it with ``monkeypatch.setenv``.
    """
    return _numba is not None and os.environ.get("REFTRAJ_NO_JIT", "0") in ("", "0")


def njit(fn: F) -> F:
    """Compile a function with numba when numba is installed.

    ``numba.njit(cache=True)`` when numba is installed; the plain Python function otherwise
    (callers use the numpy path then, never the slow interpreted loop).
    """
    if _numba is None:  # pragma: no cover
        return fn
    compiled: F = _numba.njit(cache=True, nogil=True)(fn)
    return compiled
