"""Tests of reftraj.planning.shortcut (random shortcutting) and reftraj.planning.reference."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import dense_free
from paper_facts import TASK_NAMES

from reftraj.errors import ConfigError, PlanningError
from reftraj.planning import (
    Path,
    Reference,
    ReferenceConfig,
    RRTConfig,
    ShortcutConfig,
    plan,
    plan_reference,
    shortcut,
)

LENGTH_TOL = 1e-9  # [rad] rounding allowed on "never longer"


@pytest.fixture(scope="module")
def raw_paths(tasks):
    """RRT-Connect paths (a few seeds) of the tasks whose straight line collides."""
    out = []
    for name in ("bookshelf-2", "bookshelf-4", "bookshelf-6"):
        task = tasks[name]
        for seed in range(3):
            cfg = RRTConfig(step_size=0.5)  # more vertices: more to shortcut
            res = plan(task.checker, task.start, task.goal, np.random.default_rng(seed), cfg)
            out.append((task, res.path))
    return out


def is_ordered_subset(sub: np.ndarray, full: np.ndarray) -> bool:
    """Whether the rows of ``sub`` appear in ``full`` in the same order (exact equality)."""
    k = 0
    for row in sub:
        while k < len(full) and not np.array_equal(full[k], row):
            k += 1
        if k == len(full):
            return False
        k += 1
    return True


# ---------------------------------------------------------------------------------- shortcut
def test_shortcut_output_is_valid(raw_paths):
    for task, raw in raw_paths:
        out = shortcut(raw, task.checker, np.random.default_rng(0))
        assert task.checker.path_free(out)
        assert dense_free(task.checker, out)
        assert np.array_equal(out.start, raw.start) and np.array_equal(out.end, raw.end)
        assert out.length() <= raw.length() + LENGTH_TOL
        assert is_ordered_subset(out.waypoints, raw.waypoints)
        assert len(out) <= len(raw)


def _random_free_walk(task, rng: np.random.Generator, n: int = 10) -> Path:
    """A random collision-free walk of ``n`` segments from the task's start (segments checked)."""
    pts = [task.start]
    while len(pts) <= n:
        q = pts[-1] + rng.normal(0.0, 0.25, task.robot.nq)
        if task.robot.limits.within(q) and task.checker.segment_free(pts[-1], q):
            pts.append(q)
    return Path(np.stack(pts))


@pytest.mark.parametrize("refine", [0, 15])
def test_shortcut_properties_on_random_walks(tasks, refine):
    task = tasks["bookshelf-3"]
    for seed in range(6):
        walk = _random_free_walk(task, np.random.default_rng(seed))
        out = shortcut(
            walk, task.checker, np.random.default_rng(seed), ShortcutConfig(refine=refine)
        )
        assert out.length() <= walk.length() + LENGTH_TOL
        assert np.array_equal(out.start, walk.start) and np.array_equal(out.end, walk.end)
        assert task.checker.path_free(out)
        if refine == 0:
            assert is_ordered_subset(out.waypoints, walk.waypoints)


def test_shortcut_shortens_rrt_paths(raw_paths):
    gains = [
        raw.length() - shortcut(raw, t.checker, np.random.default_rng(1)).length()
        for t, raw in raw_paths
    ]
    assert all(g >= -LENGTH_TOL for g in gains)
    assert sum(g > 0.1 for g in gains) >= len(gains) // 2


def test_converged_shortcut_is_a_local_optimum(raw_paths):
    # With a large budget every vertex pair gets tried: no remaining pair can be shortcut.
    task, raw = raw_paths[4]
    out = shortcut(raw, task.checker, np.random.default_rng(2), ShortcutConfig(iterations=10**6))
    wp = out.waypoints
    for i in range(len(wp) - 2):
        for j in range(i + 2, len(wp)):
            assert not task.checker.segment_free(wp[i], wp[j]), (i, j)


def test_one_iteration_removes_at_most_one_run_of_vertices(raw_paths):
    task, raw = raw_paths[3]
    out = shortcut(raw, task.checker, np.random.default_rng(3), ShortcutConfig(iterations=1))
    assert is_ordered_subset(out.waypoints, raw.waypoints)
    kept = [int(np.flatnonzero((raw.waypoints == q).all(axis=1))[0]) for q in out.waypoints]
    gaps = np.diff(kept)
    assert np.count_nonzero(gaps > 1) <= 1


def test_collinear_vertices_are_removed(tasks):
    task = tasks["bookshelf-1"]
    assert task.checker.segment_free(task.start, task.goal)  # precondition
    s = np.linspace(0.0, 1.0, 12)[:, None]
    path = Path(task.start + s * (task.goal - task.start))
    path = Path(np.concatenate([[task.start], path.waypoints[1:-1], [task.goal]]))
    out = shortcut(path, task.checker, np.random.default_rng(0))
    assert len(out) == 2
    assert np.array_equal(out.waypoints, np.stack([task.start, task.goal]))


def test_refine_shortens_further_and_stays_valid(raw_paths):
    for task, raw in raw_paths[3:6]:
        plain = shortcut(raw, task.checker, np.random.default_rng(5))
        refined = shortcut(raw, task.checker, np.random.default_rng(5), ShortcutConfig(refine=40))
        assert task.checker.path_free(refined)
        assert dense_free(task.checker, refined)
        assert np.array_equal(refined.start, raw.start) and np.array_equal(refined.end, raw.end)
        # the vertex stage is the same (same seed), refining only ever shortens it
        assert refined.length() <= plain.length() + LENGTH_TOL
    assert refined.length() < plain.length()  # bookshelf-4: the vertex stage leaves kinks


def test_refine_is_deterministic_and_checks_kept_input_segments(tasks, raw_paths):
    task, raw = raw_paths[2]
    cfg = ShortcutConfig(refine=30)
    a = shortcut(raw, task.checker, np.random.default_rng(9), cfg)
    b = shortcut(raw, task.checker, np.random.default_rng(9), cfg)
    assert a.waypoints.tobytes() == b.waypoints.tobytes()
    bs2 = tasks["bookshelf-2"]
    with pytest.raises(PlanningError, match="segment 0"):
        shortcut(Path(np.stack([bs2.start, bs2.goal])), bs2.checker, np.random.default_rng(0), cfg)


def test_same_seed_same_shortcut(raw_paths):
    task, raw = raw_paths[5]
    a = shortcut(raw, task.checker, np.random.default_rng(11))
    b = shortcut(raw, task.checker, np.random.default_rng(11))
    assert a.waypoints.tobytes() == b.waypoints.tobytes()


def test_min_gain_above_any_gain_keeps_the_path(raw_paths):
    task, raw = raw_paths[0]
    cfg = ShortcutConfig(min_gain=1e6)
    out = shortcut(raw, task.checker, np.random.default_rng(0), cfg)
    assert out.waypoints.tobytes() == raw.waypoints.tobytes()


def test_coarser_resolution_is_honoured(raw_paths):
    task, raw = raw_paths[1]
    out = shortcut(raw, task.checker, np.random.default_rng(0), ShortcutConfig(resolution=0.03))
    assert task.checker.path_free(out, resolution=0.03)


def test_colliding_input_segment_that_survives_is_an_error(tasks):
    task = tasks["bookshelf-2"]
    assert not task.checker.segment_free(task.start, task.goal)
    path = Path(np.stack([task.start, task.goal]))  # nothing to shortcut: the segment stays
    with pytest.raises(PlanningError, match="segment 0") as info:
        shortcut(path, task.checker, np.random.default_rng(0))
    assert info.value.input == "path"
    # the caller's guarantee skips the final check (documented)
    out = shortcut(path, task.checker, np.random.default_rng(0), input_free=True)
    assert out.waypoints.tobytes() == path.waypoints.tobytes()


def test_colliding_input_segment_that_is_shortcut_away_is_fine(tasks):
    task = tasks["bookshelf-1"]
    rng = np.random.default_rng(0)
    while True:  # a colliding via point: start -> bad -> goal collides, start -> goal is free
        bad = task.robot.random_configuration(rng)
        if task.checker.in_collision(bad):
            break
    path = Path(np.stack([task.start, bad, task.goal]))
    out = shortcut(path, task.checker, np.random.default_rng(0))
    assert np.array_equal(out.waypoints, np.stack([task.start, task.goal]))


@pytest.mark.parametrize("refine", [0, 10])
def test_colliding_first_waypoint_is_never_accepted(tasks, refine):
    task = tasks["bookshelf-1"]
    rng = np.random.default_rng(1)
    while True:
        bad = task.robot.random_configuration(rng)
        if task.checker.in_collision(bad):
            break
    path = Path(np.stack([bad, task.start, task.goal]))
    with pytest.raises(PlanningError, match="collides on its segment 0"):
        shortcut(path, task.checker, np.random.default_rng(0), ShortcutConfig(refine=refine))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"iterations": 0},
        {"iterations": -3},
        {"iterations": 2.5},
        {"iterations": True},
        {"resolution": 0.0},
        {"resolution": float("nan")},
        {"min_gain": -0.1},
        {"min_gain": float("inf")},
        {"refine": -1},
        {"refine": 1.5},
        {"refine": True},
    ],
)
def test_bad_shortcut_config_is_rejected(kwargs):
    with pytest.raises(ConfigError) as info:
        ShortcutConfig(**kwargs)
    assert info.value.input == next(iter(kwargs))


def test_bad_shortcut_arguments(tasks):
    task = tasks["bookshelf-1"]
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match="Path"):
        shortcut(np.stack([task.start, task.goal]), task.checker, rng)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="joints"):
        shortcut(Path(np.zeros((2, 5))), task.checker, rng)
    with pytest.raises(ConfigError, match="rng"):
        shortcut(Path(np.stack([task.start, task.goal])), task.checker, 0)  # type: ignore[arg-type]


def test_shortcut_config_from_dict():
    assert ShortcutConfig.from_dict({"iterations": 5}) == ShortcutConfig(iterations=5)
    with pytest.raises(ConfigError, match="unknown shortcut keys"):
        ShortcutConfig.from_dict({"iters": 5})


# ---------------------------------------------------------------------------------- reference
@pytest.mark.parametrize("name", TASK_NAMES)
def test_plan_reference_every_task(tasks, name):
    task = tasks[name]
    ref = plan_reference(task, np.random.default_rng(0))
    assert isinstance(ref, Reference)
    for p in (ref.path, ref.raw_path):
        assert task.checker.path_free(p)
        assert dense_free(task.checker, p)
        assert np.array_equal(p.start, task.start) and np.array_equal(p.end, task.goal)
    assert ref.path.length() <= ref.raw_path.length() + LENGTH_TOL
    assert ref.planning_time >= 0 and ref.shortcut_time >= 0
    assert ref.total_time == pytest.approx(ref.planning_time + ref.shortcut_time)


def test_plan_reference_is_deterministic(tasks):
    task = tasks["bookshelf-5"]
    a = plan_reference(task, np.random.default_rng(4))
    b = plan_reference(task, np.random.default_rng(4))
    assert a.path.waypoints.tobytes() == b.path.waypoints.tobytes()
    assert a.raw_path.waypoints.tobytes() == b.raw_path.waypoints.tobytes()


def test_plan_reference_with_other_resolutions(tasks):
    task = tasks["bookshelf-3"]
    cfg = ReferenceConfig(rrt=RRTConfig(resolution=0.02), shortcut=ShortcutConfig(resolution=0.01))
    ref = plan_reference(task, np.random.default_rng(0), cfg)
    assert task.checker.path_free(ref.path, resolution=0.01)


def test_reference_config():
    cfg = ReferenceConfig.from_dict({"rrt": {"step_size": 0.5}, "shortcut": {"iterations": 9}})
    assert cfg.rrt.step_size == 0.5 and cfg.shortcut.iterations == 9
    assert ReferenceConfig.from_dict({}) == ReferenceConfig()
    with pytest.raises(ConfigError, match="unknown reference keys"):
        ReferenceConfig.from_dict({"rtt": {}})
    with pytest.raises(ConfigError, match="rrt"):
        ReferenceConfig(rrt={"step_size": 1.0})  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="shortcut"):
        ReferenceConfig(shortcut=None)  # type: ignore[arg-type]
