"""Tests for reftraj.control.finisher: the motion to rest (limits across the hand-over, exact
goal, position limits), the Handover controller around a PID tracker, the switch search, and bad
inputs. Limits are checked on finite differences of the positions computed here."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from reftraj.control import PIDConfig, PIDTracker
from reftraj.control.finisher import (
    DEFAULT_JERK_RAMP,
    FinishResult,
    Handover,
    RestPlanner,
    finish,
    ruckig_to_rest,
)
from reftraj.errors import ConfigError, PlanningError, ReftrajError
from reftraj.limits import Limits
from reftraj.planning.path import Path
from reftraj.rollout import rollout
from reftraj.sim import DEFAULT_DT, KinematicSim
from reftraj.tasks.task import Task
from reftraj.timing.ruckig import TimingConfig, time_parameterize

DT = DEFAULT_DT
REL = 1e-6  # relative tolerance on the derivative limits (rounding of the differences)

try:  # the independent verifier, where it exists
    from reftraj.verify import verify
except ImportError:  # pragma: no cover - until it lands
    verify = None  # type: ignore[assignment]

SIM_PLANTS = "plant" in inspect.signature(KinematicSim).parameters


def differences(q: np.ndarray, dt: float = DT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Own backward differences of positions (M, nq), from rest before sample 0."""
    qp = np.concatenate([q[:1], q[:1], q[:1], q])  # at rest before the first sample
    qd = np.diff(qp, axis=0) / dt
    qdd = np.diff(qd, axis=0) / dt
    jerk = np.diff(qdd, axis=0) / dt
    return qd[2:], qdd[1:], jerk


def ratios(q: np.ndarray, limits: Limits, start: int = 0) -> dict[str, float]:
    """Largest |x| / limit of each derivative from sample ``start`` on."""
    qd, qdd, jerk = differences(q)
    return {
        "velocity": float(np.max(np.abs(qd[start:]) / limits.velocity)),
        "acceleration": float(np.max(np.abs(qdd[start:]) / limits.acceleration)),
        "jerk": float(np.max(np.abs(jerk[start:]) / limits.jerk)),
    }


@pytest.fixture(scope="module")
def task(tasks: dict[str, Task]) -> Task:
    """bookshelf-1: its straight start-goal line is collision-free."""
    return tasks["bookshelf-1"]


@pytest.fixture(scope="module")
def limits(task: Task) -> Limits:
    return task.robot.limits


@pytest.fixture(scope="module")
def moving(task: Task, limits: Limits) -> np.ndarray:
    """Positions of a jerk-limited Ruckig motion from the start to the goal (in the limits)."""
    traj = time_parameterize(Path([task.start, task.goal]), limits, TimingConfig(mode="stop"))
    q = traj.trajectory.q
    assert max(ratios(q, limits).values()) <= 1 + REL
    return q


class Hold:
    """A controller that keeps the robot still."""

    def reset(self, task: Task) -> None:
        self.zero = np.zeros(task.robot.nq)

    def act(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.zero


def pid(task: Task, speed: float = 0.9) -> PIDTracker:
    """A PID tracker of the straight line with fixed gains (no tuning)."""
    return PIDTracker(Path([task.start, task.goal]), PIDConfig(kp=60.0, speed=speed))


# ------------------------------------------------------------------- the motion to rest


@pytest.mark.parametrize("cut", [0.2, 0.5, 0.8])
@pytest.mark.parametrize("offset", [0.0, 0.15])
def test_rest_from_a_jerk_limited_motion_keeps_every_limit(
    moving: np.ndarray, task: Task, limits: Limits, cut: float, offset: float
) -> None:
    """Cut a jerk-limited motion while it moves fast and accelerates, finish to a (shifted)
    goal: the combined positions' differences, the junction included, stay within velocity,
    acceleration and jerk limits; the end is the goal exactly, held (at rest)."""
    k = int(cut * (len(moving) - 1))
    hist = moving[: k + 1]
    qd, qdd, jerk = differences(hist)
    assert np.max(np.abs(qd[-1]) / limits.velocity) > 0.2  # really moving
    goal = task.goal + offset * np.array([1.0, -0.5, 0.3, 0.5, -0.5, 1.0])
    fin = ruckig_to_rest(hist[-1], qd[-1], qdd[-1], goal, limits, DT, jerk=jerk[-1])
    np.testing.assert_array_equal(fin.q[0], hist[-1])
    np.testing.assert_array_equal(fin.q[-1], goal)  # exactly
    np.testing.assert_array_equal(fin.q[-2], goal)  # held: at rest
    combined = np.concatenate([hist, fin.q[1:]])
    r = ratios(combined, limits)
    assert max(r.values()) <= 1 + REL, r
    # the returned differences are those of the positions, continuing the history
    cqd, cqdd, cjerk = differences(combined)
    np.testing.assert_allclose(fin.qd, cqd[k:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(fin.qdd, cqdd[k:], rtol=0, atol=1e-6)
    np.testing.assert_allclose(fin.jerk[1:], cjerk[k + 1 :], rtol=0, atol=1e-3)


def test_finisher_continues_a_jerk_limited_motion(moving: np.ndarray, limits: Limits) -> None:
    """Hand a jerk-limited motion over to the finisher, towards its own goal, at every sample:
    the initial state extrapolated from the discrete history (velocity, acceleration and jerk
    of the last step) lets Ruckig continue it, so it reaches rest at most one period later than
    the original in most cases, and every success keeps all limits across the junction. Where
    the history's jerk reverses within a step, a hand-over may be impossible within the jerk
    limit: it must then fail with a PlanningError (measured: 1 of 100 samples)."""
    m = len(moving) - 1
    planner = RestPlanner(limits, DT)
    late, failed = [], 0
    for k in range(1, m - 1):
        hist = moving[: k + 1]
        qd, qdd, jerk = differences(hist)
        try:
            fin = planner.plan(hist[-1], qd[-1], qdd[-1], moving[-1], jerk[-1])
        except PlanningError:
            failed += 1
            continue
        late.append(len(fin) - 2 - (m - k))  # steps later than the original motion
        r = ratios(np.concatenate([hist, fin.q[1:]]), limits)
        assert max(r.values()) <= 1 + REL, (k, r)
    assert failed <= 0.05 * (m - 2), failed
    late_arr = np.array(late)
    assert np.median(late_arr) <= 0 and np.mean(late_arr <= 1) >= 0.9, late


def test_rest_from_bang_bang_history_without_jerk_limit(task: Task, limits: Limits) -> None:
    """An acceleration-plant history (each step changes the velocity by a random amount up to
    a_max dt, so the acceleration jumps between its limits): finishing without a jerk limit
    keeps velocity and acceleration differences within limits across the junction."""
    rng = np.random.default_rng(3)
    worst = 0.0
    for trial in range(20):
        v = np.zeros(6)
        q = [task.start.copy()]
        for _ in range(25):
            v = np.clip(v + limits.acceleration * DT * rng.uniform(-1, 1, 6), -0.9, 0.9)
            v = np.clip(v, -limits.velocity, limits.velocity)
            q.append(q[-1] + v * DT)
        hist = np.array(q)
        qd, qdd, _ = differences(hist)
        goal = task.goal if trial % 2 else task.start
        fin = ruckig_to_rest(hist[-1], qd[-1], qdd[-1], goal, limits, DT, jerk_limited=False)
        r = ratios(np.concatenate([hist, fin.q[1:]]), limits)
        worst = max(worst, r["velocity"], r["acceleration"])
        np.testing.assert_array_equal(fin.q[-1], goal)
    assert worst <= 1 + REL, worst


def test_unlimited_jerk_is_faster_and_scales_slow_down(
    moving: np.ndarray, task: Task, limits: Limits
) -> None:
    """Without a jerk limit the motion to rest is at least as fast; lower scales are slower."""
    k = len(moving) // 2
    qd, qdd, _ = differences(moving[: k + 1])
    args = (moving[k], qd[-1], qdd[-1], task.start, limits, DT)
    t_jerk = len(ruckig_to_rest(*args))
    t_free = len(ruckig_to_rest(*args, jerk_limited=False))
    t_slow = len(ruckig_to_rest(*args, jerk_limited=False, acceleration_scale=0.5))
    assert t_free <= t_jerk < t_slow * 2
    assert t_free < t_slow
    free = RestPlanner(limits, DT, jerk_limited=False)
    assert free.duration(*args[:4]) == pytest.approx((t_free - 2) * DT, abs=1e-12)
    np.testing.assert_allclose(free._j, limits.acceleration / (DEFAULT_JERK_RAMP * DT), rtol=1e-5)


def test_at_the_goal_at_rest_is_immediate(task: Task, limits: Limits) -> None:
    z = np.zeros(6)
    fin = ruckig_to_rest(task.goal, z, z, task.goal, limits, DT)
    assert len(fin) == 2
    np.testing.assert_array_equal(fin.q, np.stack([task.goal, task.goal]))


def test_position_limit_overshoot_fails_cleanly(task: Task, limits: Limits) -> None:
    """J3 0.05 rad above its lower limit (0) at full speed towards it: stopping takes
    v^2 / (2 a) ~ 0.1 rad, so the motion to rest leaves the limits -> PlanningError."""
    q = task.goal.copy()
    q[2] = limits.lower[2] + 0.05
    qd = np.zeros(6)
    qd[2] = -limits.velocity[2]
    with pytest.raises(PlanningError, match="position limits of joint 'J3'") as exc:
        ruckig_to_rest(q, qd, np.zeros(6), q, limits, DT)
    assert exc.value.value == "position"


def test_inconsistent_history_breaks_velocity_and_is_reported(task: Task, limits: Limits) -> None:
    """At full speed and still at full acceleration, a jerk-limited motion can neither keep
    the acceleration (the velocity would overshoot) nor drop it (the jerk would): a
    PlanningError names the limit, never a silent violation."""
    qd = 0.999 * limits.velocity
    with pytest.raises(PlanningError, match=r"breaks the (velocity|jerk) limit"):
        ruckig_to_rest(task.start, qd, limits.acceleration, task.goal, limits, DT)


def test_bad_inputs_raise_named_errors(task: Task, limits: Limits) -> None:
    z = np.zeros(6)
    cases = [
        ((z[:5], z, z, task.goal), {}, "q"),
        ((task.start, z, np.full(6, np.nan), task.goal), {}, "qdd"),
        ((task.start, 2 * limits.velocity, z, task.goal), {}, "qd"),
        ((task.start, z, z, limits.upper + 0.1), {}, "goal"),
        ((task.start, z, z, task.goal), {"velocity_scale": 0.0}, "velocity_scale"),
        ((task.start, z, z, task.goal), {"acceleration_scale": 1.5}, "acceleration_scale"),
        ((task.start, z, z, task.goal), {"jerk_ramp": -1.0}, "jerk_ramp"),
        ((task.start, z, z, task.goal), {"jerk_limited": "yes"}, "jerk_limited"),
        ((task.start, z, z, task.goal), {"dt": 0.0}, "dt"),
    ]
    for args, kw, name in cases:
        with pytest.raises(ConfigError) as exc:
            ruckig_to_rest(*args, limits, **kw)
        assert exc.value.input == name, (name, str(exc.value))
        assert isinstance(exc.value, ReftrajError)


# ------------------------------------------------------------------------- the hand-over


def test_handover_around_pid_ends_at_rest_at_the_goal(task: Task, limits: Limits) -> None:
    """A Handover around a PID tracker (fixed gains) on bookshelf-1, switching at the goal
    ball: the robot ends exactly at the goal, at rest, without collision; the finisher part
    keeps every limit across the hand-over and is tracked exactly by the simulator."""
    ctrl = Handover(pid(task), "goal_ball", jerk_limited=False)
    ro = rollout(ctrl, task, max_steps=600, stop_on_goal=False)
    s = ctrl.switch_step
    assert s is not None and ctrl.finisher is not None
    assert ro.reached_step is not None and s == ro.reached_step
    q = ro.trajectory.q
    np.testing.assert_allclose(q[-1], task.goal, rtol=0, atol=1e-12)
    np.testing.assert_allclose(q[-2], task.goal, rtol=0, atol=1e-12)
    end = s + len(ctrl.finisher) - 1
    np.testing.assert_allclose(q[s : end + 1], ctrl.finisher.q, rtol=0, atol=1e-9)
    assert len(ro.collisions) == 0 and len(ro.limit_hits) == 0
    # the finisher (from the switch on) is within velocity and acceleration limits
    r = ratios(q, limits, start=s + 1)
    assert r["velocity"] <= 1 + REL and r["acceleration"] <= 1 + REL, r
    if SIM_PLANTS:  # on the acceleration plant the whole motion is within the limits
        r_all = ratios(q, limits)
        if getattr(ro, "plant", "velocity") == "acceleration":
            assert r_all["acceleration"] <= 1 + REL, r_all
            if verify is not None:
                verdict = verify(ro.trajectory, task, plant="acceleration")
                assert verdict.ok, verdict.summary()


def test_handover_retries_or_raises_when_the_finisher_collides(tasks: dict[str, Task]) -> None:
    """bookshelf-2's straight line from the start collides: switching at step 0 finds no
    collision-free finisher; "raise" raises, "retry" keeps the inner command and counts."""
    blocked = tasks["bookshelf-2"]
    strict = Handover(Hold(), 0, on_failure="raise")
    with pytest.raises(PlanningError, match="collision along the motion to rest"):
        rollout(strict, blocked, max_steps=3)
    lenient = Handover(Hold(), 0, on_failure="retry")
    ro = rollout(lenient, blocked, max_steps=3, stop_on_goal=False)
    assert lenient.switch_step is None and lenient.failures == 3
    assert "collision" in lenient.last_failure
    np.testing.assert_array_equal(ro.trajectory.q[-1], blocked.start)  # held still
    # without the collision check, the same switch goes through
    unchecked = Handover(Hold(), 0, check_collision=False)
    rollout(unchecked, blocked, max_steps=3)
    assert unchecked.switch_step == 0


def test_handover_bad_input(task: Task) -> None:
    with pytest.raises(ConfigError) as exc:
        Handover(object(), 0)  # type: ignore[arg-type]
    assert exc.value.input == "inner"
    for switch in (-1, "never", 1.5, True):
        with pytest.raises(ConfigError) as exc:
            Handover(Hold(), switch)  # type: ignore[arg-type]
        assert exc.value.input == "switch"
    with pytest.raises(ConfigError) as exc:
        Handover(pid(task), 0, dt=0.01)
    assert exc.value.input == "dt"
    with pytest.raises(ConfigError) as exc:
        Handover(Hold(), 0, on_failure="ignore")
    assert exc.value.input == "on_failure"
    with pytest.raises(ConfigError) as exc:
        Handover(Hold(), 0, velocity_scale=2.0)
    assert exc.value.input == "velocity_scale"
    with pytest.raises(ConfigError, match="reset"):
        Handover(Hold(), 0).act(task.start, np.zeros(6))


# --------------------------------------------------------------------- the switch search


def test_finish_beats_the_goal_ball_rule_and_replays_exactly(task: Task, limits: Limits) -> None:
    """The switch search is never slower than switching at the goal-ball entry (computed
    independently by a Handover with the "goal_ball" rule); its controller reproduces the
    expected motion exactly, ending at the goal at rest without collision."""
    res = finish(pid(task), task, max_steps=600, jerk_limited=False)
    assert isinstance(res, FinishResult)
    assert res.entry_step is not None and res.entry_time_to_rest is not None
    assert res.time_to_rest <= res.entry_time_to_rest + 1e-12
    assert 1 <= res.candidates_tried <= res.candidates
    assert res.switch_step <= res.entry_step
    assert res.tracking_error is not None and res.tracking_error <= 1e-9
    assert res.replay is not None and len(res.replay.collisions) == 0
    q = res.replay.trajectory.q
    np.testing.assert_allclose(q[-2:], np.stack([task.goal, task.goal]), rtol=0, atol=1e-12)
    assert res.time_to_rest == pytest.approx((len(q) - 2) * DT)  # arrival; then one hold
    assert res.arrival_time == pytest.approx(res.time_to_rest)
    assert res.replay.rest_step == len(q) - 2
    r = ratios(q, limits, start=res.switch_step + 1)
    assert r["velocity"] <= 1 + REL and r["acceleration"] <= 1 + REL, r
    # the goal-ball rule, run on its own, gives the time the result reports for it
    ball = Handover(pid(task), "goal_ball", jerk_limited=False, on_failure="raise")
    ro = rollout(ball, task, max_steps=600, stop_on_goal=False)
    assert ball.switch_step == res.entry_step
    q_ball = ro.trajectory.q
    at_goal = np.flatnonzero(np.all(np.abs(q_ball - task.goal) <= 1e-12, axis=1))
    assert at_goal[0] * DT == pytest.approx(res.entry_time_to_rest)
    summary = res.summary()
    assert summary["switch_step"] == res.switch_step and summary["jerk_limited"] is False


def test_finish_jerk_limited_keeps_the_jerk_limit_after_the_switch(
    task: Task, limits: Limits
) -> None:
    """Jerk-limited finishing of a smooth inner motion (the player of a Ruckig trajectory,
    cut short of the goal by a slowed-down copy is not needed: its own history is
    jerk-limited): every difference from the switch on is within all three limits."""
    from reftraj.control import TrajectoryPlayer

    traj = time_parameterize(Path([task.start, task.goal]), limits, TimingConfig(mode="stop"))
    res = finish(TrajectoryPlayer(traj.trajectory), task, max_steps=600, jerk_limited=True)
    assert res.jerk_limited
    r = ratios(res.trajectory.q, limits)
    assert max(r.values()) <= 1 + REL, r
    assert res.tracking_error is not None and res.tracking_error <= 1e-9


def test_finish_fails_cleanly(task: Task) -> None:
    with pytest.raises(PlanningError, match="no switch step") as exc:
        finish(pid(task), task, max_steps=300, search_radius=1e-6, stop_on_goal=True)
    assert "never came within the search radius 0.000 rad" in str(exc.value)
    for kw, name in (
        ({"min_step": -1}, "min_step"),
        ({"max_candidates": 0}, "max_candidates"),
        ({"search_radius": 0.0}, "search_radius"),
        ({"velocity_scale": 0.0}, "velocity_scale"),
    ):
        with pytest.raises(ConfigError) as cexc:
            finish(pid(task), task, max_steps=50, **kw)
        assert cexc.value.input == name


def test_finisher_only_takes_over_inside_the_goal_ball(task: Task) -> None:
    """By default the hand-over happens within the task's goal radius: the inner controller
    must bring the robot there itself; ``search_radius=math.inf`` lets the finisher start
    anywhere (on this straight, free task: from the first steps)."""
    import math

    res = finish(pid(task), task, max_steps=600)
    q = res.inner.trajectory.q
    assert np.linalg.norm(q[res.switch_step] - task.goal) <= task.goal_radius
    anywhere = finish(pid(task), task, max_steps=600, search_radius=math.inf)
    assert anywhere.switch_step < res.switch_step
    assert anywhere.time_to_rest <= res.time_to_rest + 1e-12
