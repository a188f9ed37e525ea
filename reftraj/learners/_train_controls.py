"""The controls of a training run: stop signals and the progress display."""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: Signals that stop a run at the next episode boundary with a checkpoint.
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def _stop_flag() -> Iterator[dict[str, bool]]:
    """Turn SIGINT and SIGTERM into a request to stop at the next episode boundary.

    A second signal restores the previous handlers and acts at once (KeyboardInterrupt for
    SIGINT (Ctrl-C), the previous disposition for SIGTERM). The previous handlers are restored
    on exit.
    """
    flag = {"stop": False}
    previous: dict[int, Any] = {}

    def restore() -> None:
        for sig, old in previous.items():
            signal.signal(sig, old)
        previous.clear()

    def handler(signum: int, frame: Any) -> None:
        if flag["stop"]:  # a second signal: give up at once
            restore()
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            signal.raise_signal(signum)
            return
        flag["stop"] = True

    try:
        for sig in _STOP_SIGNALS:
            old = signal.getsignal(sig)
            signal.signal(sig, handler)
            previous[sig] = old
    except ValueError:  # not in the main thread: no handlers
        restore()
    try:
        yield flag
    finally:
        restore()


class _Progress:
    def __init__(self, total: int, enabled: bool, initial: int) -> None:
        self.bar: Any = None
        self.enabled = enabled
        if enabled:
            try:
                from tqdm import tqdm

                self.bar = tqdm(total=total, initial=initial, unit="step", dynamic_ncols=True)
            except ImportError:
                self.bar = None

    def update(self, n: int, **postfix: Any) -> None:
        if self.bar is not None:
            self.bar.update(n)
            if postfix:
                self.bar.set_postfix(postfix, refresh=False)

    def line(self, text: str) -> None:
        if self.enabled and self.bar is None:
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
