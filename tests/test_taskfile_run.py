"""A user's task file end to end: `reftraj template`, `reftraj tasks FILE`, `reftraj run FILE`.

The task: a UR5 on a mounting table that touches its base (an allowed pair), a crate beside
it, a Cartesian goal solved by IK; 500 training steps, the baselines and the report.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from reftraj.cli import main
from reftraj.learners import episode_steps_for
from reftraj.planning import Path as JointPath
from reftraj.run_folder import run_task_of
from reftraj.tasks import load_task_file

#: A user's task file: a UR5 on a mounting table that touches its base, a crate, a Cartesian goal.
USER_TASK = (Path(__file__).parent / "data" / "ur5_crate_task.toml").read_text()


def test_template_and_tasks_commands(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "mine.toml"
    assert main(["template", str(p)]) == 0
    assert f"reftraj run {p}" in capsys.readouterr().out
    assert main(["template", str(p)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert main(["template", "-"]) == 0
    assert capsys.readouterr().out == p.read_text()
    assert main(["tasks", str(p), "bookshelf-1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == ["my-task", "bookshelf-1"]
    (tmp_path / "bad.toml").write_text('[robot]\nname = "ur5"\ncolour = 1\n')
    assert main(["tasks", str(tmp_path / "bad.toml")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "robot.colour" in err


def test_reftraj_run_a_user_task_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    task_file = tmp_path / "task.toml"
    task_file.write_text(USER_TASK)
    out = tmp_path / "run"
    argv = ["run", str(task_file), "--budget", "500", "--out", str(out), "--no-progress"]
    assert main([*argv, "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    by = {r["method"]: r for r in rows if r.get("yardstick") != "paper"}
    assert by["rrt-ruckig-stop"]["verified"] and by["rrt-pid"]["verified"]
    config = json.loads((out / "config.json").read_text())
    tf = load_task_file(task_file)
    assert config["task"] == "ur5-crate"
    assert config["task_file"] == {
        "path": str(task_file.resolve()),
        "sha256": tf.digest,
        "text": USER_TASK,
    }
    # "auto": the env's length from the reference, 2 x its Ruckig time, at least 300 steps
    env = config["train"]["env"]
    assert env["max_steps"] is None and env["episode_factor"] == 2.0
    reference = JointPath(np.load(out / "reference.npy"))
    steps = episode_steps_for(tf.task, reference, "acceleration")
    assert 300 <= steps < 1000
    report = (out / "report.md").read_text()
    assert report.startswith("# reftraj run: ur5-crate")
    assert f"episodes of up to {steps} steps ({steps * 0.0035:.2f} s; 2 x the reference's" in report
    rebuilt = run_task_of(out)  # what the replay and the plots use
    assert rebuilt.name == "ur5-crate" and rebuilt.allowed_collisions == tf.task.allowed_collisions
    # an edited task file is not the run's: a resume is refused, naming it
    task_file.write_text(USER_TASK.replace("0.45, -0.3", "0.45, -0.35"))
    assert main([*argv, "--resume"]) == 2
    assert "task_file" in capsys.readouterr().err
