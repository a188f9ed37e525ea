"""The README's task file (section "Your own problem") loads and is the task it says it is."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

import reftraj

README = Path(__file__).resolve().parent.parent / "README.md"


def _own_problem_toml() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Your own problem", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```toml\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, "the section shows exactly one task file"
    return blocks[0]


def test_readme_task_file_loads(tmp_path: Path) -> None:
    path = tmp_path / "task.toml"
    path.write_text(_own_problem_toml(), encoding="utf-8")
    task = reftraj.load_task(path)
    assert task.name == "ur5-crate" and task.robot.name == "ur5"
    assert set(task.scene.names) == {"table", "crate"}
    assert ("base_link", "table") in task.allowed_collisions
    assert np.allclose(np.degrees(task.start), [0.0, -90.0, 90.0, -90.0, -90.0, 0.0])
    # the goal was solved by IK: tool0 at the requested position, collision-free
    assert np.allclose(task.robot.frame_position(task.goal, "tool0"), [0.35, 0.35, 0.25], atol=1e-3)
    assert task.checker.is_valid(task.goal)
