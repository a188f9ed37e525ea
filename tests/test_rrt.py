"""Tests of reftraj.planning.rrt: RRT and RRT-Connect on the paper's tasks."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import dense_free
from paper_facts import TASK_NAMES

from reftraj.collision import interpolate_segment
from reftraj.errors import ConfigError, PlanningError
from reftraj.planning import PlanResult, RRTConfig, plan
from reftraj.planning.rrt import SegmentChecker, _check_order, _Tree


def assert_valid_plan(task, result: PlanResult) -> None:
    checker = task.checker
    path = result.path
    assert isinstance(result, PlanResult)
    assert np.array_equal(path.start, task.start), "start must be exact"
    assert np.array_equal(path.end, task.goal), "goal must be exact"
    assert checker.path_free(path), "path collides at the checker's resolution"
    assert dense_free(checker, path), "path collides at the dense resolution"
    assert all(task.robot.limits.within(q) for q in path.waypoints)
    assert result.nodes >= 2
    assert result.planning_time >= 0.0


# ---------------------------------------------------------------------------------- success
@pytest.mark.parametrize("name", TASK_NAMES)
def test_rrt_connect_solves_every_task(tasks, name):
    task = tasks[name]
    for seed in (0, 1):
        cfg = RRTConfig(try_direct=False)  # force a search even where the line is free
        result = plan(task.checker, task.start, task.goal, np.random.default_rng(seed), cfg)
        assert_valid_plan(task, result)
        assert result.iterations >= 1
        assert len(result.path) >= 2


@pytest.mark.parametrize("name", TASK_NAMES)
def test_plain_rrt_solves_every_task(tasks, name):
    task = tasks[name]
    cfg = RRTConfig(algorithm="rrt", try_direct=False)
    result = plan(task.checker, task.start, task.goal, np.random.default_rng(3), cfg)
    assert_valid_plan(task, result)


def test_plain_rrt_grown_from_the_start_is_valid_when_it_succeeds(tasks):
    task = tasks["bookshelf-2"]
    cfg = RRTConfig(algorithm="rrt", root="start", try_direct=False, max_time=20.0)
    result = plan(task.checker, task.start, task.goal, np.random.default_rng(0), cfg)
    assert_valid_plan(task, result)


def test_eager_checking_gives_valid_paths(tasks):
    task = tasks["bookshelf-5"]
    cfg = RRTConfig(lazy_resolution=None)
    result = plan(task.checker, task.start, task.goal, np.random.default_rng(0), cfg)
    assert_valid_plan(task, result)


@pytest.mark.parametrize("algorithm", ["rrt_connect", "rrt"])
def test_very_coarse_lazy_checking_is_repaired_by_verification(tasks, algorithm):
    # At 0.5 rad the trees miss many collisions; the verification at 0.01 must catch them all.
    task = tasks["bookshelf-4"]
    cfg = RRTConfig(algorithm=algorithm, lazy_resolution=0.5, try_direct=False, max_time=30.0)
    for seed in range(3):
        result = plan(task.checker, task.start, task.goal, np.random.default_rng(seed), cfg)
        assert_valid_plan(task, result)


def test_free_straight_line_is_returned_directly(tasks):
    task = tasks["bookshelf-1"]
    assert task.checker.segment_free(task.start, task.goal)  # precondition of this test
    result = plan(task.checker, task.start, task.goal, np.random.default_rng(0))
    assert len(result.path) == 2
    assert result.iterations == 0
    assert_valid_plan(task, result)


def test_custom_resolution_is_honoured(tasks):
    task = tasks["bookshelf-3"]
    cfg = RRTConfig(resolution=0.005, lazy_resolution=0.03)
    result = plan(task.checker, task.start, task.goal, np.random.default_rng(0), cfg)
    assert task.checker.path_free(result.path, resolution=0.005)


# ---------------------------------------------------------------------------------- determinism
@pytest.mark.parametrize("algorithm", ["rrt_connect", "rrt"])
def test_same_seed_same_path(tasks, algorithm):
    task = tasks["bookshelf-4"]
    cfg = RRTConfig(algorithm=algorithm)
    a = plan(task.checker, task.start, task.goal, np.random.default_rng(7), cfg)
    b = plan(task.checker, task.start, task.goal, np.random.default_rng(7), cfg)
    assert a.path.waypoints.tobytes() == b.path.waypoints.tobytes()
    assert a.iterations == b.iterations and a.nodes == b.nodes
    c = plan(task.checker, task.start, task.goal, np.random.default_rng(8), cfg)
    assert c.path.waypoints.tobytes() != a.path.waypoints.tobytes()


def test_time_budget_does_not_change_a_finished_search(tasks):
    task = tasks["bookshelf-6"]
    a = plan(task.checker, task.start, task.goal, np.random.default_rng(2), RRTConfig())
    b = plan(
        task.checker, task.start, task.goal, np.random.default_rng(2), RRTConfig(max_time=600.0)
    )
    assert a.path.waypoints.tobytes() == b.path.waypoints.tobytes()


# ---------------------------------------------------------------------------------- failures
def _colliding_configuration(task, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    for _ in range(1000):
        q = task.robot.random_configuration(rng)
        if task.checker.in_collision(q):
            return q
    raise AssertionError("no colliding configuration found")


@pytest.mark.parametrize("which", ["start", "goal"])
def test_endpoint_outside_limits_is_named(tasks, which):
    task = tasks["bookshelf-2"]
    q = task.start.copy() if which == "start" else task.goal.copy()
    q[2] = task.robot.limits.lower[2] - 0.1
    args = (q, task.goal) if which == "start" else (task.start, q)
    with pytest.raises(PlanningError, match=rf"^{which} is outside the joint limits") as info:
        plan(task.checker, *args, np.random.default_rng(0))
    assert info.value.input == which


@pytest.mark.parametrize("which", ["start", "goal"])
def test_endpoint_in_collision_is_named(tasks, which):
    task = tasks["bookshelf-2"]
    q = _colliding_configuration(task)
    args = (q, task.goal) if which == "start" else (task.start, q)
    with pytest.raises(PlanningError, match=rf"^{which} is in collision \(.*<->") as info:
        plan(task.checker, *args, np.random.default_rng(0))
    assert info.value.input == which


def test_malformed_endpoint_is_a_config_error(tasks):
    task = tasks["bookshelf-2"]
    with pytest.raises(ConfigError, match="goal"):
        plan(task.checker, task.start, task.goal[:5], np.random.default_rng(0))
    with pytest.raises(ConfigError, match="start"):
        plan(task.checker, np.full(6, np.nan), task.goal, np.random.default_rng(0))


@pytest.mark.parametrize(
    ("algorithm", "root"), [("rrt_connect", "goal"), ("rrt", "goal"), ("rrt", "start")]
)
def test_exhausted_iterations_report_best_distance(tasks, algorithm, root):
    task = tasks["bookshelf-4"]
    assert not task.checker.segment_free(task.start, task.goal)  # the line collides
    cfg = RRTConfig(algorithm=algorithm, root=root, max_iterations=1)
    with pytest.raises(PlanningError, match="iteration budget max_iterations=1") as info:
        plan(task.checker, task.start, task.goal, np.random.default_rng(0), cfg)
    msg = str(info.value)
    best = info.value.value
    line = float(np.linalg.norm(task.goal - task.start))
    assert "best distance" in msg
    assert f"{best:.4f} rad" in msg
    assert 0.0 < best <= line + 1e-12


def test_exhausted_time_is_reported(tasks):
    task = tasks["bookshelf-4"]
    cfg = RRTConfig(max_time=1e-9, max_iterations=10**6)
    with pytest.raises(PlanningError, match="time budget max_time=1e-09 s"):
        plan(task.checker, task.start, task.goal, np.random.default_rng(0), cfg)


def test_wrong_types_are_config_errors(tasks):
    task = tasks["bookshelf-2"]
    with pytest.raises(ConfigError, match="rng"):
        plan(task.checker, task.start, task.goal, 0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="RRTConfig"):
        plan(task.checker, task.start, task.goal, np.random.default_rng(0), {"step_size": 1})


# ---------------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    "kwargs",
    [
        {"algorithm": "prm"},
        {"root": "middle"},
        {"step_size": 0.0},
        {"step_size": -1.0},
        {"step_size": float("nan")},
        {"step_size": float("inf")},
        {"goal_bias": 1.0},
        {"goal_bias": -0.1},
        {"resolution": 0.0},
        {"lazy_resolution": -0.04},
        {"max_iterations": 0},
        {"max_iterations": 1.5},
        {"max_iterations": True},
        {"max_time": 0.0},
        {"max_time": -1.0},
        {"try_direct": "yes"},
    ],
)
def test_bad_config_is_rejected(kwargs):
    with pytest.raises(ConfigError) as info:
        RRTConfig(**kwargs)
    assert info.value.input == next(iter(kwargs))


def test_config_from_dict():
    cfg = RRTConfig.from_dict({"step_size": 0.5, "algorithm": "rrt"})
    assert cfg == RRTConfig(step_size=0.5, algorithm="rrt")
    with pytest.raises(ConfigError, match="unknown rrt keys"):
        RRTConfig.from_dict({"step": 0.5})
    with pytest.raises(ConfigError, match="max_iterations"):
        RRTConfig.from_dict({"max_iterations": 0})


# ---------------------------------------------------------------------------------- internals
def test_segment_points_match_interpolate_segment_bit_for_bit(tasks):
    checker = tasks["bookshelf-2"].checker
    rng = np.random.default_rng(0)
    for res in (0.01, 0.037):
        seg = SegmentChecker(checker, res)
        for _ in range(50):
            a, b = rng.uniform(-3, 3, (2, 6)) * rng.uniform(0, 1)
            assert seg.points(a, b).tobytes() == interpolate_segment(a, b, res).tobytes()


def test_segment_checker_agrees_with_segment_free(tasks):
    task = tasks["bookshelf-4"]
    checker = task.checker
    seg = SegmentChecker(checker, checker.resolution)
    rng = np.random.default_rng(1)
    agree = 0
    for _ in range(40):
        a = task.start + rng.normal(0, 0.5, 6)
        b = task.goal + rng.normal(0, 0.5, 6)
        expected = checker.segment_free(a, b)
        assert seg.free(a, b) == expected
        agree += expected
    assert seg.free(task.start, task.goal) == checker.segment_free(task.start, task.goal)


@pytest.mark.parametrize("n", [2, 3, 4, 5, 17, 64, 101])
def test_check_order_is_a_permutation(n):
    for skip_first in (False, True):
        for skip_last in (False, True):
            order = _check_order(n, skip_first, skip_last)
            expected = set(range(n)) - ({0} if skip_first else set())
            expected -= {n - 1} if skip_last else set()
            assert sorted(order.tolist()) == sorted(expected)
            if not skip_last:
                assert order[0] == n - 1  # the far end first


def test_tree_prune_removes_the_subtree():
    tree = _Tree(np.zeros(2), capacity=2)  # small capacity: growth is exercised too
    a = tree.add(np.array([1.0, 0.0]), 0, True)
    b = tree.add(np.array([2.0, 0.0]), a, True)
    c = tree.add(np.array([0.0, 1.0]), 0, True)
    d = tree.add(np.array([3.0, 0.0]), b, True)
    tree.prune(a)
    assert np.isinf(tree.q[[a, b, d]]).all()
    assert np.isfinite(tree.q[[0, c]]).all()
    assert tree.nearest(np.array([3.0, 0.0])) in (0, c)
    assert tree.branch(c) == [c, 0]


# ---------------------------------------------------------------------------------- OMPL baseline
def test_ompl_baseline_uses_our_checker(tasks):
    pytest.importorskip("ompl")
    import importlib.util
    from pathlib import Path as FilePath

    file = FilePath(__file__).resolve().parents[1] / "benchmarks" / "ompl_compare.py"
    spec = importlib.util.spec_from_file_location("ompl_compare", file)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    task = tasks["bookshelf-2"]
    path = module.plan_ompl(task.checker, task.start, task.goal, 5.0)
    assert path is not None
    assert np.allclose(path.start, task.start, atol=1e-12)
    assert np.allclose(path.end, task.goal, atol=1e-12)
    assert task.checker.path_free(path)
