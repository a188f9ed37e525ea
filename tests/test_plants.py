"""Tests for reftraj.plants and the plant choice of KinematicSim.

Every limit is checked on the discrete model the verifier uses: qd[k] = (q[k] - q[k-1]) / dt,
qdd[k] = (qd[k] - qd[k-1]) / dt, jerk[k] = (qdd[k] - qdd[k-1]) / dt, recomputed here from the
positions alone. Limit ratios may exceed 1 by rounding only (relative 1e-9).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from reftraj import _jit
from reftraj.control.player import TrajectoryPlayer
from reftraj.errors import CommandError, ConfigError
from reftraj.limits import Limits
from reftraj.planning.path import Path
from reftraj.plants import (
    LIMIT_MARGIN,
    AccelerationPlant,
    JerkPlant,
    VelocityPlant,
    _jerk_kernel,
    _python,
    make_plant,
)
from reftraj.robot import Robot
from reftraj.sim import DEFAULT_DT, DEFAULT_PLANT, PLANTS, KinematicSim
from reftraj.tasks import Task
from reftraj.timing.ruckig import TimingConfig, time_parameterize

RTOL = 1e-9  # rounding slack on every limit ratio


def mid(robot: Robot) -> np.ndarray:
    return (robot.limits.lower + robot.limits.upper) / 2


def run(sim: KinematicSim, commands: np.ndarray) -> dict[str, np.ndarray]:
    """Play ``commands`` (shape (K, nq)); the positions (K + 1 rows, the start first) and the
    finite differences recomputed from them, with the sim's own reports."""
    qs = [sim.q.copy()]
    qd0, qdd0 = sim.qd.copy(), sim.qdd.copy()
    qd_sim, qdd_sim, hits = [], [], []
    for cmd in commands:
        info = sim.step(cmd)
        qs.append(sim.q.copy())
        qd_sim.append(sim.qd.copy())
        qdd_sim.append(info.acceleration.copy())
        hits.append(info.limit_hit)
    q = np.array(qs)
    qd = np.vstack([qd0, np.diff(q, axis=0) / sim.dt])
    qdd = np.vstack([qdd0, np.diff(qd, axis=0) / sim.dt])
    jerk = np.diff(qdd, axis=0) / sim.dt
    return {
        "q": q,
        "qd": qd[1:],
        "qdd": qdd[1:],
        "jerk": jerk,
        "qd_sim": np.array(qd_sim),
        "qdd_sim": np.array(qdd_sim),
        "hits": np.array(hits),
    }


def random_commands(rng: np.random.Generator, lim: Limits, k: int, hold: int) -> np.ndarray:
    """``k`` commands up to 1.5x the speed limits, each held for ``hold`` steps on average
    (some exactly at +-v_max, some zero)."""
    out = np.empty((k, lim.n))
    cmd = np.zeros(lim.n)
    for i in range(k):
        if rng.random() < 1.0 / hold:
            kind = rng.integers(3)
            if kind == 0:
                cmd = rng.uniform(-1.5, 1.5, lim.n) * lim.velocity
            elif kind == 1:
                cmd = rng.choice([-1.0, 1.0], lim.n) * lim.velocity
            else:
                cmd = np.zeros(lim.n)
        out[i] = cmd
    return out


def assert_within(res: dict[str, np.ndarray], lim: Limits, plant: str) -> None:
    assert np.all(res["q"] >= lim.lower) and np.all(res["q"] <= lim.upper)
    assert np.all(np.abs(res["qd"]) <= lim.velocity * (1 + RTOL))
    np.testing.assert_allclose(res["qd_sim"], res["qd"], rtol=0, atol=1e-9)
    if plant in ("acceleration", "jerk"):
        assert np.all(np.abs(res["qdd"]) <= lim.acceleration * (1 + RTOL))
        assert not res["hits"].any()
    if plant == "jerk":
        assert np.all(np.abs(res["jerk"]) <= lim.jerk * (1 + RTOL))


# ---------------------------------------------------------------------------- the choice


def test_plant_names_and_default(melfa: Robot) -> None:
    assert PLANTS == ("velocity", "acceleration", "jerk")
    assert DEFAULT_PLANT == "acceleration"
    import reftraj.sim

    assert {"PLANTS", "DEFAULT_PLANT"} <= set(reftraj.sim.__all__)
    assert KinematicSim(melfa).plant == "acceleration"
    for name, cls in zip(PLANTS, (VelocityPlant, AccelerationPlant, JerkPlant), strict=True):
        sim = KinematicSim(melfa, plant=name)
        assert sim.plant == name and isinstance(sim.plant_model, cls)


@pytest.mark.parametrize("bad", ["servo", "Velocity", "", None, 3])
def test_unknown_plant_is_rejected(melfa: Robot, bad: object) -> None:
    with pytest.raises(ConfigError, match="'velocity', 'acceleration', 'jerk'") as exc:
        KinematicSim(melfa, plant=bad)  # type: ignore[arg-type]
    assert exc.value.input == "plant"
    with pytest.raises(ConfigError, match="plant"):
        make_plant(bad, melfa.limits, DEFAULT_DT)  # type: ignore[arg-type]


def test_reset_with_acceleration_and_qdd_view(melfa: Robot) -> None:
    lim = melfa.limits
    sim = KinematicSim(melfa, plant="jerk")
    qdd = 0.5 * lim.acceleration
    sim.reset(mid(melfa), 0.1 * lim.velocity, qdd)
    np.testing.assert_array_equal(sim.qdd, qdd)
    with pytest.raises(ValueError):
        sim.qdd[0] = 1.0  # read-only view
    with pytest.raises(CommandError, match="acceleration limit"):
        sim.reset(mid(melfa), None, 1.5 * lim.acceleration)
    with pytest.raises(CommandError, match="qdd"):
        sim.reset(mid(melfa), None, [math.nan] * 6)
    np.testing.assert_array_equal(sim.qdd, qdd)  # a failed reset changes nothing
    # the velocity plant takes any finite acceleration (it only reports it)
    vsim = KinematicSim(melfa, plant="velocity")
    vsim.reset(mid(melfa), None, 10 * lim.acceleration)
    np.testing.assert_array_equal(vsim.qdd, 10 * lim.acceleration)
    # the jerk plant continues from the given acceleration: the first step's acceleration
    # lies within j dt of it
    sim.reset(mid(melfa), np.zeros(6), qdd)
    info = sim.step(np.zeros(6))
    assert np.all(np.abs(info.acceleration - qdd) <= lim.jerk * sim.dt * (1 + RTOL))


@pytest.mark.parametrize("plant", ["velocity", "acceleration", "jerk"])
def test_bad_command_leaves_every_plant_untouched(melfa: Robot, plant: str) -> None:
    sim = KinematicSim(melfa, plant=plant)
    sim.reset(mid(melfa))
    for _ in range(3):
        sim.step(melfa.limits.velocity)
    before = (sim.q.copy(), sim.qd.copy(), sim.qdd.copy(), sim.steps)
    for bad in ([0, 0, math.nan, 0, 0, 0], [0, 0, 0, 0, 0, -math.inf]):
        with pytest.raises(CommandError, match="finite"):
            sim.step(bad)
    np.testing.assert_array_equal(sim.q, before[0])
    np.testing.assert_array_equal(sim.qd, before[1])
    np.testing.assert_array_equal(sim.qdd, before[2])
    assert sim.steps == before[3]
    # and it continues exactly as a twin that never saw the bad commands
    twin = KinematicSim(melfa, plant=plant)
    twin.reset(mid(melfa))
    for _ in range(4):
        twin.step(melfa.limits.velocity)
    sim.step(melfa.limits.velocity)
    np.testing.assert_array_equal(sim.q, twin.q)
    np.testing.assert_array_equal(sim.qdd, twin.qdd)


@pytest.mark.parametrize("profile", [None, "conservative"])
@pytest.mark.parametrize("plant", ["velocity", "acceleration", "jerk"])
def test_random_commands_keep_each_plants_constraint_set(plant: str, profile: str | None) -> None:
    """Random commands (beyond the speed limits, held or switching every step) from random
    reachable states: position and velocity limits on every plant, acceleration on the
    acceleration and jerk plants, jerk on the jerk plant, and the braking plants never clamp."""
    robot = Robot.load("melfa_rv4frl", limits_profile=profile)
    lim = robot.limits
    rng = np.random.default_rng(11)
    sim = KinematicSim(robot, plant=plant)
    sim.reset(robot.limits.lower + rng.uniform(0.1, 0.9, 6) * lim.range)
    res = run(sim, random_commands(rng, lim, 3000, 25))
    assert_within(res, lim, plant)
    res = run(sim, random_commands(rng, lim, 500, 1))  # a new command every step
    assert_within(res, lim, plant)
    if plant == "velocity":  # the paper's plant reaches the limits at speed
        assert res["hits"].any() or np.abs(res["qdd"]).max() > 10 * lim.acceleration.max()


# ---------------------------------------------------------------------- acceleration plant


@pytest.mark.parametrize("profile", [None, "conservative"])
def test_full_speed_from_rest_in_ceil_steps(kernels: str, profile: str | None) -> None:
    robot = Robot.load("melfa_rv4frl", limits_profile=profile)
    lim = robot.limits
    sim = KinematicSim(robot, plant="acceleration")
    for sign in (1.0, -1.0):
        sim.reset(mid(robot))
        n_steps = np.ceil(lim.velocity / (lim.acceleration * sim.dt)).astype(int)
        res = run(sim, np.tile(sign * 2.0 * lim.velocity, (int(n_steps.max()) + 3, 1)))
        for i in range(6):
            speed = sign * res["qd_sim"][:, i]
            first = int(np.argmax(speed >= lim.velocity[i])) + 1  # steps to reach it
            assert speed[first - 1] == lim.velocity[i]
            assert first == n_steps[i], (i, first, n_steps[i])
            assert np.all(speed[first - 1 :] == lim.velocity[i])  # and it stays there
        assert_within(res, lim, "acceleration")


def test_braking_before_position_limits(kernels: str, melfa: Robot) -> None:
    """Full-speed commands toward each limit from mid-range: the joint stops before the limit
    (within 1e-6 rad of it), never clamped, with |qdd| <= a_max all the way."""
    lim = melfa.limits
    sim = KinematicSim(melfa, plant="acceleration")
    for sign in (1.0, -1.0):
        sim.reset(mid(melfa))
        res = run(sim, np.tile(sign * lim.velocity, (500, 1)))
        assert_within(res, lim, "acceleration")
        assert not res["hits"].any()
        end = lim.upper if sign > 0 else lim.lower
        np.testing.assert_allclose(res["q"][-1], end, atol=1e-6)
        assert np.all(np.abs(res["q"][-1] - end) >= LIMIT_MARGIN * 0.5)
        np.testing.assert_allclose(res["qd"][-1], 0.0, atol=1e-9)
        # it moved at full speed before braking
        assert np.all(np.abs(res["qd_sim"]).max(axis=0) == lim.velocity)


def test_braking_cap_stays_feasible() -> None:
    """The proof in numbers: from a velocity at the cap, one step at that velocity and a
    decrement a dt leaves the next cap satisfied (random joints, distances and periods)."""
    rng = np.random.default_rng(0)
    a = rng.uniform(1.0, 500.0, 100_000)
    dt = rng.uniform(1e-4, 0.05, a.size)
    d = rng.uniform(0.0, 2.0, a.size) * rng.choice([1e-6, 1e-3, 1.0], a.size)

    def cap(dist: np.ndarray) -> np.ndarray:
        dist = np.maximum(dist, 0.0)
        return 2.0 * dist / (dt + np.sqrt(dt * dt + 2.0 * dist / a))

    v = cap(d)
    assert np.all(v * dt <= d * (1 + 1e-12))  # the step itself stays inside
    d_next = d - v * dt
    assert np.all(v - a * dt <= cap(d_next) + 1e-12 * (1.0 + v))
    # and the slack is a dt^2 / 2 in the stopping-distance bound
    lhs = d_next - (v - a * dt) * dt - (v - a * dt) ** 2 / (2 * a)
    np.testing.assert_allclose(lhs, a * dt * dt / 2, rtol=1e-6, atol=1e-12)


def test_every_reached_state_can_stop(kernels: str, melfa: Robot) -> None:
    """From states reached under random commands, full braking (command 0) and full speed into
    the nearer limit both stay inside the limits, unclamped, with |qdd| <= a_max."""
    lim = melfa.limits
    rng = np.random.default_rng(3)
    sim = KinematicSim(melfa, plant="acceleration")
    fork = KinematicSim(melfa, plant="acceleration")
    sim.reset(mid(melfa))
    res = run(sim, random_commands(rng, lim, 4000, 40))
    assert_within(res, lim, "acceleration")
    n_stop = int(np.ceil((lim.velocity / (lim.acceleration * sim.dt)).max())) + 1
    for k in rng.choice(4000, 30, replace=False):
        q, qd = res["q"][k + 1], res["qd_sim"][k]
        toward = np.where(lim.upper - q < q - lim.lower, 1.0, -1.0) * lim.velocity
        for cmd in (np.zeros(6), toward):
            fork.reset(q, qd)
            out = run(fork, np.tile(cmd, (n_stop if not cmd.any() else 300, 1)))
            assert_within(out, lim, "acceleration")
            if not cmd.any():
                np.testing.assert_array_equal(out["qd_sim"][-1], 0.0)


def test_state_that_cannot_stop_is_clamped_and_reported(kernels: str, melfa: Robot) -> None:
    lim = melfa.limits
    sim = KinematicSim(melfa, plant="acceleration")
    q = mid(melfa)
    q[0] = lim.upper[0] - 0.05  # 50 mrad before J1's limit at full speed: needs ~0.16 rad
    qd = np.zeros(6)
    qd[0] = lim.velocity[0]
    sim.reset(q, qd)
    hits = []
    for _ in range(10):
        info = sim.step(qd)
        hits.append(bool(info.limit_joints[0]))
        assert sim.q[0] <= lim.upper[0]
        if info.limit_hit:
            assert info.clipped[0] and info.limit_joints.sum() == 1
    assert any(hits)
    assert sim.q[0] == lim.upper[0] and sim.qd[0] == 0.0
    # the braking before the clamp used the full deceleration
    sim.reset(q, qd)
    info = sim.step(qd)
    assert info.acceleration[0] == pytest.approx(-lim.acceleration[0], rel=1e-12)


def test_acceleration_kernel_matches_numpy(melfa: Robot, monkeypatch: pytest.MonkeyPatch) -> None:
    """The compiled kernel and the numpy path give the same values on random states (near and
    at the limits, infeasible ones included) and random commands."""
    if not _jit.available():
        pytest.skip("numba is not installed")
    lim = melfa.limits
    plants = {}
    for mode in ("0", "1"):
        monkeypatch.setenv("REFTRAJ_NO_JIT", mode)
        plants[mode] = AccelerationPlant(lim, DEFAULT_DT)
    assert plants["0"]._jit and not plants["1"]._jit
    rng = np.random.default_rng(7)
    out = {
        m: [np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6, bool), np.zeros(6, bool)]
        for m in plants
    }
    for _ in range(3000):
        u = rng.choice([0.0, 1e-7, 1e-3, 0.05, 0.5], 6) * rng.random(6)
        q = np.where(rng.random(6) < 0.5, lim.lower + u, lim.upper - u)
        qd = rng.uniform(-1, 1, 6) * lim.velocity
        cmd = rng.uniform(-1.5, 1.5, 6) * lim.velocity
        cmd[rng.random(6) < 0.2] = 0.0
        for p in plants.values():
            p.reset(np.zeros(6))  # independent states: no continuity between the calls
        codes = {m: p.advance(q, qd, cmd, *out[m]) for m, p in plants.items()}
        assert codes["0"] == codes["1"]
        for a, b in zip(out["0"], out["1"], strict=True):
            np.testing.assert_array_equal(a, b)
    cmd[2] = math.nan
    assert plants["0"].advance(q, qd, cmd, *out["0"]) == -1
    assert plants["1"].advance(q, qd, cmd, *out["1"]) == -1
    # whole runs, with the numpy path's skipping of the braking caps far from the limits
    runs = {}
    for mode in ("0", "1"):
        monkeypatch.setenv("REFTRAJ_NO_JIT", mode)
        sim = KinematicSim(melfa, plant="acceleration")
        sim.reset(mid(melfa))
        runs[mode] = run(sim, random_commands(np.random.default_rng(8), lim, 3000, 60))
    for key in ("q", "qd_sim", "qdd_sim"):
        np.testing.assert_array_equal(runs["0"][key], runs["1"][key])
    assert not runs["1"]["hits"].any()


# ------------------------------------------------------------------------------ jerk plant


def test_jerk_plant_step_command_no_overshoot(melfa: Robot) -> None:
    lim = melfa.limits
    sim = KinematicSim(melfa, plant="jerk")
    for frac in (0.3, -0.6, 1.0, 2.0):
        sim.reset(mid(melfa))  # 40 steps end far enough from the position limits
        cmd = frac * lim.velocity
        target = np.clip(cmd, -lim.velocity, lim.velocity)
        res = run(sim, np.tile(cmd, (40, 1)))
        assert_within(res, lim, "jerk")
        s = np.sign(target)
        v = res["qd_sim"] * s
        # never past the command (but for rounding: 1e-9 rad/s), a monotone approach
        assert np.all(v <= np.abs(target) + 1e-9), frac
        assert np.all(np.diff(v, axis=0) >= -1e-9), frac
        np.testing.assert_array_equal(res["qd_sim"][-8:], np.tile(target, (8, 1)))
        # and reached within 2 s-worth of the minimal ramp time (bound: 2 sqrt(dv / j) + dv / a
        # + 3 steps)
        dv = np.abs(target)
        t_min = np.minimum(
            2 * np.sqrt(dv / lim.jerk), dv / lim.acceleration + lim.acceleration / lim.jerk
        )
        first = np.argmax(res["qd_sim"] * s >= np.abs(target), axis=0) + 1
        assert np.all(first * sim.dt <= t_min + 3 * sim.dt), (first * sim.dt, t_min)


@pytest.mark.parametrize("seed", [0, 1])
def test_jerk_plant_random_commands_within_all_limits(melfa: Robot, seed: int) -> None:
    lim = melfa.limits
    rng = np.random.default_rng(seed)
    sim = KinematicSim(melfa, plant="jerk")
    sim.reset(mid(melfa))
    res = run(sim, random_commands(rng, lim, 4000, 30 if seed else 3))
    assert_within(res, lim, "jerk")
    # it used the room it had: some joint came near each of its limits
    assert np.any(np.abs(res["jerk"]) > 0.99 * lim.jerk)
    assert np.any(np.abs(res["qdd"]) > 0.9 * lim.acceleration)


def test_jerk_plant_near_position_limits(melfa: Robot) -> None:
    """Full speed into each limit: braked in time, never clamped, jerk within its limit."""
    lim = melfa.limits
    sim = KinematicSim(melfa, plant="jerk")
    for sign in (1.0, -1.0):
        sim.reset(mid(melfa))
        res = run(sim, np.tile(sign * lim.velocity, (400, 1)))
        assert_within(res, lim, "jerk")
        end = lim.upper if sign > 0 else lim.lower
        np.testing.assert_allclose(res["q"][-1], end, atol=1e-3)
        np.testing.assert_allclose(res["qd"][-1], 0.0, atol=1e-6)


def test_jerk_kernel_matches_python(melfa: Robot) -> None:
    """The compiled jerk kernel and its plain-Python fallback agree step for step."""
    if not _jit.available():
        pytest.skip("numba is not installed")
    lim = melfa.limits
    rng = np.random.default_rng(5)
    cmds = random_commands(rng, lim, 150, 10)
    results = []
    for kernel in (_jerk_kernel, _python(_jerk_kernel)):
        plant = JerkPlant(lim, DEFAULT_DT)
        plant._kernel = kernel
        q, qd = mid(melfa) + 0.9 * (lim.upper - mid(melfa)), np.zeros(6)
        buf = [np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6, bool), np.zeros(6, bool)]
        rows = []
        for cmd in cmds:
            plant.advance(q, qd, cmd, *buf)
            q, qd = buf[0].copy(), buf[1].copy()
            rows.append(np.concatenate([q, qd, buf[2], buf[3], buf[4]]))
        results.append(np.array(rows))
    np.testing.assert_array_equal(results[0], results[1])


def test_blocked_step_restarts_the_jerk_plant_at_rest(bookshelf2: Task) -> None:
    from tests.test_sim import first_contact

    q_free, q_hit = first_contact(bookshelf2.checker, bookshelf2.start, bookshelf2.goal)
    sim = KinematicSim(bookshelf2.robot, bookshelf2.checker, on_collision="block", plant="jerk")
    v = (q_hit - q_free) / sim.dt
    sim.reset(q_free, v)
    info = sim.step(v)  # a_cmd = 0: applied exactly, into the collision
    assert info.blocked
    np.testing.assert_array_equal(sim.q, q_free)
    np.testing.assert_array_equal(sim.qd, 0.0)
    np.testing.assert_allclose(sim.qdd, -v / sim.dt)  # the stop, reported
    assert isinstance(sim.plant_model, JerkPlant)
    np.testing.assert_array_equal(sim.plant_model.acceleration, 0.0)
    # the next step starts from rest: within one jerk step of zero acceleration
    info = sim.step(-v)
    jd = bookshelf2.robot.limits.jerk * sim.dt
    assert np.all(np.abs(info.acceleration) <= jd * (1 + RTOL))
    assert np.any(np.abs(info.acceleration) > 0)


# ------------------------------------------------------------------------------- tracking


@pytest.mark.parametrize("plant", ["velocity", "acceleration", "jerk"])
@pytest.mark.parametrize("mode", ["stop", "blend"])
def test_feasible_trajectory_is_tracked_exactly(bookshelf2: Task, plant: str, mode: str) -> None:
    """A Ruckig time-parameterization of a short path, played by TrajectoryPlayer through the
    sim's step: every position to 1e-9 rad, on every plant."""
    robot = bookshelf2.robot
    lim = robot.limits
    start = bookshelf2.start
    a = start + np.array([0.4, -0.2, 0.3, 0.6, -0.5, 0.8])
    b = a + np.array([-0.3, 0.25, -0.2, 0.5, 0.4, -0.6])
    path = Path(np.array([start, a, b]))
    traj = time_parameterize(path, lim, TimingConfig(mode=mode)).trajectory
    player = TrajectoryPlayer(traj)
    player.reset(bookshelf2)
    sim = KinematicSim(robot, None, plant=plant)
    sim.reset(traj.q[0])
    qs = [sim.q.copy()]
    clipped = 0
    for _ in range(len(traj) + 5):
        info = sim.step(player.act(sim.q, sim.qd))
        clipped += int(info.clipped.any())
        qs.append(sim.q.copy())
    q = np.array(qs)
    np.testing.assert_allclose(q[: len(traj)], traj.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(q[len(traj) :] - traj.q[-1], 0.0, rtol=0, atol=1e-9)
    assert clipped <= 2, clipped  # at most rounding at a limit
