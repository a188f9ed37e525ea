"""Tests for reftraj.sim: KinematicSim's integration, limit enforcement and collision reports
(on the velocity plant, pinned here; the other plants are tested in test_plants.py)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from reftraj.collision import CollisionChecker, interpolate_segment
from reftraj.errors import CommandError, ConfigError
from reftraj.robot import Robot
from reftraj.sim import DEFAULT_DT, KinematicSim
from reftraj.tasks import Task


def velocity_sim(robot: Robot, *args: Any, **kwargs: Any) -> KinematicSim:
    """A simulator with the paper's velocity plant (the plant these tests pin)."""
    return KinematicSim(robot, *args, plant="velocity", **kwargs)


def mid(robot: Robot) -> np.ndarray:
    """The middle of every joint's range."""
    return (robot.limits.lower + robot.limits.upper) / 2


def test_default_dt_is_the_papers_period(melfa: Robot) -> None:
    assert DEFAULT_DT == 0.0035
    assert KinematicSim(melfa).dt == 0.0035


def test_initial_state_and_reset(melfa: Robot) -> None:
    sim = velocity_sim(melfa)
    assert melfa.limits.within(sim.q)
    np.testing.assert_array_equal(sim.qd, np.zeros(6))
    assert (sim.t, sim.steps) == (0.0, 0)
    q = mid(melfa)
    qd = 0.5 * melfa.limits.velocity
    sim.reset(q, qd)
    np.testing.assert_array_equal(sim.q, q)
    np.testing.assert_array_equal(sim.qd, qd)
    sim.step(np.zeros(6))
    assert sim.steps == 1 and sim.t == pytest.approx(DEFAULT_DT)
    sim.reset(q)
    assert (sim.t, sim.steps) == (0.0, 0)
    np.testing.assert_array_equal(sim.qd, np.zeros(6))
    with pytest.raises(ValueError):
        sim.q[0] = 1.0  # read-only view
    q_copy, qd_copy = sim.state()
    q_copy[0] = 99.0
    qd_copy[0] = 99.0
    assert sim.q[0] != 99.0 and sim.qd[0] != 99.0


def test_commands_are_clipped_to_velocity_limits(melfa: Robot) -> None:
    sim = velocity_sim(melfa)
    sim.reset(mid(melfa))
    vmax = melfa.limits.velocity
    cmd = np.array([2.0, -3.0, 0.5, -0.5, 10.0, -1.0]) * vmax
    q0 = sim.q.copy()
    info = sim.step(cmd)
    # J6's command is exactly at its limit: not clipped
    np.testing.assert_array_equal(info.clipped, [True, True, False, False, True, False])
    expected_qd = np.clip(cmd, -vmax, vmax)
    np.testing.assert_array_equal(sim.qd, expected_qd)
    np.testing.assert_array_equal(sim.q, q0 + expected_qd * sim.dt)
    assert not info.limit_hit
    info = sim.step(-vmax)  # exactly at the limits
    assert not info.clipped.any()


def test_q_next_is_exactly_q_plus_qd_dt_inside_limits(melfa: Robot) -> None:
    sim = velocity_sim(melfa, dt=0.01)
    rng = np.random.default_rng(0)
    sim.reset(mid(melfa))
    vmax = melfa.limits.velocity
    for _ in range(50):
        cmd = rng.uniform(-0.1, 0.1, 6) * vmax  # stays far from the position limits
        q, qd_old = sim.q.copy(), sim.qd.copy()
        info = sim.step(cmd)
        assert not info.limit_hit and not info.clipped.any()
        np.testing.assert_array_equal(sim.q, q + cmd * 0.01)  # exact, no tolerance
        np.testing.assert_array_equal(sim.qd, cmd)
        np.testing.assert_allclose(info.acceleration, (cmd - qd_old) / 0.01, rtol=1e-12)
    assert sim.steps == 50 and sim.t == pytest.approx(0.5)


def test_acceleration_is_velocity_difference_over_dt(melfa: Robot) -> None:
    sim = velocity_sim(melfa)
    sim.reset(mid(melfa), 0.2 * melfa.limits.velocity)
    cmd = -0.3 * melfa.limits.velocity
    info = sim.step(cmd)
    expected = (cmd - 0.2 * melfa.limits.velocity) / DEFAULT_DT
    np.testing.assert_allclose(info.acceleration, expected, rtol=1e-12)
    info = sim.step(cmd)
    np.testing.assert_allclose(info.acceleration, 0.0, atol=1e-9)


def test_positions_never_leave_the_limits(melfa: Robot) -> None:
    """20,000 steps of random, persistent full-speed commands: every state stays inside the
    limits, and limit_joints flags exactly the joints whose unclamped step would leave them."""
    sim = velocity_sim(melfa, dt=0.02)
    lim = melfa.limits
    rng = np.random.default_rng(1)
    sim.reset(mid(melfa))
    cmd = rng.uniform(-2, 2, 6) * lim.velocity
    hits = np.zeros(6, dtype=int)
    for k in range(20_000):
        if k % 50 == 0:
            cmd = rng.uniform(-2, 2, 6) * lim.velocity
        q = sim.q.copy()
        v = np.clip(cmd, -lim.velocity, lim.velocity)
        raw = q + v * sim.dt
        expected = (raw < lim.lower) | (raw > lim.upper)
        info = sim.step(cmd)
        assert np.all(sim.q >= lim.lower) and np.all(sim.q <= lim.upper), k
        np.testing.assert_array_equal(info.limit_joints, expected)
        assert info.limit_hit == bool(expected.any())
        # the realised velocity is what moved the robot, and stays within the speed limit
        np.testing.assert_allclose(sim.qd, (sim.q - q) / sim.dt, rtol=1e-9, atol=1e-9)
        assert np.all(np.abs(sim.qd) <= lim.velocity * (1 + 1e-12))
        hits += info.limit_joints
    assert np.all(hits > 0), hits  # every joint reached a limit at least once


def test_clamped_joint_stops_at_the_limit(melfa: Robot) -> None:
    sim = velocity_sim(melfa)
    q = mid(melfa)
    q[2] = 0.001  # J3, 1 mrad above its lower limit 0
    sim.reset(q)
    cmd = np.zeros(6)
    cmd[2] = -1.0  # would move 3.5 mrad
    cmd[0] = 0.5
    info = sim.step(cmd)
    np.testing.assert_array_equal(info.limit_joints, [False, False, True, False, False, False])
    # the clamped joint's command was not applied exactly either
    np.testing.assert_array_equal(info.clipped, [False, False, True, False, False, False])
    assert sim.q[2] == 0.0
    assert sim.qd[2] == pytest.approx(-0.001 / DEFAULT_DT)
    assert sim.qd[0] == 0.5


def test_collision_pass_moves_into_it(bookshelf2: Task) -> None:
    checker = bookshelf2.checker
    q_free, q_hit = first_contact(checker, bookshelf2.start, bookshelf2.goal)
    sim = velocity_sim(bookshelf2.robot, checker, on_collision="pass")
    sim.reset(q_free)
    assert not sim.in_collision()
    info = sim.step((q_hit - q_free) / sim.dt)
    assert info.collision and not info.blocked
    np.testing.assert_allclose(sim.q, q_hit, atol=1e-12)
    assert sim.in_collision()
    # moving back out starts in collision: the continuous check reports the motion
    info = sim.step((q_free - sim.q) / sim.dt)
    np.testing.assert_allclose(sim.q, q_free, atol=1e-12)
    assert info.collision
    # staying out reports no collision
    info = sim.step(np.zeros(6))
    assert not info.collision


def test_collision_block_stays_at_rest(bookshelf2: Task) -> None:
    checker = bookshelf2.checker
    q_free, q_hit = first_contact(checker, bookshelf2.start, bookshelf2.goal)
    sim = velocity_sim(bookshelf2.robot, checker, on_collision="block")
    qd0 = 0.01 * bookshelf2.robot.limits.velocity
    sim.reset(q_free, qd0)
    info = sim.step((q_hit - q_free) / sim.dt)
    assert info.collision and info.blocked
    np.testing.assert_array_equal(sim.q, q_free)
    np.testing.assert_array_equal(sim.qd, np.zeros(6))
    np.testing.assert_allclose(info.acceleration, -qd0 / sim.dt, rtol=1e-12)
    assert sim.steps == 1
    assert not sim.in_collision()


def test_no_checker_no_collision(melfa: Robot) -> None:
    sim = velocity_sim(melfa, None)
    info = sim.step(np.ones(6))
    assert not info.collision and not sim.in_collision()


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros(5),
        np.zeros(7),
        np.zeros((1, 6)),
        np.zeros((6, 1)),
        [0, 0, math.nan, 0, 0, 0],
        [math.inf, 0, 0, 0, 0, 0],
        0.5,
        None,
    ],
)
def test_bad_command_raises_and_leaves_state(melfa: Robot, bad: object) -> None:
    sim = velocity_sim(melfa)
    sim.reset(mid(melfa), 0.1 * melfa.limits.velocity)
    sim.step(0.2 * melfa.limits.velocity)
    q, qd, t, steps = sim.q.copy(), sim.qd.copy(), sim.t, sim.steps
    with pytest.raises(CommandError, match="command"):
        sim.step(bad)  # type: ignore[arg-type]
    np.testing.assert_array_equal(sim.q, q)
    np.testing.assert_array_equal(sim.qd, qd)
    assert (sim.t, sim.steps) == (t, steps)
    # and the simulator still works
    sim.step(np.zeros(6))
    np.testing.assert_array_equal(sim.q, q)


def test_non_numeric_command_is_a_command_error(melfa: Robot) -> None:
    sim = velocity_sim(melfa)
    with pytest.raises(CommandError, match="command"):
        sim.step(["fast"] * 6)  # type: ignore[list-item]
    with pytest.raises(CommandError, match="command"):
        sim.step("fast")  # type: ignore[arg-type]
    assert sim.steps == 0


def test_command_error_is_a_config_error() -> None:
    assert issubclass(CommandError, ConfigError)


@pytest.mark.parametrize("dt", [0.0, -0.001, math.nan, math.inf])
def test_bad_dt(melfa: Robot, dt: float) -> None:
    with pytest.raises(ConfigError, match="dt"):
        velocity_sim(melfa, dt=dt)


def test_bad_on_collision(melfa: Robot) -> None:
    with pytest.raises(ConfigError, match="on_collision"):
        velocity_sim(melfa, on_collision="bounce")


def test_reset_outside_limits_raises_and_leaves_state(melfa: Robot) -> None:
    sim = velocity_sim(melfa)
    sim.reset(mid(melfa))
    sim.step(np.ones(6))
    q, qd, t, steps = sim.q.copy(), sim.qd.copy(), sim.t, sim.steps
    bad = mid(melfa)
    bad[2] = -0.01  # J3 lower limit is 0
    with pytest.raises(CommandError, match="J3"):
        sim.reset(bad)
    too_fast = 1.5 * melfa.limits.velocity
    with pytest.raises(CommandError, match="velocity limit"):
        sim.reset(mid(melfa), too_fast)
    for wrong in (np.zeros(5), [math.nan] * 6):
        with pytest.raises(CommandError, match="q"):
            sim.reset(wrong)
    with pytest.raises(CommandError, match="qd"):
        sim.reset(mid(melfa), np.zeros(4))
    np.testing.assert_array_equal(sim.q, q)
    np.testing.assert_array_equal(sim.qd, qd)
    assert (sim.t, sim.steps) == (t, steps)


def test_checker_for_another_robot(melfa: Robot, bookshelf_checker: CollisionChecker) -> None:
    assert bookshelf_checker.robot is not melfa
    with pytest.raises(ConfigError, match="another robot"):
        velocity_sim(melfa, bookshelf_checker)


def test_step_info_arrays_are_reused(melfa: Robot) -> None:
    """Documented: StepInfo holds views the next step overwrites (no per-step allocation)."""
    sim = velocity_sim(melfa)
    sim.reset(mid(melfa))
    first = sim.step(2 * melfa.limits.velocity)
    assert first.clipped.all()
    second = sim.step(np.zeros(6))
    assert second.clipped is first.clipped
    assert not first.clipped.any()


# ------------------------------------------------------------------------------- helpers


def first_contact(
    checker: CollisionChecker, q0: np.ndarray, q1: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The last free and the first colliding point (1 mrad apart) of the segment q0 -> q1."""
    pts = interpolate_segment(q0, q1, 0.001)
    status = np.array([checker.in_collision(p) for p in pts])
    assert not status[0] and status.any(), "the segment must start free and then collide"
    k = int(np.argmax(status))
    return pts[k - 1], pts[k]


def test_limit_reached_after_many_free_steps(melfa: Robot) -> None:
    """The step skips limit checks while no joint can reach a limit yet; the first step that
    would cross one must still be clamped and reported, exactly as a per-step check would."""
    sim = velocity_sim(melfa)
    lim = melfa.limits
    q0 = 0.5 * (lim.lower + lim.upper)
    sim.reset(q0)
    v = np.zeros(6)
    v[0] = lim.velocity[0]  # J1 at full speed towards its upper limit
    k_hit = int(np.ceil((lim.upper[0] - q0[0]) / (v[0] * sim.dt)))
    for k in range(1, k_hit + 5):
        info = sim.step(v)
        expect = min(q0[0] + k * v[0] * sim.dt, lim.upper[0])
        assert sim.q[0] == pytest.approx(expect, abs=1e-9)
        assert sim.q[0] <= lim.upper[0]
        assert info.limit_hit == (k >= k_hit), k
        assert bool(info.limit_joints[0]) == (k >= k_hit)
    # after a reset the count starts again
    sim.reset(q0)
    assert not sim.step(v).limit_hit
