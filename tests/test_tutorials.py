"""Every tutorial in docs/tutorials runs to the end without error."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

TUTORIALS = sorted((Path(__file__).resolve().parents[1] / "docs" / "tutorials").glob("*.py"))


@pytest.mark.parametrize("script", TUTORIALS, ids=[p.stem for p in TUTORIALS])
def test_tutorial_runs(script: Path) -> None:
    env = dict(os.environ, REFTRAJ_TUTORIAL_QUICK="1")
    res = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=300, env=env
    )
    assert res.returncode == 0, f"{script.name} failed:\n{res.stdout[-2000:]}\n{res.stderr[-4000:]}"


def test_there_are_tutorials() -> None:
    assert TUTORIALS, "docs/tutorials has no tutorial"
