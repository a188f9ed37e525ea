"""Tests of reftraj.timing.ruckig: Ruckig time-parameterization of a Path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reftraj.collision import CollisionChecker
from reftraj.errors import ConfigError, PlanningError, ReftrajError
from reftraj.limits import Limits
from reftraj.planning.path import Path
from reftraj.scene import Scene
from reftraj.tasks import make_task
from reftraj.timing import TimingConfig, TimingResult, time_parameterize
from reftraj.timing.ruckig import _blend_velocities, _Segment, _verify

DT = 0.0035
#: Hand-made path of the BookShelf task 2 [deg]: start, a turned and lifted pose, a pose in
#: front of the middle-left cube, goal (collision-free, checked in the fixture).
BS2_VIA_DEG = ((-30.0, 0.0, 125.0, -60.0, 50.0, 170.0), (-52.0, 10.0, 125.0, -134.0, 60.0, 152.0))


@pytest.fixture(scope="module")
def task():
    return make_task("bookshelf-2")


@pytest.fixture(scope="module")
def robot(task):
    return task.robot


@pytest.fixture(scope="module")
def bs2_path(task) -> Path:
    via = np.radians(np.array(BS2_VIA_DEG))
    path = Path(np.vstack([task.start, via, task.goal]))
    assert task.checker.path_free(path)
    return path


def random_path(rng: np.random.Generator, limits: Limits, n: int) -> Path:
    """Random waypoints inside the position limits (J6 and J1 kept within +-pi for variety)."""
    lo = np.maximum(limits.lower, -np.pi)
    hi = np.minimum(limits.upper, np.pi)
    return Path(rng.uniform(lo, hi, size=(n, limits.n)))


def check_trajectory(result: TimingResult, path: Path, limits: Limits, dt: float = DT) -> None:
    """Properties every produced trajectory must have."""
    traj = result.trajectory
    assert traj.limit_violations(limits) == []
    assert traj.dt == dt
    np.testing.assert_array_equal(traj.q[0], path.start)
    np.testing.assert_array_equal(traj.q[-1], path.end)
    for arr in (traj.qd, traj.qdd):
        np.testing.assert_array_equal(arr[0], 0.0)
        np.testing.assert_array_equal(arr[-1], 0.0)
    total = sum(result.segment_durations)
    assert math.isclose(traj.duration, total, abs_tol=1e-9)
    for d in result.segment_durations:
        assert abs(d / dt - round(d / dt)) < 1e-9
    assert len(result.segment_modes) == len(path)
    assert result.segment_modes[0] == result.segment_modes[-1] == "stop"
    # Ruckig's velocities integrate to its positions: a cross-check of the sampling
    mid = 0.5 * (traj.qd[1:] + traj.qd[:-1]) * dt
    np.testing.assert_allclose(np.diff(traj.q, axis=0), mid, atol=2e-4)


# ---------------------------------------------------------------------- random paths
@pytest.mark.parametrize("mode", ["stop", "blend"])
def test_random_paths_within_limits(robot, mode):
    rng = np.random.default_rng(7)
    for _ in range(15):
        path = random_path(rng, robot.limits, int(rng.integers(2, 7)))
        scales = rng.uniform(0.2, 1.0, size=3)
        cfg = TimingConfig(
            mode=mode,
            velocity_scale=scales[0],
            acceleration_scale=scales[1],
            jerk_scale=scales[2],
            blend_velocity_fraction=float(rng.uniform(0.1, 1.0)),
        )
        result = time_parameterize(path, robot.limits, cfg)
        lim = robot.limits.scaled(*scales)
        check_trajectory(result, path, lim)
        assert result.mode == mode
        if mode == "stop":
            assert set(result.segment_modes) == {"stop"}
            assert result.fallbacks == 0


def test_stop_mode_stays_on_path(robot):
    rng = np.random.default_rng(3)
    for _ in range(10):
        path = random_path(rng, robot.limits, 5)
        traj = time_parameterize(path, robot.limits, TimingConfig(mode="stop")).trajectory
        assert np.max(path.distance(traj.q)) < 1e-6
        # at rest at every waypoint: each waypoint is a sample with zero velocity
        for q in path.waypoints:
            k = int(np.argmin(np.linalg.norm(traj.q - q, axis=1)))
            assert np.linalg.norm(traj.q[k] - q) < 1e-9
            assert np.abs(traj.qd[k]).max() < 1e-9


def test_collinear_waypoints_blend_stays_on_line(robot):
    """Through collinear waypoints, blend velocities are along the line and phase
    synchronization keeps the motion on it (without stopping)."""
    a, b = np.array([0, 0, 1.0, 0, 0, 0]), np.array([1.0, 0.5, 2.0, -1.0, 0.3, 2.0])
    path = Path(a + np.linspace(0.0, 1.0, 5)[:, None] * (b - a))
    result = time_parameterize(path, robot.limits)
    check_trajectory(result, path, robot.limits)
    assert result.segment_modes[1:-1] == ("blend",) * 3
    assert np.max(path.distance(result.trajectory.q)) < 1e-6
    stop = time_parameterize(path, robot.limits, TimingConfig(mode="stop"))
    assert result.trajectory.duration < stop.trajectory.duration


def test_slower_limits_give_longer_trajectories(robot):
    path = random_path(np.random.default_rng(11), robot.limits, 3)
    fast = time_parameterize(path, robot.limits, TimingConfig(mode="stop"))
    slow = time_parameterize(path, robot.limits, TimingConfig(mode="stop", velocity_scale=0.5))
    assert slow.trajectory.duration > fast.trajectory.duration
    # velocity alone bounds the duration from below
    assert fast.trajectory.duration >= path.time_bound(robot.limits.velocity) - 1e-9


def test_two_point_path_and_repeated_waypoint(robot):
    rng = np.random.default_rng(5)
    path = random_path(rng, robot.limits, 2)
    for mode in ("stop", "blend"):
        check_trajectory(
            time_parameterize(path, robot.limits, TimingConfig(mode=mode)), path, robot.limits
        )
    wp = random_path(rng, robot.limits, 3).waypoints
    dup = Path(np.vstack([wp[:2], wp[1:]]))  # waypoint 1 twice
    result = time_parameterize(dup, robot.limits)
    check_trajectory(result, dup, robot.limits)
    assert result.segment_modes[1] == result.segment_modes[2] == "stop"
    assert result.segment_durations[1] == 0.0


def test_same_input_same_output(robot):
    path = random_path(np.random.default_rng(9), robot.limits, 5)
    a = time_parameterize(path, robot.limits).trajectory
    b = time_parameterize(path, robot.limits).trajectory
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.jerk, b.jerk)


# ---------------------------------------------------------------------- the bookshelf path
def test_bookshelf_path_both_modes(task, bs2_path):
    limits, checker = task.robot.limits, task.checker
    stop = time_parameterize(bs2_path, limits, TimingConfig(mode="stop"), checker=checker)
    blend = time_parameterize(bs2_path, limits, TimingConfig(mode="blend"), checker=checker)
    for result in (stop, blend):
        check_trajectory(result, bs2_path, limits)
        assert not checker.in_collision_batch(result.trajectory.q).any()
    assert np.max(bs2_path.distance(stop.trajectory.q)) < 1e-6
    assert "blend" in blend.segment_modes
    assert blend.trajectory.duration < stop.trajectory.duration
    assert task.reached(blend.trajectory.q[-1])


# ---------------------------------------------------------------------- fallbacks
CORNER_DEG = ((0, 10, 100, 0, 40, 0), (60, 10, 100, 0, 40, 0), (60, 40, 70, 0, 40, 0))


def corner_ball(robot) -> tuple[Path, TimingResult, CollisionChecker]:
    """An L-shaped path, its blend without a checker, and a checker with a ball placed where
    the blend cuts the corner farthest from the path."""
    path = Path(np.radians(CORNER_DEG))
    free = time_parameterize(path, robot.limits)  # no checker: blends
    deviation = path.distance(free.trajectory.q)
    assert deviation.max() > 0.05
    scene = Scene()
    corner_cut = free.trajectory.q[int(np.argmax(deviation))]
    # 15 mm: with the published accelerations the blend cuts the corner by less than it did
    # with the conservative ones; a 30 mm ball would touch the straight path or its extension
    scene.add_sphere("ball", 0.015, robot.frame_position(corner_cut))
    return path, free, CollisionChecker(robot, scene)


def test_fallback_when_blend_cuts_corner_into_obstacle(robot):
    """A ball where the blended corner passes but the straight path does not: the corner
    waypoint must stop, and the result must be collision-free."""
    path, free, checker = corner_ball(robot)
    assert free.segment_modes == ("stop", "blend", "stop") and free.fallbacks == 0
    assert checker.path_free(path)
    assert checker.in_collision_batch(free.trajectory.q).any()
    result = time_parameterize(path, robot.limits, checker=checker)
    check_trajectory(result, path, robot.limits)
    assert result.fallbacks == 1
    assert result.segment_modes == ("stop", "stop", "stop")
    assert not checker.in_collision_batch(result.trajectory.q).any()
    assert np.max(path.distance(result.trajectory.q)) < 1e-6
    assert result.trajectory.duration > free.trajectory.duration


def test_fallback_keeps_other_blends(robot):
    """Only the offending waypoint stops: a straight pass-through further on keeps blending."""
    corner, _, checker = corner_ball(robot)
    end = corner.end
    step = np.array([0.0, 0.0, 0.0, 0.0, 0.3, 0.0])
    path = Path(np.vstack([corner.waypoints, end + step, end + 2 * step]))
    assert checker.path_free(path)
    result = time_parameterize(path, robot.limits, checker=checker)
    check_trajectory(result, path, robot.limits)
    assert result.segment_modes[1] == "stop" and result.segment_modes[3] == "blend"
    assert result.fallbacks >= 1
    assert not checker.in_collision_batch(result.trajectory.q).any()


def test_fallback_on_position_limit_overshoot(robot):
    """A waypoint on J3's upper limit where the path turns along the limit: blending would
    overshoot the limit (Ruckig ignores position limits), so the waypoint stops."""
    lim = robot.limits
    u = lim.upper[2]
    path = Path([[0, 0, 2.0, 0, 0, 0], [0, 0, u, 0, 0, 0], [1.0, 0, u, 0, 0, 0]])
    assert _blend_velocities(path.waypoints, lim, 0.5)[1, 2] > 0  # it would try to blend
    result = time_parameterize(path, lim)
    check_trajectory(result, path, lim)
    assert result.segment_modes[1] == "stop" and result.fallbacks == 1
    assert result.trajectory.q[:, 2].max() <= u


def test_collisions_between_samples_are_found(robot):
    """Two samples 0.4 rad apart, both free, a ball in between: the certified check of the
    motion between them finds it (reported at the start of that motion, t = 0)."""
    qa, qb = np.radians([-12.0, 10, 100, 0, 40, 0]), np.radians([12.0, 10, 100, 0, 40, 0])
    scene = Scene()
    scene.add_sphere("ball", 0.02, robot.frame_position(0.5 * (qa + qb)))
    checker = CollisionChecker(robot, scene)
    assert not checker.in_collision_batch(np.stack([qa, qb])).any()
    zeros = np.zeros((2, 6))
    seg = _Segment(np.stack([qa, qb]), zeros, zeros, DT)
    _verify(seg, robot.limits, DT, None, None)
    assert seg.failure is None
    _verify(seg, robot.limits, DT, checker, None)
    assert seg.failure == 0.0


def test_zero_blend_fraction_equals_stop(robot):
    path = random_path(np.random.default_rng(2), robot.limits, 4)
    a = time_parameterize(path, robot.limits, TimingConfig(blend_velocity_fraction=0.0))
    b = time_parameterize(path, robot.limits, TimingConfig(mode="stop"))
    np.testing.assert_array_equal(a.trajectory.q, b.trajectory.q)
    assert a.fallbacks == 0


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kwargs",
    [
        {"mode": "fast"},
        {"dt": 0.0},
        {"dt": -0.001},
        {"dt": float("nan")},
        {"velocity_scale": 0.0},
        {"velocity_scale": 1.5},
        {"acceleration_scale": -0.1},
        {"jerk_scale": float("inf")},
        {"blend_velocity_fraction": 1.2},
        {"check_resolution": 0.0},
    ],
)
def test_bad_config(kwargs):
    with pytest.raises(ConfigError) as info:
        TimingConfig(**kwargs)
    assert info.value.input == next(iter(kwargs))
    assert next(iter(kwargs)) in str(info.value)


def test_bad_path(robot):
    with pytest.raises(ConfigError, match="joints"):
        time_parameterize(Path(np.zeros((2, 3))), robot.limits)
    wp = np.zeros((3, 6))
    wp[:, 2] = 1.0
    wp[1, 2] = robot.limits.upper[2] + 0.1
    with pytest.raises(ConfigError, match="waypoint 1"):
        time_parameterize(Path(wp), robot.limits)


def test_ruckig_failure_names_result_code():
    limits = Limits(("a", "b"), [-10, -10], [10, 10], [1e10, 1e10], [1e-10, 1e-10], [1e10, 1e10])
    with pytest.raises(PlanningError, match="segment 0") as info:
        time_parameterize(Path([[0.0, 0.0], [1.0, 1.0]]), limits, TimingConfig(mode="stop"))
    assert isinstance(info.value, ReftrajError)
    assert "-101" in str(info.value) or "Error" in str(info.value)
