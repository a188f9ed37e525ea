"""Tests for reftraj.rollout: records consistent with the simulator, stopping rules, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from reftraj.errors import CommandError, ConfigError
from reftraj.rollout import Rollout, rollout
from reftraj.sim import DEFAULT_DT, KinematicSim
from reftraj.tasks import make_task
from reftraj.tasks.task import Task

TOL = 1e-9  # [rad], [rad/s] on recomputed records
#: the tests that pin the paper's plant (commands applied exactly) name it
VEL = "velocity"


@pytest.fixture(scope="module")
def task() -> Task:
    return make_task("bookshelf-1")


@pytest.fixture(scope="module")
def blocked_task() -> Task:
    """bookshelf-2: the straight start-goal line collides."""
    return make_task("bookshelf-2")


class RandomCommands:
    """Random commands up to 2x the velocity limits (many get clipped)."""

    def __init__(self, seed: int, scale: float = 2.0) -> None:
        self.seed, self.scale = seed, scale

    def reset(self, task: Task) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.v = task.robot.limits.velocity

    def act(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.scale * self.v * self.rng.uniform(-1.0, 1.0, self.v.shape)


class Constant:
    def __init__(self, u: np.ndarray, dt: float | None = None) -> None:
        self.u = np.asarray(u, dtype=float)
        if dt is not None:
            self.dt = dt

    def reset(self, task: Task) -> None:
        pass

    def act(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.u


class TowardGoal:
    """Straight line to the goal at a fraction of the velocity limits."""

    def __init__(self, frac: float = 0.5) -> None:
        self.frac = frac

    def reset(self, task: Task) -> None:
        d = task.goal - task.start
        self.u = self.frac * d / np.max(np.abs(d) / task.robot.limits.velocity)

    def act(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.u


def check_consistent(ro: Rollout, task: Task) -> None:
    """Every sample within position and velocity limits; qd, qdd, jerk are the differences."""
    tr, lim = ro.trajectory, task.robot.limits
    assert np.all(tr.q >= lim.lower - TOL) and np.all(tr.q <= lim.upper + TOL)
    assert np.all(np.abs(tr.qd) <= lim.velocity * (1 + 1e-12))
    np.testing.assert_allclose(tr.q[0], task.start, atol=0)
    np.testing.assert_allclose(tr.qd[0], 0.0, atol=0)
    np.testing.assert_allclose(tr.qd[1:], np.diff(tr.q, axis=0) / tr.dt, atol=1e-9)
    np.testing.assert_allclose(tr.qdd[1:], np.diff(tr.qd, axis=0) / tr.dt, atol=1e-6)
    np.testing.assert_allclose(tr.jerk[1:], np.diff(tr.qdd, axis=0) / tr.dt, atol=1e-3)
    assert ro.commands.shape == (ro.steps, task.robot.nq)


def check_collision_flags(ro: Rollout, task: Task) -> None:
    """Sample k is flagged exactly when the straight motion q[k-1] -> q[k] is not certified
    free (continuous checking): every sample in collision is flagged, and so is every step
    that passes through an obstacle between two free samples."""
    q, chk = ro.trajectory.q, task.checker
    expected = [k for k in range(1, len(q)) if not chk.motion_free(q[k - 1], q[k])]
    np.testing.assert_array_equal(ro.collisions, expected)
    hits = np.flatnonzero(chk.in_collision_batch(q))
    assert set(hits.tolist()) <= set(ro.collisions.tolist())


def test_records_consistent_with_sim_and_clipping(task: Task) -> None:
    ro = rollout(RandomCommands(0), task, max_steps=150, stop_on_goal=False, plant=VEL)
    assert ro.steps == 150
    check_consistent(ro, task)
    v = task.robot.limits.velocity
    # commands recorded as given; the sim clipped exactly those beyond the limit
    expected = RandomCommands(0)
    expected.reset(task)
    cmds = np.array([expected.act(None, None) for _ in range(150)])  # type: ignore[arg-type]
    np.testing.assert_array_equal(ro.commands, cmds)
    np.testing.assert_array_equal(ro.clipped, np.sum(np.abs(cmds) > v, axis=0))
    # executed velocity = clipped command where no position limit was hit
    free = np.setdiff1d(np.arange(1, 151), ro.limit_hits)
    np.testing.assert_allclose(ro.trajectory.qd[free], np.clip(cmds[free - 1], -v, v), atol=TOL)
    check_collision_flags(ro, task)


def test_position_limit_hits_recorded(task: Task) -> None:
    """J3 driven up at full speed clamps at its upper limit after ~38 steps."""
    u = np.zeros(6)
    u[2] = task.robot.limits.velocity[2]
    ro = rollout(
        Constant(u), task, max_steps=80, stop_on_goal=False, on_collision="pass", plant=VEL
    )
    check_consistent(ro, task)
    upper = task.robot.limits.upper[2]
    k_hit = int(np.ceil((upper - task.start[2]) / (u[2] * DEFAULT_DT)))
    assert ro.limit_hits[0] == k_hit
    np.testing.assert_array_equal(ro.limit_hits, np.arange(k_hit, 81))
    assert ro.trajectory.q[-1, 2] == upper
    np.testing.assert_allclose(ro.trajectory.qd[k_hit + 1 :], 0.0, atol=TOL)


def test_goal_reached_and_stop_rules(task: Task) -> None:
    ro = rollout(TowardGoal(0.5), task, plant=VEL)
    assert ro.reached and ro.steps == ro.reached_step
    assert np.linalg.norm(ro.trajectory.q[-1] - task.goal) <= task.goal_radius
    assert np.linalg.norm(ro.trajectory.q[-2] - task.goal) > task.goal_radius
    assert ro.time_to_goal == pytest.approx(ro.reached_step * DEFAULT_DT)
    check_consistent(ro, task)
    longer = rollout(TowardGoal(0.5), task, max_steps=ro.steps + 20, stop_on_goal=False, plant=VEL)
    assert longer.steps == ro.steps + 20 and longer.reached_step == ro.reached_step
    np.testing.assert_array_equal(longer.trajectory.q[: ro.steps + 1], ro.trajectory.q)
    short = rollout(TowardGoal(0.5), task, max_steps=5, plant=VEL)
    assert short.steps == 5 and not short.reached and short.time_to_goal is None


def test_collisions_pass_block_and_stop(blocked_task: Task) -> None:
    task = blocked_task
    ro = rollout(TowardGoal(0.5), task, max_steps=400, stop_on_goal=False, plant=VEL)
    assert ro.collisions.size > 0
    check_collision_flags(ro, task)
    first = int(ro.collisions[0])
    cut = rollout(TowardGoal(0.5), task, max_steps=400, stop_on_collision=True, plant=VEL)
    assert cut.steps == first and cut.collisions.tolist() == [first]
    blocked = rollout(TowardGoal(0.5), task, max_steps=first + 5, on_collision="block", plant=VEL)
    # the blocked motion stays at the last free sample, at rest
    stay = blocked.trajectory.q[first:]
    np.testing.assert_array_equal(
        stay, np.broadcast_to(blocked.trajectory.q[first - 1], stay.shape)
    )
    np.testing.assert_array_equal(blocked.trajectory.qd[first:], 0.0)
    assert blocked.collisions.tolist() == list(range(first, first + 6))


def test_start_within_goal_radius(task: Task) -> None:
    near = task.with_goal(task.start + 0.05, name="near")
    ro = rollout(TowardGoal(0.5), near, plant=VEL)
    assert ro.reached_step == 0 and ro.steps == 0 and len(ro.trajectory) == 1
    assert ro.commands.shape == (0, 6)


def test_reuses_given_sim_and_is_repeatable(task: Task) -> None:
    sim = KinematicSim(task.robot, task.checker)
    a = rollout(RandomCommands(3), task, sim=sim, max_steps=60)
    b = rollout(RandomCommands(3), task, sim=sim, max_steps=60)
    np.testing.assert_array_equal(a.trajectory.q, b.trajectory.q)
    assert sim.steps == 60


def test_bad_input(task: Task) -> None:
    for bad in (0, -3, 1.5, True):
        with pytest.raises(ConfigError, match="max_steps"):
            rollout(TowardGoal(), task, max_steps=bad)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="controller must implement"):
        rollout(object(), task)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="on_collision"):
        rollout(TowardGoal(), task, on_collision="bounce")
    sim = KinematicSim(task.robot, task.checker, on_collision="block")
    with pytest.raises(ConfigError, match="on_collision"):
        rollout(TowardGoal(), task, sim=sim, on_collision="pass")
    with pytest.raises(ConfigError, match="no collision checker"):
        rollout(TowardGoal(), task, sim=KinematicSim(task.robot, None))
    with pytest.raises(ConfigError, match="dt"):
        rollout(Constant(np.zeros(6), dt=0.001), task)
    with pytest.raises(CommandError, match="shape"):
        rollout(Constant(np.zeros(5)), task)
    with pytest.raises(CommandError, match="finite"):
        rollout(Constant(np.full(6, np.nan)), task)


def test_default_plant_is_acceleration_and_keeps_the_limits(task: Task) -> None:
    ro = rollout(RandomCommands(0), task, max_steps=150, stop_on_goal=False)
    assert ro.plant == "acceleration"
    acc = np.abs(np.diff(ro.trajectory.qd, axis=0)) / DEFAULT_DT
    assert np.all(acc <= task.robot.limits.acceleration * (1 + 1e-9))


def test_plant_from_the_controller_and_mismatch(task: Task) -> None:
    ctrl = TowardGoal(0.5)
    ctrl.plant = "velocity"  # type: ignore[attr-defined]
    assert rollout(ctrl, task, max_steps=3).plant == "velocity"
    assert rollout(ctrl, task, max_steps=3, plant="acceleration").plant == "acceleration"
    sim = KinematicSim(task.robot, task.checker, plant="velocity")
    with pytest.raises(ConfigError, match="plant"):
        rollout(TowardGoal(), task, sim=sim, plant="acceleration")


def test_stop_at_rest_records_the_arrival(task: Task) -> None:
    """A trajectory player that ends exactly at the goal: the rollout stops after one held step
    and rest_step is the arrival sample (the verifier's time to rest)."""
    from reftraj.control.player import TrajectoryPlayer
    from reftraj.planning.path import Path
    from reftraj.timing.ruckig import time_parameterize

    traj = time_parameterize(Path([task.start, task.goal]), task.robot.limits).trajectory
    ro = rollout(
        TrajectoryPlayer(traj), task, max_steps=2000, stop_on_goal=False, stop_at_rest=True
    )
    n = len(traj) - 1
    assert ro.rest_step == n and ro.steps == n + 1
    assert ro.time_to_rest == pytest.approx(traj.duration)
    assert ro.reached_step is not None and ro.reached_step < n
    # without stopping: still at rest at the end, same arrival
    more = rollout(TrajectoryPlayer(traj), task, max_steps=n + 10, stop_on_goal=False)
    assert more.rest_step == n and more.steps == n + 10
    # cut before the arrival: never at rest
    cut = rollout(TrajectoryPlayer(traj), task, max_steps=n - 5, stop_on_goal=False)
    assert cut.rest_step is None and cut.time_to_rest is None
