"""reftraj.viz: the HTML replay in a real headless browser, the plots' axes and lines, and the
offscreen renderer's images."""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import _browser  # tests/_browser.py, beside this file
import numpy as np
import pytest

from reftraj import Scene, Task, Trajectory
from reftraj.errors import ConfigError
from reftraj.planning.path import Path as JointPath
from reftraj.timing.ruckig import TimingConfig, time_parameterize
from reftraj.viz import (
    Camera,
    Renderer,
    plot_frontier,
    plot_joint_profiles,
    plot_learning_curves,
    render_rgb,
    replay_html,
    replay_run,
    write_run_views,
)
from reftraj.viz._geometry import (
    box_mesh,
    capsule_mesh,
    cone_mesh,
    cylinder_mesh,
    robot_parts,
    sphere_mesh,
)

pytest.importorskip("matplotlib")
RESULTS = Path(__file__).resolve().parent.parent / "benchmarks" / "results"
HAS_MESHCAT = importlib.util.find_spec("meshcat") is not None
needs_meshcat = pytest.mark.skipif(
    not HAS_MESHCAT, reason="meshcat (viz/dev extra) is not installed: no viewer to embed"
)


@pytest.fixture(scope="module")
def task(tasks: dict[str, Task]) -> Task:
    return tasks["bookshelf-1"]


@pytest.fixture(scope="module")
def motions(task: Task) -> dict[str, Trajectory]:
    """Two executable motions from start to goal (Ruckig through a collision-free via point)."""
    path = JointPath(np.stack([task.start, task.goal]))
    blend = time_parameterize(path, task.robot.limits, checker=task.checker).trajectory
    stop = time_parameterize(
        path, task.robot.limits, TimingConfig(mode="stop", velocity_scale=0.5)
    ).trajectory
    return {"rrt-ruckig-blend": blend, "slow-stop": stop}


# ----------------------------------------------------------------------------- geometry


@pytest.mark.parametrize(
    ("mesh", "volume"),
    [
        (box_mesh([0.1, 0.2, 0.3]), 0.006),
        (sphere_mesh(0.5), 4 / 3 * math.pi * 0.125),
        (cylinder_mesh(0.5, 2.0), math.pi * 0.5),
        (capsule_mesh(0.5, 2.0), math.pi * 0.5 + 4 / 3 * math.pi * 0.125),
        (cone_mesh(0.5, 2.0), math.pi * 0.5 / 3),
    ],
)
def test_primitive_meshes_are_closed_outward_and_of_the_right_volume(mesh, volume) -> None:
    v = mesh.vertices[mesh.faces]
    signed = np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0
    # tessellation loses < 4 % of a round shape's volume (24 segments); a box is exact
    assert signed == pytest.approx(volume, rel=0.04)
    assert signed <= volume * (1 + 1e-9)
    normals = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    assert (np.einsum("ij,ij->i", normals, v.mean(axis=1)) > 0).all()  # outward (convex, centred)
    assert mesh.outward


def test_robot_parts_cover_every_link(task: Task) -> None:
    parts = robot_parts(task.robot)
    assert [p.name for p in parts] == [o.name for o in task.robot.visual_model.geometryObjects]
    assert all(len(p.mesh.faces) > 0 for p in parts)


# ----------------------------------------------------------------------------- renderer


def _changed(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels that differ by more than 30 in some channel."""
    return float((np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 30).mean())


def test_render_rgb_shape_content_and_motion(task: Task) -> None:
    start = render_rgb(task, task.start, width=160, height=120)
    assert start.shape == (120, 160, 3) and start.dtype == np.uint8
    assert start.std() > 20  # not a blank image
    renderer = Renderer(task.robot, task.scene, 160, 120)
    assert np.array_equal(renderer.render(task.start), start)  # same view, deterministic
    goal = renderer.render(task.goal)
    assert 0.01 < _changed(start, goal) < 0.5  # the arm moved, the scene stayed
    empty = Renderer(task.robot, None, 160, 120, camera=renderer.camera).render(task.start)
    assert _changed(start, empty) > 0.2  # the bookcase and the floor are drawn
    wood = (start[..., 0].astype(int) - start[..., 2] > 40) & (start[..., 0] > 100)
    assert wood.mean() > 0.05
    big = Renderer(task.robot, task.scene, 320, 240)
    marked = big.render(task.start, goal=task.robot.frame_position(task.goal))
    green = (marked[..., 1].astype(int) - marked[..., 0] > 40) & (marked[..., 1] > 90)
    assert green.sum() > 8 and not ((start[..., 1].astype(int) - start[..., 0]) > 40).any()


def test_auto_geometry_draws_detailed_meshes_through_their_collision_shapes(panda) -> None:
    visual = sum(len(p.mesh.faces) for p in robot_parts(panda, "visual"))
    auto = robot_parts(panda, "auto")
    assert visual > 20_000  # Franka's visual meshes
    assert [p.name for p in auto] == [p.name for p in robot_parts(panda, "collision")]
    with pytest.raises(ConfigError, match="geometry"):
        robot_parts(panda, "wire")  # type: ignore[arg-type]


def test_render_rgb_of_a_robot_alone_and_bad_inputs(task: Task) -> None:
    img = render_rgb(task.robot, width=64, height=48, camera=Camera(distance=3.0))
    assert img.shape == (48, 64, 3) and img.std() > 5
    with pytest.raises(ConfigError, match="width"):
        render_rgb(task, width=0)
    with pytest.raises(ConfigError, match="elevation"):
        Camera(elevation=95.0)
    with pytest.raises(ConfigError, match="q"):
        render_rgb(task, np.zeros(3))


# ----------------------------------------------------------------------------- plots


def test_learning_curves_median_band_and_labels(tmp_path: Path) -> None:
    src = RESULTS / "learning_bookshelf-1_full_acceleration.jsonl"
    fig = plot_learning_curves([src], path=tmp_path / "learning.png")
    assert (tmp_path / "learning.png").stat().st_size > 10_000
    verified, time_ax = fig.axes
    assert time_ax.get_xlabel() == "env steps"
    assert verified.get_ylabel() == "greedy policy verified (fraction)"
    assert time_ax.get_ylabel() == "greedy time to rest [s]"
    labels = [t.get_text() for t in time_ax.get_legend().get_texts()]
    assert "bookshelf-1 full acceleration: median of 5 seeds" in labels
    assert "min-max over seeds" in labels and "rest bound 0.304 s" in labels
    # the mean over seeds of the last evaluation: 4 of the 5 seeds verified? read the data
    rows = [json.loads(line) for line in src.read_text().splitlines()]
    last = np.mean([r["evaluations"][-1]["eval_verified"] for r in rows])
    mean_line = verified.get_lines()[0]
    assert mean_line.get_ydata()[-1] == pytest.approx(last)
    assert len(time_ax.collections) == 1  # the band
    seed_lines = [ln for ln in time_ax.get_lines() if ln.get_linewidth() < 1]
    assert len(seed_lines) == 5


def test_learning_curves_from_a_runs_eval_jsonl(tmp_path: Path) -> None:
    run = tmp_path / "myrun" / "train"
    run.mkdir(parents=True)
    evals = [
        {"step": 100, "eval_verified": 0.0, "eval_time_to_rest": math.nan},
        {"step": 200, "eval_verified": 1.0, "eval_time_to_rest": 0.5},
    ]
    (run / "eval.jsonl").write_text("".join(json.dumps(e) + "\n" for e in evals))
    fig = plot_learning_curves(run / "eval.jsonl")
    labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert labels == ["myrun: median of 1 seed"]  # one seed: no band
    assert list(fig.axes[1].get_lines()[0].get_ydata()[-1:]) == [0.5]
    empty = plot_learning_curves([{"evaluations": [evals[0]], "task": "t"}])
    assert "no value yet" in empty.axes[1].texts[0].get_text()
    src = RESULTS / "learning_bookshelf-1_full_acceleration.jsonl"
    iqr = plot_learning_curves(src, band="iqr")
    assert "25-75 % of seeds" in [t.get_text() for t in iqr.axes[1].get_legend().get_texts()]
    with pytest.raises(ConfigError, match="band"):
        plot_learning_curves(run / "eval.jsonl", band="sd")
    with pytest.raises(ConfigError, match="no learning curve"):
        plot_learning_curves([{"task": "x"}])


def test_joint_profiles_against_the_limits(task: Task, motions, tmp_path: Path) -> None:
    fig = plot_joint_profiles(motions, task.robot.limits, path=tmp_path / "joints.png")
    assert (tmp_path / "joints.png").is_file()
    n = task.robot.nq
    assert len(fig.axes) == 3 * n
    assert [fig.axes[j].get_title() for j in range(n)] == list(task.robot.limits.names)
    assert [fig.axes[r * n].get_ylabel() for r in range(3)] == [
        "position [rad]",
        "velocity [rad/s]",
        "acceleration [rad/s²]",
    ]
    acc = fig.axes[2 * n + 1]  # joint 2's accelerations
    assert acc.get_xlabel() == "time [s]"
    lines = acc.get_lines()
    assert [ln.get_label() for ln in lines[:2]] == list(motions)
    limit = task.robot.limits.acceleration[1]
    assert sorted(ln.get_ydata()[0] for ln in lines[2:]) == pytest.approx([-limit, limit])
    assert np.abs(lines[0].get_ydata()).max() <= limit * (1 + 1e-6)
    with pytest.raises(ConfigError, match="quantities"):
        plot_joint_profiles(motions, task.robot.limits, ["torque"])


def test_frontier_plot(tmp_path: Path) -> None:
    src = RESULTS / "frontier_bookshelf-1.jsonl"
    fig = plot_frontier(src, path=tmp_path / "frontier.png")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "acceleration cap [x the published limits]"
    assert ax.get_ylabel() == "time to rest at the goal [s]"
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert labels[0] == "bound (obstacles ignored)" and "pid" in labels and "rl" in labels
    bound = ax.get_lines()[0]
    assert list(bound.get_xdata()) == [0.25, 0.5, 1.0, 2.0, 4.0]
    assert bound.get_ydata()[2] == pytest.approx(0.3045)
    with pytest.raises(ConfigError, match="no frontier row"):
        plot_frontier(src, task="open-computer")


# ----------------------------------------------------------------------------- replay


@needs_meshcat
def test_replay_html_is_standalone_and_holds_the_motions(
    task: Task, motions, tmp_path: Path
) -> None:
    out = replay_html(
        task, motions, tmp_path / "r" / "replay.html", reference=[task.start, task.goal]
    )
    text = out.read_text()
    assert text.startswith("<!DOCTYPE html>") and "MeshCat" in text
    assert 'src="http' not in text and 'href="http' not in text  # nothing fetched from outside
    data = json.loads(
        text.split('<script id="reftraj-data" type="application/json">')[1].split("</script>")[0]
    )
    assert [m["name"] for m in data["legend"]] == list(motions)
    assert data["duration"] == pytest.approx(max(t.duration for t in motions.values()))
    assert data["has_reference"] and data["has_ground"]
    paths = {o["path"] for o in data["objects"]}
    assert "/reftraj/scene/back" in paths and "/reftraj/goal/tcp" in paths
    assert "/reftraj/methods/slow-stop/tcp" in paths
    with pytest.raises(ConfigError, match="joints"):
        replay_html(
            task, {"bad": Trajectory.from_positions(np.zeros((3, 2)), 0.1)}, tmp_path / "x.html"
        )


@needs_meshcat
def test_replay_run_reads_a_run_folder(task: Task, motions, tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "trajectories").mkdir(parents=True)
    with pytest.raises(ConfigError, match=r"config\.json"):
        replay_run(run)
    (run / "config.json").write_text(
        json.dumps({"format": "reftraj-run", "task": "bookshelf-1", "seed": 0})
    )
    with pytest.raises(ConfigError, match=r"no <method>\.npz"):
        replay_run(run)
    for name, traj in motions.items():
        traj.save(run / "trajectories" / f"{name}.npz")
    np.save(run / "reference.npy", np.stack([task.start, task.goal]))
    out = replay_run(run)
    assert out == run / "replay.html"
    assert all(name in out.read_text() for name in motions)
    (run / "train").mkdir()
    (run / "train" / "eval.jsonl").write_text(
        json.dumps({"step": 10, "eval_verified": 1.0, "eval_time_to_rest": 0.4}) + "\n"
    )
    views = write_run_views(run, tmp_path / "views", replay=False)
    assert set(views) == {"joint_profiles", "learning_curves"}
    assert all(p.stat().st_size > 10_000 for p in views.values())


@needs_meshcat
def test_replay_renders_in_a_headless_browser(task: Task, motions, tmp_path: Path) -> None:
    browser, why = _browser.chromium()
    if browser is None:
        pytest.skip(f"no headless browser: {why}")
    one = {"rrt-ruckig-blend": motions["rrt-ruckig-blend"]}
    full = replay_html(task, one, tmp_path / "full.html")
    bare = Task("empty", task.robot, Scene(), task.start, task.goal)
    empty = replay_html(bare, one, tmp_path / "empty.html")
    shot = _browser.screenshot(full, tmp_path / "full.png", "#t=end")
    assert shot.shape[2] == 3 and shot.std() > 20  # not blank
    blank = _browser.screenshot(empty, tmp_path / "empty.png", "#t=end")
    assert _changed(shot, blank) > 0.05  # the bookcase and the floor are there
    wood = (shot[..., 0].astype(int) - shot[..., 2] > 60) & (shot[..., 1] > 100)
    wood_empty = (blank[..., 0].astype(int) - blank[..., 2] > 60) & (blank[..., 1] > 100)
    assert wood.mean() > 0.02 and wood_empty.mean() < 0.005
