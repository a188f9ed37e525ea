"""Tests for reftraj.control: the Controller protocol, the PID tracker and its tuning, the
trajectory player; end to end on all seven tasks when the planner and Ruckig timing exist."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reftraj.bench.pid_tuning import PIDTuneConfig, TuneResult, tune_pid
from reftraj.control import Controller, PIDConfig, PIDTracker, TrajectoryPlayer
from reftraj.control.pid import reference_samples
from reftraj.errors import ConfigError, PlanningError, ReftrajError
from reftraj.metrics import metrics
from reftraj.planning.path import Path
from reftraj.rollout import rollout
from reftraj.sim import DEFAULT_DT
from reftraj.tasks import available_tasks, make_task
from reftraj.tasks.task import Task
from reftraj.timing.trajectory import Trajectory

DT = DEFAULT_DT
#: The PID and player math below is written for the paper's plant (commands applied exactly);
#: the acceleration plant's behaviour is tested at the end and in test_plants / test_finisher.
VEL = "velocity"


@pytest.fixture(scope="module")
def task() -> Task:
    """bookshelf-1: its straight start-goal line is collision-free."""
    return make_task("bookshelf-1")


@pytest.fixture(scope="module")
def line(task: Task) -> Path:
    path = Path([task.start, task.goal])
    assert task.checker.path_free(path)
    return path


@pytest.fixture(scope="module")
def bent(task: Task) -> Path:
    """A three-segment free path through two poses off the straight line (checked free)."""
    s, g = task.start, task.goal
    mid1 = 0.7 * s + 0.3 * g + np.radians([-10.0, 0.0, 0.0, 0.0, 0.0, 20.0])
    mid2 = 0.4 * s + 0.6 * g + np.radians([5.0, 0.0, 0.0, 0.0, 0.0, -20.0])
    path = Path([s, mid1, mid2, g])
    assert task.checker.path_free(path)
    return path


# ------------------------------------------------------------------------------- protocol


def test_controllers_satisfy_protocol(line: Path) -> None:
    traj = Trajectory.from_positions(line.resample(0.01).waypoints, DT)
    assert isinstance(PIDTracker(line), Controller)
    assert isinstance(TrajectoryPlayer(traj), Controller)
    assert not isinstance(object(), Controller)


# ------------------------------------------------------------------------------- PID config


@pytest.mark.parametrize("speed", [0.0, -0.5, 1.01, math.nan, math.inf])
def test_pid_config_rejects_speed(speed: float) -> None:
    with pytest.raises(ConfigError, match=r"speed.*\(0, 1\]"):
        PIDConfig(speed=speed)


@pytest.mark.parametrize("name", ["kp", "ki", "kd"])
def test_pid_config_rejects_negative_gains(name: str) -> None:
    with pytest.raises(ConfigError, match=name):
        PIDConfig(**{name: -1.0})
    with pytest.raises(ConfigError, match=name):
        PIDConfig(**{name: (1.0, 2.0, -0.1, 1.0, 1.0, 1.0)})
    with pytest.raises(ConfigError, match=name):
        PIDConfig(**{name: "fast"})
    with pytest.raises(ConfigError, match=name):
        PIDConfig(**{name: math.nan})


def test_pid_config_other_fields() -> None:
    with pytest.raises(ConfigError, match="integral_limit"):
        PIDConfig(integral_limit=0.0)
    with pytest.raises(ConfigError, match="dt"):
        PIDConfig(dt=-1.0)
    with pytest.raises(ConfigError, match="feedforward"):
        PIDConfig(feedforward="yes")  # type: ignore[arg-type]
    c = PIDConfig(kp=[1, 2, 3, 4, 5, 6], ki=2)
    assert c.kp == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0) and c.ki == 2.0
    assert c.to_dict()["kp"] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    _, ki, _ = c.gains(6)
    np.testing.assert_array_equal(ki, np.full(6, 2.0))
    with pytest.raises(ConfigError, match="kp has 6 per-joint values, expected 3"):
        c.gains(3)


def test_pid_errors_are_reftraj_errors(task: Task) -> None:
    wrong = Path(np.zeros((2, 4)))
    with pytest.raises(ConfigError, match=r"path has 4 joints.*has 6"):
        PIDTracker(wrong).reset(task)
    with pytest.raises(ConfigError, match="path has 4 joints"):
        rollout(PIDTracker(wrong), task)
    with pytest.raises(ConfigError, match="kp has 3 per-joint values"):
        PIDTracker(Path(np.zeros((2, 6))), PIDConfig(kp=(1.0, 2.0, 3.0)))
    with pytest.raises(ConfigError, match="reset"):
        PIDTracker(Path(np.zeros((2, 6)))).act(np.zeros(6), np.zeros(6))
    with pytest.raises(ReftrajError, match="Path"):
        PIDTracker(np.zeros((2, 6)))  # type: ignore[arg-type]


# ------------------------------------------------------------------------------- reference


def test_reference_timing_by_hand(task: Task) -> None:
    """Two segments; the first moves joint 0 by 0.7 rad, the second joint 3 by 0.9 rad: at
    speed 0.5 they take 0.7 / (0.5 v0) and 0.9 / (0.5 v3) seconds (1e-12)."""
    v = task.robot.limits.velocity
    a = task.start
    b = a + np.array([0.7, 0, 0, 0, 0, 0])
    c = b + np.array([0, 0, 0, 0.9, 0, 0])
    t1, t2 = 0.7 / (0.5 * v[0]), 0.9 / (0.5 * v[3])
    ref = reference_samples(Path([a, b, c]), v, 0.5, DT)
    assert len(ref) == math.floor((t1 + t2) / DT) + 2
    for k in (0, 7, 30, len(ref) - 3):
        t = k * DT
        want = a + (t / t1) * (b - a) if t <= t1 else b + ((t - t1) / t2) * (c - b)
        np.testing.assert_allclose(ref[k], want, atol=1e-12)
    np.testing.assert_array_equal(ref[-1], c)
    # never faster than speed * v on any joint
    assert np.all(np.abs(np.diff(ref, axis=0)) <= 0.5 * v * DT * (1 + 1e-9))


# ------------------------------------------------------------------------------- PID tracking


def test_pid_feedforward_deadbeat_tracks_reference_exactly(task: Task, bent: Path) -> None:
    """With feed-forward the command is ff_k + kp e_k; e_0 = 0 keeps e = 0, so the positions
    equal the reference samples (1e-9 rad) whatever kp."""
    for kp in (5.0, 1.0 / DT):
        pid = PIDTracker(bent, PIDConfig(kp=kp, speed=0.7, feedforward=True))
        ro = rollout(pid, task, max_steps=2000, stop_on_goal=False, plant=VEL)
        ref = pid.reference
        n = min(len(ref), len(ro.trajectory))
        np.testing.assert_allclose(ro.trajectory.q[:n], ref[:n], atol=1e-9)


def test_pid_without_feedforward_lags_by_v_over_kp(task: Task, line: Path) -> None:
    """Pure P on the velocity-integrator plant: steady-state error = reference velocity / kp
    (exact in discrete time); checked mid-line to 1e-6 rad."""
    kp, speed = 40.0, 0.3
    pid = PIDTracker(line, PIDConfig(kp=kp, speed=speed, feedforward=False))
    ro = rollout(pid, task, max_steps=2000, stop_on_goal=False, plant=VEL)
    ref = pid.reference
    v_ref = (ref[1] - ref[0]) / DT
    k = len(ref) // 2  # ~ 200 steps after the start: transient decayed by (1 - kp dt)^k
    assert (1 - kp * DT) ** k < 1e-8
    np.testing.assert_allclose(ref[k] - ro.trajectory.q[k], v_ref / kp, atol=1e-6)


def test_pid_terms_by_hand(task: Task, line: Path) -> None:
    """Two commands against the formula u = ff + kp e + ki I + kd (e - e_prev) / dt (1e-12)."""
    kp, ki, kd = 3.0, 20.0, 0.2
    pid = PIDTracker(line, PIDConfig(kp=kp, ki=ki, kd=kd, speed=0.2, integral_limit=10.0))
    pid.reset(task)
    ref = pid.reference
    q0 = task.start + 0.01
    q1 = task.start + 0.013
    u0 = pid.act(q0, np.zeros(6)).copy()
    e0 = ref[0] - q0
    ff0 = (ref[1] - ref[0]) / DT
    np.testing.assert_allclose(u0, ff0 + kp * e0 + ki * e0 * DT, atol=1e-12)
    u1 = pid.act(q1, np.zeros(6)).copy()
    e1 = ref[1] - q1
    ff1 = (ref[2] - ref[1]) / DT
    want = ff1 + kp * e1 + ki * (e0 + e1) * DT + kd * (e1 - e0) / DT
    np.testing.assert_allclose(u1, want, atol=1e-12)


def test_pid_integral_clamped_and_command_clipped(task: Task, line: Path) -> None:
    lim = 0.002
    pid = PIDTracker(
        line, PIDConfig(kp=0.0, ki=1000.0, speed=0.01, integral_limit=lim, feedforward=False)
    )
    pid.reset(task)
    q = task.start - 0.05  # constant error +0.05 rad (plus the slow reference)
    for _ in range(50):
        u = pid.act(q, np.zeros(6))
    np.testing.assert_allclose(u, np.minimum(1000.0 * lim, task.robot.limits.velocity), rtol=1e-9)
    # a huge gain saturates: commands stay within the velocity limits and are counted
    big = PIDTracker(line, PIDConfig(kp=1e5, speed=1.0, feedforward=False))
    ro = rollout(big, task, max_steps=50, stop_on_goal=False, plant=VEL)
    assert np.all(np.abs(ro.commands) <= task.robot.limits.velocity)
    assert big.saturated_steps > 0 and ro.clipped.sum() == 0


def test_pid_reaches_goal_on_free_paths(task: Task, line: Path, bent: Path) -> None:
    for path in (line, bent):
        pid = PIDTracker(path)
        ro = rollout(pid, task, plant=VEL)
        m = metrics(ro, task, reference=path)
        assert m.reached_clean, m.to_dict()
        assert m.max_velocity_ratio <= 1.0 + 1e-12
        again = rollout(pid, task, plant=VEL)  # reset restarts the episode
        np.testing.assert_array_equal(again.trajectory.q, ro.trajectory.q)


# ------------------------------------------------------------------------------- tuning


def test_tune_pid_no_slower_than_default(task: Task, bent: Path) -> None:
    default = metrics(rollout(PIDTracker(bent), task, plant=VEL), task)
    assert default.reached_clean
    res = tune_pid(task, bent, plant=VEL)
    assert isinstance(res, TuneResult)
    assert res.metrics.reached_clean and res.metrics.min_clearance is not None
    assert res.time_to_goal <= default.time_to_goal
    assert res.baseline_time == pytest.approx(default.time_to_goal)
    # default speed is 0.5 of the limits, so tuning must find something clearly faster
    assert res.time_to_goal < 0.8 * default.time_to_goal
    # the winner replays to the same time; it is one of the trials; budget respected
    again = rollout(PIDTracker(bent, res.config), task, plant=VEL)
    assert again.reached_step * DT == pytest.approx(res.time_to_goal)
    assert any(c == res.config for c, _ in res.trials)
    assert len(res.trials) <= PIDTuneConfig().max_trials
    assert res.wall_time < 10.0
    # nothing faster than the velocity-only bound of the path minus the goal radius shortcut
    v = task.robot.limits.velocity
    assert res.time_to_goal >= bent.time_bound(v) * 0.5


def test_tune_pid_acceleration_cap_and_determinism(task: Task, line: Path) -> None:
    cfg = PIDTuneConfig(
        max_acceleration_ratio=3.0,
        kp_grid=(5.0, 10.0, 20.0, 40.0),
        speed_grid=(0.2, 0.4, 0.7, 1.0),
        feedforward=(False,),
        refine_iterations=5,
        random_trials=4,
    )
    a = tune_pid(task, line, cfg, rng=np.random.default_rng(7), plant=VEL)
    b = tune_pid(task, line, cfg, rng=np.random.default_rng(7), plant=VEL)
    assert a.config == b.config and a.time_to_goal == b.time_to_goal
    assert a.metrics.max_acceleration_ratio <= 3.0
    assert a.metrics.reached_clean


def test_tune_pid_bad_input_and_failure(task: Task) -> None:
    with pytest.raises(ConfigError, match="speed_grid"):
        PIDTuneConfig(speed_grid=(0.0, 0.5))
    with pytest.raises(ConfigError, match="kp_grid"):
        PIDTuneConfig(kp_grid=(-1.0,))
    with pytest.raises(ConfigError, match="max_trials"):
        PIDTuneConfig(max_trials=0)
    with pytest.raises(ConfigError, match="path has 3 joints"):
        tune_pid(task, Path(np.zeros((2, 3))))
    blocked = make_task("bookshelf-2")  # its straight line collides
    tiny = PIDTuneConfig(
        kp_grid=(40.0,), speed_grid=(1.0,), feedforward=(True,), refine_iterations=0
    )
    with pytest.raises(PlanningError, match="bookshelf-2"):
        tune_pid(blocked, Path([blocked.start, blocked.goal]), tiny)


# ------------------------------------------------------------------------------- player


def test_player_reproduces_trajectory_exactly(task: Task, bent: Path) -> None:
    """A smooth trajectory within the limits (cosine time law along the bent path, 1.5 s) is
    played back with positions equal within 1e-9 rad; after its end the robot holds still."""
    n = round(1.5 / DT)
    s = 0.5 * (1.0 - np.cos(np.pi * np.arange(n + 1) / n)) * bent.length()
    traj = Trajectory.from_positions(bent.interpolate(s), DT)
    assert not traj.limit_violations(task.robot.limits.with_values(acceleration=1e3, jerk=1e6))
    ro = rollout(TrajectoryPlayer(traj), task, max_steps=n + 30, stop_on_goal=False, plant=VEL)
    np.testing.assert_allclose(ro.trajectory.q[: n + 1], traj.q, atol=1e-9)
    np.testing.assert_allclose(ro.trajectory.qd[: n + 1], traj.qd, atol=1e-6)
    np.testing.assert_allclose(ro.trajectory.q[n:], np.broadcast_to(traj.q[-1], (31, 6)), atol=1e-9)
    np.testing.assert_allclose(ro.commands[n:], 0.0, atol=1e-9)
    assert ro.clipped.sum() == 0 and ro.collisions.size == 0
    stopped = rollout(TrajectoryPlayer(traj), task, plant=VEL)
    assert stopped.reached and stopped.reached_step < n


def test_player_infeasible_trajectory_is_clipped_and_catches_up(task: Task, line: Path) -> None:
    """A trajectory twice as fast as the limits: the sim clips, the player corrects, and once
    the trajectory ends the robot converges to its last sample."""
    v = task.robot.limits.velocity
    t_fast = line.time_bound(v) / 2.0
    n = math.ceil(t_fast / DT)
    traj = Trajectory.from_positions(line.interpolate(np.linspace(0, line.length(), n + 1)), DT)
    ro = rollout(TrajectoryPlayer(traj), task, max_steps=3 * n, stop_on_goal=False, plant=VEL)
    assert ro.clipped.max() > 0
    assert np.all(np.abs(ro.trajectory.qd) <= v * (1 + 1e-12))
    np.testing.assert_allclose(ro.trajectory.q[-1], task.goal, atol=1e-9)


def test_player_bad_input(task: Task) -> None:
    with pytest.raises(ConfigError, match="Trajectory"):
        TrajectoryPlayer(np.zeros((3, 6)))  # type: ignore[arg-type]
    traj = Trajectory.from_positions(np.zeros((3, 4)), DT)
    with pytest.raises(ConfigError, match=r"trajectory has 4 joints.*has 6"):
        rollout(TrajectoryPlayer(traj), task)
    with pytest.raises(ConfigError, match="reset"):
        TrajectoryPlayer(traj).act(np.zeros(4), np.zeros(4))
    slow = Trajectory.from_positions(np.zeros((3, 6)), 0.01)
    with pytest.raises(ConfigError, match="dt"):
        rollout(TrajectoryPlayer(slow), task)


# ------------------------------------------------------------------------------- all tasks

try:
    from reftraj.planning.reference import plan_reference
    from reftraj.timing.ruckig import TimingConfig, time_parameterize

    HAVE_PIPELINE = True
except ImportError:  # the planner or the timing module is not there yet
    HAVE_PIPELINE = False

needs_pipeline = pytest.mark.skipif(
    not HAVE_PIPELINE, reason="plan_reference or time_parameterize not available"
)


#: Every paper task, and one task of our own per arm (the UR5's and the Panda's acceleration
#: limits bind for long: the Ruckig player's round-off showed there); tests/test_arms.py covers
#: every arm by name.
EVERY_GOAL_TASKS = [n for n in available_tasks() if not n.startswith(("ur5-", "panda-"))] + [
    "ur5-bookshelf-2",
    "panda-bookshelf-2",
]


@pytest.fixture(scope="module")
def references() -> dict[str, tuple[Task, Path]]:
    """Each task's reference path (seed 0), planned once."""
    out = {}
    for name in EVERY_GOAL_TASKS:
        t = make_task(name)
        out[name] = (t, plan_reference(t, np.random.default_rng(0)).path)
    return out


@needs_pipeline
@pytest.mark.parametrize("name", EVERY_GOAL_TASKS)
def test_tuned_pid_and_ruckig_player_reach_every_goal(
    name: str, references: dict[str, tuple[Task, Path]]
) -> None:
    """On every task, on the default (acceleration) plant: the tuned PID reaches the goal radius
    without collision within the acceleration limits (the plant keeps them) and is no slower
    than the untuned default; the Ruckig trajectory player is applied exactly (no command
    changed by the plant), ends at rest at the goal and passes the verifier."""
    task, path = references[name]
    res = tune_pid(task, path)
    assert res.metrics.reached_clean, res.metrics.to_dict()
    assert res.metrics.plant == "acceleration"
    assert res.metrics.max_acceleration_ratio <= 1.0 + 1e-9  # up to the goal radius
    assert res.baseline_time is None or res.time_to_goal <= res.baseline_time
    timing = time_parameterize(path, task.robot.limits, TimingConfig(), checker=task.checker)
    ro = rollout(
        TrajectoryPlayer(timing.trajectory),
        task,
        max_steps=3000,
        stop_on_goal=False,
        stop_at_rest=True,
    )
    m = metrics(ro, task, reference=path)
    assert m.success, m.verdict.summary() if m.verdict else m.to_dict()
    assert ro.clipped.sum() == 0 and m.limit_hits == 0
    np.testing.assert_allclose(
        ro.trajectory.q[: len(timing.trajectory)], timing.trajectory.q, atol=1e-9
    )
    assert m.time_to_rest == pytest.approx(timing.trajectory.duration)
    assert not ro.trajectory.limit_violations(task.robot.limits, tol=1e-6)
