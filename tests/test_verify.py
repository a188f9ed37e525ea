"""Tests for reftraj.verify: the independent verifier of sampled trajectories.

Hand-made trajectories break one limit each; the expected first violation (kind, joint,
sample) is computed here from the positions with plain differences, never by the verifier.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from reftraj.errors import ConfigError
from reftraj.planning.path import Path
from reftraj.robot import Robot
from reftraj.scene import Scene
from reftraj.tasks import Task
from reftraj.timing.ruckig import TimingConfig, time_parameterize
from reftraj.timing.trajectory import Trajectory
from reftraj.verify import (
    CHECK_KINDS,
    LIMIT_KINDS,
    PLANT_CONSTRAINTS,
    Verdict,
    executed_derivatives,
    verify,
)

DT = 0.0035
START_DEG = (0.0, 8.0, 131.0, 0.0, 41.0, 180.0)  # the paper's start pose


def septic(tau: np.ndarray) -> np.ndarray:
    """Smooth step 0 -> 1 with zero velocity, acceleration and jerk at both ends."""
    return tau**4 * (35.0 - 84.0 * tau + 70.0 * tau**2 - 20.0 * tau**3)


def rest_to_rest(q0: np.ndarray, q1: np.ndarray, duration: float) -> Trajectory:
    """q0 -> q1 along a septic profile, sampled every DT (last sample exactly q1)."""
    n = math.ceil(duration / DT)
    q = q0 + (q1 - q0) * septic(np.arange(n + 1) / n)[:, None]
    q[-1] = q1
    return Trajectory.from_positions(q, DT)


def first_over(x: np.ndarray, limit: float) -> int:
    """Index of the first entry of x with |x| above limit (plus the verifier's rounding
    tolerance 1e-6 relative)."""
    return int(np.flatnonzero(np.abs(x) > limit * (1 + 1e-6))[0])


@pytest.fixture(scope="module")
def free(melfa: Robot) -> Task:
    """The MELFA without obstacles, start = goal = the paper's start pose."""
    return Task.from_degrees("free", melfa, Scene(), START_DEG, START_DEG)


@pytest.fixture(scope="module")
def ruckig_bs1(tasks: dict[str, Task]) -> tuple[Task, Trajectory]:
    """BookShelf 1 (its straight start -> goal line is free), Ruckig rest to rest on it."""
    task = tasks["bookshelf-1"]
    assert task.checker.path_free(np.stack([task.start, task.goal]))
    path = Path(np.stack([task.start, task.goal]))
    traj = time_parameterize(path, task.robot.limits, TimingConfig(mode="stop")).trajectory
    return task, traj


# ------------------------------------------------------------------------------ the model


def test_executed_derivatives_by_hand() -> None:
    """One unit step at sample 1, held: rest before sample 0, q[-1] held for 2 samples."""
    v, a, j = executed_derivatives(np.array([[0.0], [1.0], [1.0]]), 1.0)
    np.testing.assert_array_equal(v[:, 0], [0, 1, 0, 0, 0])
    np.testing.assert_array_equal(a[:, 0], [0, 1, -1, 0, 0])
    np.testing.assert_array_equal(j[:, 0], [0, 1, -2, 1, 0])
    v, a, j = executed_derivatives(np.array([[2.0, 3.0]]), 0.5, hold=0)
    assert v.shape == a.shape == j.shape == (1, 2) and not v.any()


def test_plant_constraints() -> None:
    assert PLANT_CONSTRAINTS["velocity"] == ("position", "velocity")
    assert PLANT_CONSTRAINTS["acceleration"] == ("position", "velocity", "acceleration")
    assert PLANT_CONSTRAINTS["jerk"] == LIMIT_KINDS
    import reftraj.sim as sim

    if hasattr(sim, "PLANTS"):  # the simulator's plants are the verifier's
        assert set(sim.PLANTS) == set(PLANT_CONSTRAINTS)


# ---------------------------------------------------------------------- a good trajectory


@pytest.mark.parametrize("plant", ["velocity", "acceleration", "jerk"])
def test_ruckig_rest_to_rest_is_accepted(ruckig_bs1: tuple[Task, Trajectory], plant: str) -> None:
    task, traj = ruckig_bs1
    v = verify(traj, task, plant)
    assert isinstance(v, Verdict)
    assert v.ok and bool(v) and v.first_violation is None and v.first_violations == ()
    assert v.n_violations == 0 and set(v.violations) == {*PLANT_CONSTRAINTS[plant], *CHECK_KINDS}
    assert v.judged == PLANT_CONSTRAINTS[plant]
    assert set(v.ratios) == set(LIMIT_KINDS) == set(v.joint_ratios)
    for kind in LIMIT_KINDS:
        assert 0.1 < v.ratios[kind] <= 1 + 1e-6  # Ruckig runs at some limit
        assert len(v.joint_ratios[kind]) == 6
        assert max(v.joint_ratios[kind]) == v.ratios[kind]
    assert v.start_error <= 1e-12 and v.goal_error <= 1e-12
    assert v.time_to_rest == pytest.approx(traj.duration) and v.duration == traj.duration
    assert v.collision_segment is None
    assert v.min_clearance is not None and 0.0 < v.min_clearance < 0.2
    assert v.min_clearance == pytest.approx(
        min(task.checker.clearance(q) for q in traj.q), abs=1e-12
    )
    assert 0 <= v.min_clearance_sample < len(traj)
    # Ruckig's last step leaves at most min(a dt / 2, j dt^2 / 6) per joint, within the tolerance
    last = np.abs(traj.q[-1] - traj.q[-2]) / DT
    assert np.all(last <= np.array(v.tolerances["rest"])) and v.final_speed == last.max()
    assert v.final_speed > 0.0  # so the tolerance is needed
    # Ruckig stores instantaneous derivatives; the verifier differences positions instead
    assert 0.0 < v.stored_deviation["velocity"] < 1.0
    text = json.dumps(v.to_dict(), allow_nan=False)
    assert json.loads(text)["ok"] is True
    assert v.summary().startswith(f"OK ({plant} plant)") and "\n" not in v.summary()


def test_tighter_limits_fail(ruckig_bs1: tuple[Task, Trajectory]) -> None:
    task, traj = ruckig_bs1
    lim = task.robot.limits.scaled(acceleration=0.5)
    v = verify(traj, task, "acceleration", limits=lim)
    assert not v and v.first_violation is not None
    assert v.first_violation.kind == "acceleration"
    assert v.ratios["acceleration"] > 1.5
    assert v.violations["acceleration"] > 10


def test_stored_derivatives_are_not_trusted(ruckig_bs1: tuple[Task, Trajectory]) -> None:
    task, traj = ruckig_bs1
    zeros = np.zeros_like(traj.q)
    fake = Trajectory(traj.q, zeros, zeros, zeros, DT)
    v, ref = verify(fake, task, clearance=False), verify(traj, task, clearance=False)
    assert v.ok and v.ratios == ref.ratios
    assert v.stored_deviation["velocity"] == pytest.approx(
        np.abs(np.diff(traj.q, axis=0)).max() / DT
    )
    assert v.min_clearance is None and v.min_clearance_sample is None
    # and a trajectory whose stored derivatives claim rest while the positions jump fails
    q = traj.q.copy()
    q[40:] = q[40]  # stops dead at sample 40
    jump = Trajectory(q, zeros, zeros, zeros, DT)
    out = verify(jump, task.with_goal(q[40]), "velocity", clearance=False)
    assert out.ok  # the velocity plant allows a dead stop
    out = verify(jump, task.with_goal(q[40]), "acceleration", clearance=False)
    assert not out and out.first_violation.kind == "acceleration"
    assert out.first_violation.sample == 41


# ------------------------------------------------------------------- one limit at a time


def test_position_limit(free: Task) -> None:
    """J1 swings 0.02 rad past its upper limit (240 deg) and back in 2 s: nothing else breaks
    (J1 turns no link against another, and the scene is empty)."""
    lim = free.robot.limits
    amp = lim.upper[0] - free.start[0] + 0.02
    n = math.ceil(2.0 / DT)
    tau = np.arange(n + 1) / n
    q = np.tile(free.start, (n + 1, 1))
    q[:, 0] += amp * 64.0 * tau**3 * (1.0 - tau) ** 3
    traj = Trajectory.from_positions(q, DT)
    v = verify(traj, free, "jerk")
    assert not v
    first = v.first_violation
    assert first is not None and first.kind == "position" and first.joint == "J1"
    over = q[:, 0] > lim.upper[0] + 1e-6
    assert first.sample == int(np.flatnonzero(over)[0])
    assert first.limit == lim.upper[0] and first.value > lim.upper[0]
    assert first.time == pytest.approx(first.sample * DT)
    assert v.violations["position"] == int(over.sum())
    assert v.ratios["position"] > 1.0
    for kind in ("velocity", "acceleration", "jerk"):
        assert v.ratios[kind] < 1.0 and v.violations[kind] == 0
    assert [x.kind for x in v.first_violations] == ["position"]


def test_velocity_limit(free: Task) -> None:
    """J1 turns 1.05 rad in 0.3 s: peak speed 7.7 rad/s > 7.33, acceleration and jerk within."""
    goal = free.start.copy()
    goal[0] += 1.05
    task = free.with_goal(goal)
    traj = rest_to_rest(free.start, goal, 0.3)
    v = verify(traj, task, "jerk")
    first = v.first_violation
    assert first is not None and first.kind == "velocity" and first.joint == "J1"
    vel = np.diff(traj.q[:, 0]) / DT
    assert first.sample == first_over(vel, task.robot.limits.velocity[0]) + 1
    assert first.value == pytest.approx(vel[first.sample - 1], rel=1e-12)
    assert 1.0 < v.ratios["velocity"] < 1.1
    assert v.ratios["acceleration"] < 1.0 and v.ratios["jerk"] < 1.0
    assert v.violations["velocity"] > 0
    assert [x.kind for x in v.first_violations] == ["velocity"]
    # reported all the same: the septic profile is within 1e-6 rad of the goal a little early
    assert v.time_to_rest is not None and v.time_to_rest <= traj.duration
    k = round(v.time_to_rest / DT)
    assert np.abs(traj.q[k:] - goal).max() <= 1e-6 < np.abs(traj.q[k - 1] - goal).max()


def ramp(free: Task, joint: int, accel: float, n: int = 5) -> tuple[Task, Trajectory]:
    """Joint speeds up at ``accel`` [rad/s^2] for n steps, slows down for n, rests 3 steps:
    a discrete trapezoid whose every acceleration step is a jump (jerk accel / dt)."""
    up = np.arange(1, n + 1) * accel * DT
    speeds = np.concatenate([up, up[::-1][1:], [0.0, 0.0, 0.0, 0.0]])
    qd = np.zeros((len(speeds), 6))
    qd[:, joint] = speeds
    traj = Trajectory.from_velocities(free.start, qd, DT)
    return free.with_goal(traj.q[-1]), traj


def test_acceleration_limit_from_the_first_step(free: Task) -> None:
    a2 = free.robot.limits.acceleration[1]
    task, traj = ramp(free, 1, 1.5 * a2)
    v = verify(traj, task, "acceleration")
    first = v.first_violation
    assert first is not None and first.kind == "acceleration" and first.joint == "J2"
    assert first.sample == 1  # rest before sample 0: the first step's acceleration is qd[1]/dt
    assert first.value == pytest.approx(1.5 * a2, rel=1e-9) and first.ratio == pytest.approx(1.5)
    assert v.ratios["velocity"] < 1.0
    # the velocity plant does not judge accelerations: the same motion passes there
    assert verify(traj, task, "velocity").ok


def test_jerk_limit_depends_on_the_plant(free: Task) -> None:
    a2 = free.robot.limits.acceleration[1]
    task, traj = ramp(free, 1, 0.9 * a2)
    jerk_v = verify(traj, task, "jerk")
    first = jerk_v.first_violation
    assert first is not None and first.kind == "jerk" and first.joint == "J2"
    assert first.sample == 1 and first.value == pytest.approx(0.9 * a2 / DT, rel=1e-9)
    acc_v = verify(traj, task, "acceleration")
    assert acc_v.ok and "jerk" not in acc_v.violations and "jerk" not in acc_v.judged
    assert acc_v.ratios["jerk"] == jerk_v.ratios["jerk"] > 5.0  # reported all the same
    assert acc_v.ratios["acceleration"] == pytest.approx(0.9)
    assert "jer " in acc_v.summary() and "*" in acc_v.summary()
    # a discrete stop ends with two equal samples: at rest from the first of them
    moving = np.flatnonzero(np.abs(np.diff(traj.q[:, 1])) > 0)
    assert acc_v.time_to_rest == pytest.approx((moving[-1] + 1) * DT)
    assert acc_v.final_speed == 0.0


# ------------------------------------------------------------------------------ collisions


def test_step_through_an_obstacle(bookshelf2: Task) -> None:
    """Two free samples whose straight motion crosses a shelf: the collision is the first
    violation (segment 2, before the step's velocity at sample 3)."""
    checker = bookshelf2.checker
    s = np.linspace(0.0, 1.0, 801)[:, None]
    line = bookshelf2.start + s * (bookshelf2.goal - bookshelf2.start)
    hits = checker.in_collision_batch(line)
    i0 = int(np.argmax(hits))
    i1 = i0 + int(np.argmax(~hits[i0:]))
    qa, qb = line[max(i0 - 5, 0)], line[min(i1 + 5, 800)]
    assert not checker.in_collision(qa) and not checker.in_collision(qb)
    assert not checker.in_collision_batch(line[i1 + 5 : i1 + 6]).any()
    task = Task("through", bookshelf2.robot, bookshelf2.scene, qa, qb, margin=bookshelf2.margin)
    traj = Trajectory.from_positions(np.stack([qa, qa, qa, qb, qb, qb]), DT)
    v = verify(traj, task, "velocity", limits=task.robot.limits.scaled(velocity=1e6))
    assert not v and v.collision_segment == 2
    first = v.first_violation
    assert first is not None and first.kind == "collision" and first.joint is None
    assert first.sample == 2 and first.ratio is None and first.value > 0.0  # ends are free
    assert v.violations == {
        "position": 0,
        "velocity": 0,
        **dict.fromkeys(CHECK_KINDS, 0),
        "collision": 1,
    }
    assert v.min_clearance is not None and v.min_clearance > 0.0
    json.dumps(v.to_dict(), allow_nan=False)


# ---------------------------------------------------------------------- start, goal, rest


def test_goal_not_reached(free: Task) -> None:
    goal = free.start.copy()
    goal[0] += 0.5
    task = free.with_goal(goal)
    short = goal.copy()
    short[0] -= 1e-3
    traj = rest_to_rest(free.start, short, 0.6)
    v = verify(traj, task, "jerk")
    first = v.first_violation
    assert first is not None and first.kind == "goal" and first.joint == "J1"
    assert first.sample == len(traj) - 1
    assert v.goal_error == pytest.approx(1e-3) and v.time_to_rest is None
    assert [x.kind for x in v.first_violations] == ["goal"]
    # within the tolerance (1e-6 rad) it passes
    near = goal.copy()
    near[0] -= 5e-7
    assert verify(rest_to_rest(free.start, near, 0.6), task, "jerk").ok


def test_not_at_rest_at_the_end(free: Task) -> None:
    goal = free.start.copy()
    goal[0] += 0.9
    full = rest_to_rest(free.start, goal, 0.5)
    cut = Trajectory.from_positions(full.q[: int(0.8 * len(full))], DT)
    task = free.with_goal(cut.q[-1])
    for plant in PLANT_CONSTRAINTS:
        v = verify(cut, task, plant)
        first = v.first_violation
        assert first is not None and first.kind == "rest" and first.joint == "J1", plant
        assert first.sample == len(cut) - 1 and v.time_to_rest is None
        assert v.final_speed == pytest.approx(abs(cut.q[-1, 0] - cut.q[-2, 0]) / DT)
        assert v.goal_error == 0.0
    # stopping dead after the last sample is also an acceleration beyond the limit
    v = verify(cut, task, "acceleration")
    hold = [x for x in v.first_violations if x.kind == "acceleration"]
    assert hold and hold[0].sample == len(cut) and "hold" in hold[0].message
    # a generous rest tolerance accepts the end velocity, the stop is still judged
    loose = verify(cut, task, "velocity", rest_tol=100.0)
    assert loose.ok and loose.time_to_rest == pytest.approx(cut.duration)


def test_not_starting_at_the_start(free: Task) -> None:
    goal = free.start.copy()
    goal[0] += 0.5
    task = free.with_goal(goal)
    off = free.start.copy()
    off[1] += 2e-3
    traj = rest_to_rest(off, goal, 0.6)
    v = verify(traj, task, "jerk")
    first = v.first_violation
    assert first is not None and first.kind == "start" and first.joint == "J2"
    assert first.sample == 0 and v.start_error == pytest.approx(2e-3)
    assert first.value == pytest.approx(2e-3) and first.limit == 1e-6
    assert "start" in v.summary()


def test_single_sample_at_rest(free: Task) -> None:
    v = verify(Trajectory.from_positions(free.start[None], DT), free, "jerk")
    assert v.ok and v.duration == 0.0 and v.time_to_rest == 0.0 and v.final_speed == 0.0


# ------------------------------------------------------------------------------ bad inputs


def test_bad_inputs(free: Task) -> None:
    traj = Trajectory.from_positions(np.tile(free.start, (3, 1)), DT)
    with pytest.raises(ConfigError, match="velocity, acceleration, jerk"):
        verify(traj, free, "servo")
    with pytest.raises(ConfigError, match="5 joints"):
        verify(Trajectory.from_positions(np.zeros((3, 5)), DT), free)
    with pytest.raises(ConfigError, match="Trajectory"):
        verify(np.zeros((3, 6)), free)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="atol"):
        verify(traj, free, atol=-1.0)
    with pytest.raises(ConfigError, match="rest_tol"):
        verify(traj, free, rest_tol=-1.0)
    with pytest.raises(ConfigError, match="dt"):
        executed_derivatives(np.zeros((3, 2)), 0.0)


def test_clearance_bound_is_a_lower_bound_between_samples(
    ruckig_bs1: tuple[Task, Trajectory],
) -> None:
    """The certified clearance bound never exceeds the clearance at the samples nor at dense
    sub-samples between them, and is not vacuous on a motion 38 mm from the shelf."""
    task, traj = ruckig_bs1
    v = verify(traj, task)
    assert v.min_clearance is not None and v.min_clearance_bound is not None
    assert v.min_clearance_bound <= v.min_clearance
    chk = task.checker
    s = np.linspace(0.0, 1.0, 9)[:, None]
    dense = min(
        chk.clearance(x)
        for k in range(len(traj) - 1)
        for x in traj.q[k] + s * (traj.q[k + 1] - traj.q[k])
    )
    assert v.min_clearance_bound <= dense + 1e-12
    from reftraj.verify import CLEARANCE_BOUND_TOL

    assert v.min_clearance_bound >= dense - CLEARANCE_BOUND_TOL - 1e-12  # refined: tight
    assert verify(traj, task, clearance=False).min_clearance_bound is None
