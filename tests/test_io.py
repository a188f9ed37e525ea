"""reftraj._io: atomic writes honour the umask; strict JSON; orphan temporaries."""

from __future__ import annotations

import json
import math
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from reftraj._io import atomic_write_text, json_dumps


@pytest.fixture
def umask() -> Iterator[None]:
    old = os.umask(0o022)
    yield
    os.umask(old)


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_atomic_writes_honour_the_umask(umask: None, tmp_path: Path, mask: int, mode: int) -> None:
    os.umask(mask)
    target = tmp_path / "report.md"
    atomic_write_text(target, "hello")
    assert stat.S_IMODE(target.stat().st_mode) == mode  # 0600 whatever the umask before
    assert target.read_text() == "hello"
    assert [p.name for p in tmp_path.iterdir()] == ["report.md"]  # no temporary left


def test_json_is_strict() -> None:
    text = json_dumps({"a": math.nan, "b": [np.float32(1.5), np.inf], "c": np.arange(2)})
    assert json.loads(text) == {"a": None, "b": [1.5, None], "c": [0, 1]}
    assert "NaN" not in text and "Infinity" not in text
