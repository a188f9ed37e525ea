"""Tests for reftraj.metrics on analytic trajectories (tolerances stated per test)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from reftraj.errors import ConfigError
from reftraj.metrics import Metrics, metrics
from reftraj.planning.path import Path
from reftraj.rollout import Rollout, rollout
from reftraj.sim import DEFAULT_DT
from reftraj.tasks import make_task
from reftraj.tasks.task import Task
from reftraj.timing.trajectory import Trajectory

DT = DEFAULT_DT
EMPTY = np.zeros(0, dtype=np.intp)


@pytest.fixture(scope="module")
def task() -> Task:
    return make_task("bookshelf-1")


def as_rollout(
    traj: Trajectory,
    reached_step: int | None = None,
    collisions: tuple[int, ...] = (),
    limit_hits: tuple[int, ...] = (),
) -> Rollout:
    return Rollout(
        trajectory=traj,
        reached_step=reached_step,
        collisions=np.asarray(collisions, dtype=np.intp),
        limit_hits=np.asarray(limit_hits, dtype=np.intp),
        commands=traj.qd[1:].copy(),
        clipped=np.zeros(traj.nq, dtype=np.intp),
        task_name="analytic",
    )


def test_constant_acceleration(task: Task) -> None:
    """Executed velocity qd_k = a * k * dt: every acceleration sample (the first step from rest
    included) is exactly a; jerk is a / dt at sample 1 and 0 after. Tolerance 1e-9 relative."""
    a = np.array([1.0, 2.0, 3.0, 0.5, 0.25, 4.0])  # rad/s^2
    k = 200
    qd = a[None, :] * (np.arange(1, k + 1) * DT)[:, None]
    traj = Trajectory.from_velocities(task.start, qd, DT)
    m = metrics(as_rollout(traj), task, clearance_stride=None)
    np.testing.assert_allclose(m.max_acceleration_joint, a, rtol=1e-9)
    np.testing.assert_allclose(m.rms_acceleration_joint, a, rtol=1e-9)
    assert m.max_acceleration == pytest.approx(a.max(), rel=1e-9)
    assert m.rms_acceleration == pytest.approx(math.sqrt(np.mean(a**2)), rel=1e-9)
    assert m.max_acceleration_ratio == pytest.approx(
        np.max(a / task.robot.limits.acceleration), rel=1e-9
    )
    # jerk: one spike a/dt per joint out of k samples
    assert m.rms_jerk == pytest.approx(math.sqrt(np.mean(a**2) / DT**2 / k), rel=1e-6)
    assert m.max_jerk == pytest.approx(a.max() / DT, rel=1e-6)
    assert m.max_velocity_ratio == pytest.approx(
        np.max(a * k * DT / task.robot.limits.velocity), rel=1e-9
    )
    assert m.min_clearance is None and m.clearance_stride is None
    assert m.steps == k and not m.reached and m.time_to_goal is None and not m.reached_clean


def test_sinusoid_rms_acceleration_analytic_arrays(task: Task) -> None:
    """q = A sin(w t) with exact derivatives, two whole periods: rms acceleration A w^2 / sqrt 2,
    rms jerk A w^3 / sqrt 2, max acceleration A w^2. Tolerance 1e-3 (sampling of the period)."""
    amp, w = 0.1, 2.0 * math.pi * 2.0  # rad, rad/s (2 Hz)
    n_per = round(0.5 / DT)  # samples per period (0.5 s); w adjusted to an exact period
    w = 2.0 * math.pi / (n_per * DT)
    t = np.arange(2 * n_per + 1) * DT
    q = np.tile(task.start, (len(t), 1))
    qd, qdd, jerk = (np.zeros_like(q) for _ in range(3))
    q[:, 1] += amp * np.sin(w * t)
    qd[:, 1] = amp * w * np.cos(w * t)
    qdd[:, 1] = -amp * w**2 * np.sin(w * t)
    jerk[:, 1] = -amp * w**3 * np.cos(w * t)
    m = metrics(as_rollout(Trajectory(q, qd, qdd, jerk, DT)), task, clearance_stride=None)
    assert m.rms_acceleration_joint[1] == pytest.approx(amp * w**2 / math.sqrt(2), rel=1e-3)
    assert m.rms_acceleration_joint[0] == 0.0
    assert m.rms_acceleration == pytest.approx(amp * w**2 / math.sqrt(2) / math.sqrt(6), rel=1e-3)
    assert m.max_acceleration == pytest.approx(amp * w**2, rel=1e-3)
    assert m.rms_jerk == pytest.approx(amp * w**3 / math.sqrt(2) / math.sqrt(6), rel=1e-3)


def test_sinusoid_from_positions(task: Task) -> None:
    """q = A (1 - cos(w t)) (a sinusoid that starts at rest) differenced by Trajectory:
    rms acceleration A w^2 / sqrt 2 over two whole periods, within 1% (dt discretization and the
    half-size first sample)."""
    amp = 0.1
    n_per = round(0.5 / DT)
    w = 2.0 * math.pi / (n_per * DT)
    t = np.arange(2 * n_per + 1) * DT
    q = np.tile(task.start, (len(t), 1))
    q[:, 4] += amp * (1.0 - np.cos(w * t))
    m = metrics(as_rollout(Trajectory.from_positions(q, DT)), task, clearance_stride=None)
    assert m.rms_acceleration_joint[4] == pytest.approx(amp * w**2 / math.sqrt(2), rel=1e-2)
    assert m.max_acceleration_joint[4] == pytest.approx(amp * w**2, rel=1e-2)
    # path length: joint 4 travels 2 A per half period, 4 half periods; within 1e-3
    assert m.path_length == pytest.approx(8 * amp, rel=1e-3)


def test_path_length_of_polyline(task: Task) -> None:
    """Samples on the polyline (0,0) -> (0.3,0) -> (0.3,0.4) in joints 0, 2: length 0.7 rad
    (exact up to rounding, 1e-12); the executed-path time bound matches Path.time_bound."""
    pts = (
        [(0.0, 0.0)]
        + [(0.03 * i, 0.0) for i in range(1, 11)]
        + [(0.3, 0.04 * i) for i in range(1, 11)]
    )
    q = np.tile(task.start, (len(pts), 1))
    q[:, 0] += [p[0] for p in pts]
    q[:, 2] += [p[1] for p in pts]
    m = metrics(as_rollout(Trajectory.from_positions(q, DT)), task, clearance_stride=None)
    assert m.path_length == pytest.approx(0.7, abs=1e-12)
    v = task.robot.limits.velocity
    assert m.velocity_bound_path == pytest.approx(0.3 / v[0] + 0.4 / v[2], rel=1e-12)
    ref = Path([task.start, task.goal])
    m2 = metrics(as_rollout(Trajectory.from_positions(q, DT)), task, reference=ref)
    assert m2.velocity_bound_path == pytest.approx(np.max(np.abs(task.goal - task.start) / v))
    assert m2.velocity_bound_line == pytest.approx(task.time_bound())


class ConstantVelocity:
    """Test controller: a constant joint-velocity command."""

    def __init__(self, u: np.ndarray) -> None:
        self.u = np.asarray(u, dtype=float)

    def reset(self, task: Task) -> None:
        pass

    def act(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.u


def test_time_to_goal_constant_velocity_line(task: Task) -> None:
    """On bookshelf-1 (free straight line) at constant speed s toward the goal, the goal radius
    r is first reached at step ceil((D - r) / (s dt)); time = that * dt (exact)."""
    d_vec = task.goal - task.start
    dist = float(np.linalg.norm(d_vec))
    frac = 0.37  # of the velocity-limited speed along the line
    u = frac * d_vec / np.max(np.abs(d_vec) / task.robot.limits.velocity)
    s = float(np.linalg.norm(u))
    x = (dist - task.goal_radius) / (s * DT)
    assert 0.05 < x - math.floor(x) < 0.95  # not at a rounding boundary
    k_expected = math.ceil(x)
    ro = rollout(ConstantVelocity(u), task, max_steps=2000, plant="velocity")
    m = metrics(ro, task)
    assert ro.reached_step == k_expected
    assert m.time_to_goal == pytest.approx(k_expected * DT, rel=1e-12)
    assert m.reached_clean and m.n_collisions == 0
    # constant velocity: the only acceleration is the first step from rest, |u| / dt
    np.testing.assert_allclose(m.max_acceleration_joint, np.abs(u) / DT, rtol=1e-9)
    np.testing.assert_allclose(
        m.rms_acceleration_joint, np.abs(u) / DT / math.sqrt(k_expected), rtol=1e-9
    )
    assert m.path_length == pytest.approx(s * k_expected * DT, rel=1e-9)
    # the executed path cannot be traversed faster than its velocity bound
    assert m.velocity_bound_path <= m.time_to_goal + 1e-12
    assert m.max_velocity_ratio == pytest.approx(frac, rel=1e-9)
    # no controller is faster than the reach bound; at 37% of the speed it is far from it
    assert m.reach_bound <= m.reach_bound_acc
    assert m.reach_bound < 0.5 * m.time_to_goal


def test_reach_time_bound_by_hand() -> None:
    from reftraj.tasks import reach_time_bound

    # one joint, 1 rad at 1 rad/s, dt 0.1: 10 steps
    assert reach_time_bound([0.0], [1.0], 0.0, [1.0], 0.1) == pytest.approx(1.0)
    # acceleration 5 rad/s^2: speeds 0.5, 1, 1, ...: 0.05 + 0.1 (k - 1) >= 1 at k = 11
    assert reach_time_bound([0.0], [1.0], 0.0, [1.0], 0.1, [5.0]) == pytest.approx(1.1)
    # radius 0.5 around (1, 1): sqrt(2) (1 - 0.1 k) <= 0.5 from k = 6.46 on, so 7 steps
    assert reach_time_bound([0, 0], [1, 1], 0.5, [1, 1], 0.1) == pytest.approx(0.7)
    # the slow joint decides: (1, 0.2) at speeds (1, 0.1): 20 steps for the second joint
    assert reach_time_bound([0, 0], [1, 0.2], 0.0, [1, 0.1], 0.1) == pytest.approx(2.0)
    assert reach_time_bound([0, 0], [0.1, 0.0], 0.2, [1, 1], 0.1) == 0.0  # already there
    with pytest.raises(ConfigError, match="radius"):
        reach_time_bound([0.0], [1.0], -0.1, [1.0], 0.1)


def test_full_speed_straight_meets_the_reach_bound(task: Task) -> None:
    """Every joint at full speed toward the goal (obstacles allowing) is the fastest motion
    there is: its time to goal equals the velocity-only reach bound."""
    u = np.sign(task.goal - task.start) * task.robot.limits.velocity

    class Toward(ConstantVelocity):
        def act(self, q, qd):  # each joint at full speed until its goal coordinate
            return np.clip((task.goal - q) / DT, -np.abs(u), np.abs(u))

    m = metrics(rollout(Toward(u), task, max_steps=500, plant="velocity"), task)
    assert m.reached
    assert m.time_to_goal == pytest.approx(m.reach_bound, abs=1e-12)


def test_window_stops_at_reached_step(task: Task) -> None:
    """Samples after reached_step do not enter the motion statistics (they do for collisions)."""
    k = 100
    qd = np.zeros((k, 6))
    qd[:50, 0] = 1.0
    qd[50:, 0] = 3.0  # a jump at sample 51, after "reaching" at 40
    traj = Trajectory.from_velocities(task.start, qd, DT)
    m = metrics(as_rollout(traj, reached_step=40, collisions=(70,)), task, clearance_stride=None)
    assert m.max_acceleration == pytest.approx(1.0 / DT, rel=1e-9)
    assert m.path_length == pytest.approx(40 * DT, rel=1e-9)
    assert m.reached and m.time_to_goal == pytest.approx(40 * DT)
    assert m.n_collisions == 1 and m.first_collision == 70 and not m.reached_clean


def test_clearance_every_sample_and_stride(task: Task) -> None:
    """min_clearance is the minimum of checker.clearance over positions 0..E; a stride checks a
    subset (always including the last) and can only be >= the full minimum."""
    q = np.linspace(task.start, task.goal, 30)
    traj = Trajectory.from_positions(q, DT)
    m = metrics(as_rollout(traj), task)
    brute = min(task.checker.clearance(x) for x in q)
    assert m.min_clearance == pytest.approx(brute, abs=1e-12)
    m7 = metrics(as_rollout(traj), task, clearance_stride=7)
    sub = min(task.checker.clearance(q[i]) for i in [0, 7, 14, 21, 28, 29])
    assert m7.min_clearance == pytest.approx(sub, abs=1e-12)
    assert m7.min_clearance >= m.min_clearance - 1e-12
    assert m7.clearance_stride == 7


def test_start_in_goal_gives_empty_window(task: Task) -> None:
    traj = Trajectory.from_positions(task.start[None, :], DT)
    m = metrics(as_rollout(traj, reached_step=0), task)
    assert m.time_to_goal == 0.0 and m.reached_clean
    assert m.max_acceleration == 0.0 and m.rms_acceleration == 0.0 and m.path_length == 0.0


def test_to_dict_is_json_ready(task: Task) -> None:
    traj = Trajectory.from_positions(np.linspace(task.start, task.goal, 5), DT)
    m = metrics(as_rollout(traj, reached_step=4), task)
    d = m.to_dict()
    json.dumps(d)
    assert isinstance(m, Metrics)
    assert d["max_acceleration_joint"] == list(m.max_acceleration_joint)
    assert set(d) >= {"time_to_goal", "success", "min_clearance", "velocity_bound_path"}
    with pytest.raises(AttributeError):
        m.success = False  # type: ignore[misc]


def test_bad_input(task: Task) -> None:
    traj = Trajectory.from_positions(np.linspace(task.start, task.goal, 5), DT)
    with pytest.raises(ConfigError, match="reached_step"):
        metrics(as_rollout(traj, reached_step=9), task)
    with pytest.raises(ConfigError, match="clearance_stride"):
        metrics(as_rollout(traj), task, clearance_stride=0)
    with pytest.raises(ConfigError, match="reference"):
        metrics(as_rollout(traj), task, reference=Path(np.zeros((2, 3))))
    short = Trajectory.from_positions(np.zeros((3, 4)), DT)
    with pytest.raises(ConfigError, match="rollout has 4 joints"):
        metrics(as_rollout(short), task)
