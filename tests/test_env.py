"""ReachEnv, its reward terms, curriculum and Gymnasium registration."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import reftraj  # noqa: F401  (registers the environments)
from reftraj import (
    CheckpointError,
    CommandError,
    ConfigError,
    ReftrajError,
    UnknownNameError,
    _jit,
    make_task,
)
from reftraj.env import (
    Curriculum,
    CurriculumConfig,
    EnvConfig,
    PathProgress,
    ReachEnv,
    RewardWeights,
    make_env,
    reward_terms,
    step_measures,
)
from reftraj.planning.path import Path

# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def task():
    return make_task("bookshelf-1")  # its straight start-goal line is collision-free


@pytest.fixture(scope="module")
def line(task):
    return Path(np.array([task.start, task.goal]))


def _env(task, line, **kw):
    return ReachEnv(task, line, EnvConfig(**kw))


def _curriculum_at(goals, config=None):
    c = Curriculum(config)
    c.load_state_dict({"goals_reached": goals})
    return c


# ----------------------------------------------------------------------------- reward terms


def test_reward_terms_weighting_by_hand():
    w = RewardWeights(
        w1=-1.0, w2=5.0, w3=-3.0, w4=-2.0, w5=-0.01, w6=-0.5, w7=-4.0, w8=0.25, w9=-0.02
    )
    t = reward_terms(
        w,
        goal_distance=0.8,
        reached=True,
        collision=True,
        limit_hit=False,
        acceleration_norm=100.0,
        acceleration_squared=10.0,
        path_distance=0.1,
        progress=3,
    )
    assert t.goal_distance == pytest.approx(-0.8)
    assert t.goal == 5.0 and t.collision == -3.0 and t.angle_limit == 0.0
    assert t.acceleration == pytest.approx(-1.0) and t.step == -0.5
    assert t.path_distance == pytest.approx(-0.4) and t.progress == pytest.approx(0.75)
    assert t.acceleration_squared == pytest.approx(-0.2)
    assert t.total == pytest.approx(-0.8 + 5 - 3 - 1 - 0.5 - 0.4 + 0.75 - 0.2)
    # the curriculum's weight replaces w3
    t0 = reward_terms(
        w,
        goal_distance=0,
        reached=False,
        collision=True,
        limit_hit=True,
        acceleration_norm=0,
        acceleration_squared=0,
        path_distance=0,
        progress=0,
        collision_weight=0.0,
    )
    assert t0.collision == 0.0 and t0.angle_limit == -2.0
    assert set(t.as_dict()) == {
        "r_goal_distance",
        "r_goal",
        "r_collision",
        "r_angle_limit",
        "r_acceleration",
        "r_step",
        "r_path_distance",
        "r_progress",
        "r_acceleration_squared",
    }


@pytest.mark.parametrize(
    "name,value",
    [
        ("w1", 1.0),
        ("w2", -1.0),
        ("w3", 0.5),
        ("w8", -0.1),
        ("w9", 0.1),
        ("w5", math.nan),
        ("path_step", 0.0),
    ],
)
def test_reward_weight_signs_validated(name, value):
    with pytest.raises(ConfigError, match=name):
        RewardWeights(**{name: value})


def test_path_progress_by_hand(kernels):
    """2-joint reference along x from (0,0) to (1,0), divided every 0.25 rad."""
    ref = Path(np.array([[0.0, 0.0], [1.0, 0.0]]))
    pp = PathProgress(ref, step=0.25, max_step_length=0.2)
    np.testing.assert_allclose(pp.points[:, 0], [0, 0.25, 0.5, 0.75, 1.0])
    assert pp.nearest(np.array([0.3, 0.5])) == 1
    # a step from (0.5, 0.1) to (0.6, 0.3): farthest point (0.6, 0.3) is 0.3/0.15 from p'_2/p'_3
    d, nni = pp.step_distance(np.array([0.5, 0.1]), np.array([0.6, 0.3]))
    expect = max(
        min(math.hypot(x - p, y) for p in (0, 0.25, 0.5, 0.75, 1.0))
        for x, y in zip(np.linspace(0.5, 0.6, 11), np.linspace(0.1, 0.3, 11), strict=True)
    )
    assert d == pytest.approx(expect, abs=1e-12)
    assert nni == 2  # (0.6, 0.3): 0.316 to p'_2 (0.5), 0.335 to p'_3 (0.75)


def test_env_reward_matches_terms(task, line, kernels):
    env = _env(task, line, p_reset=0.0, reward=RewardWeights(w9=-1e-3))
    env.reset(seed=0)  # no options: the curriculum's final values (w9 in full)
    q0 = env.sim.q.copy()
    a = np.full(6, 0.3, dtype=np.float32)
    _, r, _, _, info = env.step(a)
    q1 = env.sim.q.copy()
    w = env.config.reward
    d_goal = np.linalg.norm(q1 - task.goal)
    acc = np.linalg.norm((q1 - q0) / env.config.dt / env.config.dt)
    pts = env.reference().resample(w.path_step).waypoints
    seg = q0 + np.linspace(0, 1, 200)[:, None] * (q1 - q0)
    d_path = max(np.min(np.linalg.norm(pts - p, axis=1)) for p in seg)
    assert info["r_goal_distance"] == pytest.approx(w.w1 * d_goal)
    assert info["r_acceleration"] == pytest.approx(w.w5 * acc, rel=1e-9)
    acc_rel = (q1 - q0) / env.config.dt / env.config.dt / task.robot.limits.acceleration
    assert info["r_acceleration_squared"] == pytest.approx(w.w9 * np.sum(acc_rel**2), rel=1e-9)
    assert r == pytest.approx(sum(v for k, v in info.items() if k.startswith("r_")), rel=1e-12)
    assert info["path_distance"] == pytest.approx(d_path, abs=2e-3)  # env divides the step coarser
    assert info["r_collision"] == 0.0 and info["r_goal"] == 0.0 and info["r_step"] == w.w6
    assert r == pytest.approx(sum(v for k, v in info.items() if k.startswith("r_")))


def test_path_progress_distance_to_go_by_hand():
    """An L-shaped reference (0,0) -> (1,0) -> (1,1): 2 rad long, divided every 0.25 rad."""
    ref = Path(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))
    pp = PathProgress(ref, step=0.25, max_step_length=0.2)
    assert pp.remaining[0] == pytest.approx(2.0) and pp.remaining[-1] == 0.0
    np.testing.assert_allclose(np.diff(pp.remaining), -0.25)
    q = np.array([0.5, 0.3])  # nearest point (0.5, 0): 0.3 off the path, 1.5 along it to go
    nni = pp.nearest(q)
    assert pp.to_go(q, nni) == pytest.approx(0.3 + 1.5)
    # the joint distance to the goal (1, 1) is shorter: it cuts the corner
    assert float(np.linalg.norm(q - [1.0, 1.0])) < pp.to_go(q, nni)


def test_goal_distance_along_the_reference_in_the_env(task, kernels):
    # a reference that leaves the straight line: start -> a detour point -> goal
    detour = 0.5 * (task.start + task.goal) + np.array([0.4, 0.0, 0.0, 0.0, 0.0, 0.0])
    ref = Path(np.array([task.start, detour, task.goal]))
    a = np.full(6, 0.3, dtype=np.float32)
    out = {}
    for gd in ("joint", "reference"):
        env = ReachEnv(task, ref, EnvConfig(p_reset=0.0, reward=RewardWeights(goal_distance=gd)))
        env.reset(seed=0)
        info = env.step(a)[4]
        out[gd] = (info, env.sim.q.copy(), env)
    (ij, q, _), (ir, q2, env) = out["joint"], out["reference"]
    np.testing.assert_array_equal(q, q2)  # the same motion; only w1's distance differs
    w1 = env.config.reward.w1
    assert ij["r_goal_distance"] == pytest.approx(w1 * np.linalg.norm(q - task.goal))
    pp = PathProgress(env.reference(), env.config.reward.path_step, 1.0)
    assert ir["r_goal_distance"] == pytest.approx(w1 * pp.to_go(q, pp.nearest(q)), rel=1e-9)
    assert ir["r_goal_distance"] < ij["r_goal_distance"]  # the detour is longer than the line
    # what is reported and what reaches the goal stay joint distances
    assert ir["goal_distance"] == ij["goal_distance"]
    for key in ("r_path_distance", "r_progress", "r_step", "r_acceleration"):
        assert ir[key] == ij[key]


def test_goal_distance_along_the_reference_needs_no_reference_terms(task, line):
    # the no-reference ablation's weights (w7 = w8 = 0) with the distance along the reference
    w = RewardWeights(w7=0.0, w8=0.0, goal_distance="reference")
    assert not w.uses_reference and w.needs_reference
    env = ReachEnv(task, line, EnvConfig(p_reset=0.0, reward=w))
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
    # on a straight reference the distance to go is the joint distance (to the subdivision)
    assert info["r_goal_distance"] == pytest.approx(w.w1 * info["goal_distance"], abs=1e-9)
    assert info["r_path_distance"] == 0.0 and info["r_progress"] == 0.0


def test_goal_distance_name_is_checked():
    with pytest.raises(UnknownNameError, match=r"goal_distance 'euclid'.*joint, reference"):
        RewardWeights(goal_distance="euclid")


def test_kernels_match_numpy(task, monkeypatch):
    """The compiled step measures give the numpy values on random steps near a real reference."""
    if not _jit.available():
        pytest.skip("numba is not installed")
    from reftraj.planning.reference import plan_reference

    ref = plan_reference(task, np.random.default_rng(0)).path
    vmax = task.robot.limits.velocity
    progs = {}
    for mode in ("jit", "numpy"):
        monkeypatch.setenv("REFTRAJ_NO_JIT", "0" if mode == "jit" else "1")
        progs[mode] = PathProgress(ref, 0.02, float(np.linalg.norm(vmax)) * 0.0035)
    assert progs["jit"]._jit and not progs["numpy"]._jit
    rng = np.random.default_rng(1)
    inv_amax = 1.0 / task.robot.limits.acceleration
    ties = 0
    for _ in range(500):
        q0 = (
            ref.waypoints[0]
            + rng.normal(0.0, 0.5, 6)
            + rng.uniform(0, 1) * (ref.waypoints[-1] - ref.waypoints[0])
        )
        q1 = q0 + rng.uniform(-1, 1, 6) * vmax * 0.0035
        acc = rng.normal(0.0, 500.0, 6)
        a = step_measures(progs["jit"], q0, q1, task.goal, acc, inv_amax)
        b = step_measures(progs["numpy"], q0, q1, task.goal, acc, inv_amax)
        np.testing.assert_allclose(a[:4], b[:4], rtol=1e-9, atol=1e-9)
        if a[4] != b[4]:  # only where two reference points are equally near
            pts = progs["numpy"].points
            d = np.linalg.norm(pts - q1, axis=1)
            assert d[a[4]] == pytest.approx(d[b[4]], abs=1e-9)
            ties += 1
        assert progs["jit"].step_distance(q0, q1)[0] == pytest.approx(a[3], abs=1e-12)
    assert ties < 5
    # without a reference: no path distance, NNI -1
    for mode in ("0", "1"):
        monkeypatch.setenv("REFTRAJ_NO_JIT", mode)
        m = step_measures(None, q0, q1, task.goal, acc, inv_amax)
        assert m[3] == 0.0 and m[4] == -1
        assert m[0] == pytest.approx(np.linalg.norm(q1 - task.goal))
        assert m[2] == pytest.approx(np.sum((acc * inv_amax) ** 2))


def test_episode_same_with_and_without_kernels(task, line, monkeypatch):
    if not _jit.available():
        pytest.skip("numba is not installed")
    out = {}
    for mode in ("0", "1"):
        monkeypatch.setenv("REFTRAJ_NO_JIT", mode)
        env = _env(task, line, reward=RewardWeights(w9=-1e-3))
        env.reset(seed=3, options=_curriculum_at(250).options(env.config.reward))
        rng = np.random.default_rng(2)
        rewards = []
        for _ in range(120):
            _, r, te, tr, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
            rewards.append((r, info["progress"], info["path_distance"]))
            if te or tr:
                break
        out[mode] = np.array(rewards)
    np.testing.assert_allclose(out["0"], out["1"], rtol=1e-9, atol=1e-9)


# ----------------------------------------------------------------------------- curriculum


@pytest.mark.parametrize(
    "goals,radius,penalty,smoothing",
    [
        (0, 0.52, 0.0, 0.0),
        (50, 0.39, 0.0, 0.0),
        (100, 0.26, 0.0, 0.0),
        (150, 0.26, -5.0, 0.0),
        (200, 0.26, -10.0, 0.0),
        (250, 0.26, -10.0, 0.5),
        (300, 0.26, -10.0, 1.0),
        (400, 0.26, -10.0, 1.0),
    ],
)
def test_curriculum_schedule(goals, radius, penalty, smoothing):
    c = Curriculum()
    for _ in range(goals):
        c.record_goal()
    assert c.goal_radius() == pytest.approx(radius)
    assert c.collision_penalty() == pytest.approx(penalty)
    assert c.smoothing_scale() == pytest.approx(smoothing)
    assert c.finished == (goals >= 300)
    # without the smoothing phase the paper's schedule ends at 200 goals
    c0 = Curriculum(CurriculumConfig(smoothing_goals=0))
    c0.load_state_dict({"goals_reached": goals})
    assert c0.finished == (goals >= 200)
    assert c0.smoothing_scale() == (1.0 if goals >= 200 else 0.0)


def test_env_scales_w9_with_the_curriculum(task, line):
    env = _env(task, line, p_reset=0.0, reward=RewardWeights(w9=-1e-3))
    for goals, scale in ((0, 0.0), (250, 0.5), (300, 1.0)):
        env.reset(seed=0, options=_curriculum_at(goals).options(env.config.reward))
        q0 = env.sim.q.copy()
        _, _, _, _, info = env.step(np.full(6, 0.5, dtype=np.float32))
        rel = (env.sim.q - q0) / env.config.dt**2 / task.robot.limits.acceleration
        expect = -1e-3 * scale * np.sum(rel**2)
        assert info["r_acceleration_squared"] == pytest.approx(expect, rel=1e-9, abs=1e-15)
    # evaluation (training=False) uses the full weight whatever the count, as the env does
    # without options
    w = RewardWeights(w9=-1e-3)
    assert _curriculum_at(0).options(w, training=False) == {
        "goal_radius": 0.26,
        "collision_weight": -10.0,
        "acceleration_weight": -1e-3,
    }
    ev = _env(task, line, p_reset=0.0, reward=w)
    ev.reset(seed=0)
    assert (ev.goal_radius, ev.collision_weight, ev.acceleration_weight) == (0.26, -10.0, -1e-3)
    _, _, _, _, info = ev.step(np.full(6, 0.5, dtype=np.float32))
    assert info["r_acceleration_squared"] < 0.0
    # no curriculum: the reward's own w3
    off = Curriculum(CurriculumConfig(enabled=False))
    assert off.options(RewardWeights(w3=-4.0))["collision_weight"] == -4.0


def test_curriculum_disabled_and_state():
    c = Curriculum(CurriculumConfig(enabled=False))
    assert c.goal_radius() == 0.26 and c.collision_penalty() == -10.0
    c2 = Curriculum()
    c2.load_state_dict({"goals_reached": 120})
    assert c2.collision_penalty() == pytest.approx(-2.0)
    assert c2.state_dict() == {"goals_reached": 120}
    with pytest.raises(CheckpointError):
        c2.load_state_dict({"goals": 3})
    with pytest.raises(ConfigError):
        CurriculumConfig(radius_goals=100, penalty_end_goals=50)
    with pytest.raises(ConfigError, match="smoothing_goals"):
        CurriculumConfig(smoothing_goals=-1)


def test_env_is_episode_stateless(task, line):
    """A goal reached changes nothing in the next episode (the curriculum is the training
    loop's): after any episodes, the same seed and options give a fresh env's episode."""
    opts = {**_curriculum_at(0).options(RewardWeights()), "from_reference": False}

    def episode(env, seed):
        obs, _ = env.reset(seed=seed, options=opts)
        out = [obs, [env.goal_radius, env.collision_weight]]
        for _ in range(5):
            obs, r, *_ = env.step(np.full(6, 0.2, dtype=np.float32))
            out.append(np.append(obs, r))
        return np.concatenate(out)

    env = _env(task, line, p_reset=0.0)
    first = episode(env, 1)
    for _ in range(3):  # start right next to the goal: the first step reaches it
        env.reset(options={**opts, "start": task.goal + 0.01})
        _, _r, term, trunc, info = env.step(np.zeros(6, dtype=np.float32))
        assert term and not trunc and info["reached"] and info["r_goal"] == env.config.reward.w2
        assert np.array_equal(info["episode_path"].waypoints, env.episode_path().waypoints)
    np.testing.assert_array_equal(episode(env, 1), first)
    np.testing.assert_array_equal(episode(_env(task, line, p_reset=0.0), 1), first)
    assert not hasattr(env, "curriculum") and not hasattr(env, "set_reference")


def test_reset_options_of_the_training_loop(task, line):
    """goal_radius, the weights, reference_point and reference apply to one episode."""
    env = _env(task, line, p_reset=1.0)
    mid = 0.5 * (task.start + task.goal)
    bent = env.prepare_reference(Path(np.array([task.start, mid + 0.05, task.goal - 0.1])))
    np.testing.assert_array_equal(bent.end, task.goal)  # the goal appended
    env.reset(seed=0, options={"reference": bent, "reference_point": 0.0, "goal_radius": 0.3})
    assert env.reference().distance(env.sim.q) < 1e-9  # the first point outside the goal ball
    np.testing.assert_array_equal(env.sim.q, task.start)
    env.reset(seed=0, options={"reference": bent, "reference_point": 0.99, "goal_radius": 0.3})
    assert bent.distance(env.sim.q) < 1e-9 and env.reference().distance(env.sim.q) > 1e-3
    assert 0.3 < np.linalg.norm(env.sim.q - task.goal) < 0.5
    env.reset(seed=0, options={"collision_weight": -2.5, "acceleration_weight": -1e-3})
    assert (env.collision_weight, env.acceleration_weight, env.goal_radius) == (-2.5, -1e-3, 0.26)
    env.reset(seed=0)  # nothing carried over: the defaults again
    assert (env.collision_weight, env.acceleration_weight) == (-10.0, 0.0)
    np.testing.assert_array_equal(env.reference().waypoints, line.waypoints)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("goal_radius", 0.0, "goal_radius.*> 0"),
        ("goal_radius", float("nan"), "goal_radius"),
        ("goal_radius", True, "goal_radius"),
        ("collision_weight", 1.0, "collision_weight.*<= 0"),
        ("acceleration_weight", "-1", "acceleration_weight"),
        ("reference_point", 1.0, r"reference_point.*\[0, 1\)"),
        ("reference_point", -0.1, "reference_point"),
        ("reference", "path", "reference.*Path"),
        ("reference", "far", "reference.*ends"),
    ],
)
def test_bad_reset_options_change_nothing(task, line, key, value, match):
    env = _env(task, line)
    env.reset(seed=0)
    env.step(np.full(6, 0.3, dtype=np.float32))
    if value == "far":
        value = Path(np.array([task.start, task.start + 0.1]))
    before = (env.np_random.bit_generator.state, env.sim.q.copy(), env.episode_steps)
    before_radius = env.goal_radius
    with pytest.raises(ConfigError, match=match) as info:
        env.reset(options={key: value})
    assert info.value.input.endswith(key) or key in str(info.value.input)
    assert env.np_random.bit_generator.state == before[0]
    np.testing.assert_array_equal(env.sim.q, before[1])
    assert env.episode_steps == before[2] and env.goal_radius == before_radius


# ----------------------------------------------------------------------------- resets


def test_reset_to_reference_frequency(task, line):
    env = _env(task, line, p_reset=0.3)
    n = 2000
    hits = 0
    for k in range(n):
        _, info = env.reset(seed=k)
        hits += info["from_reference"]
        if info["from_reference"]:
            assert env.reference().distance(env.sim.q) < 1e-9
            assert np.linalg.norm(env.sim.q - task.goal) > env.goal_radius
        else:
            np.testing.assert_array_equal(env.sim.q, task.start)
    # binomial(2000, 0.3): sd ~ 0.0102; 4 sd
    assert abs(hits / n - 0.3) < 0.041


def test_same_seed_same_episode(task, line):
    def run(seed):
        env = _env(task, line)
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = [obs]
        for _ in range(50):
            obs, r, *_ = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
            out.append(np.append(obs, r))
        return np.concatenate(out)

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.array_equal(run(3), run(4))


def test_truncation_at_300_steps(task, line):
    env = _env(task, line, p_reset=0.0)
    env.reset(seed=0)
    for k in range(1, 301):
        _, _, term, trunc, _ = env.step(np.zeros(6, dtype=np.float32))
        assert not term
        assert trunc == (k == 300)
    assert env.episode_steps == 300 and len(env.episode_path()) == 301


def test_observation_normalised(task, line):
    env = _env(task, line)
    obs, _ = env.reset(seed=0, options={"from_reference": False})
    np.testing.assert_allclose(obs[:6], env.normalize_q(task.start), atol=1e-6)
    obs, *_ = env.step(np.ones(6, dtype=np.float32))
    # the acceleration plant (default): one step gains a_max dt of speed
    lim = task.robot.limits
    np.testing.assert_allclose(obs[6:], lim.acceleration * env.sim.dt / lim.velocity, atol=1e-6)
    assert env.observation_space.contains(obs)
    paper = ReachEnv(task, line, EnvConfig(plant="velocity"))
    paper.reset(seed=0, options={"from_reference": False})
    obs, *_ = paper.step(np.ones(6, dtype=np.float32))
    np.testing.assert_allclose(obs[6:], 1.0, atol=1e-6)  # full speed on every joint at once


def test_plants_and_their_observations(task, line):
    assert ReachEnv(task, line).sim.plant == "acceleration"
    jerk = ReachEnv(task, line, EnvConfig(plant="jerk"))
    assert jerk.observes_acceleration and jerk.observation_space.shape == (18,)
    jerk.reset(seed=0, options={"from_reference": False})
    obs, *_ = jerk.step(np.ones(6, dtype=np.float32))
    np.testing.assert_allclose(obs[12:], jerk.sim.qdd / task.robot.limits.acceleration, atol=1e-6)
    assert np.all(obs[12:] > 0)
    gc = ReachEnv(task, line, EnvConfig(plant="jerk", goal_conditioned=True))
    obs, _ = gc.reset(seed=0)
    np.testing.assert_allclose(obs[18:], gc.normalize_q(gc.goal), atol=1e-6)
    with pytest.raises(ReftrajError, match="plant"):
        EnvConfig(plant="torque")


def test_arrival_speed_option(task, line):
    """With arrival_speed the goal ball counts only at low speed: full speed through it does
    not terminate the episode; without the option it does."""
    with pytest.raises(ReftrajError, match="arrival_speed"):
        EnvConfig(arrival_speed=0.0)
    start = task.goal - 0.1 * (task.goal - task.start) / np.linalg.norm(task.goal - task.start)
    for arrival, expect in ((None, True), (0.05, False)):
        env = ReachEnv(task, line, EnvConfig(plant="velocity", arrival_speed=arrival))
        env.reset(seed=0, options={"start": start})
        a = np.sign(task.goal - start).astype(np.float32)
        _, _, term, _, info = env.step(a)
        assert info["goal_distance"] <= env.goal_radius and term is expect


def test_collision_reported_not_terminal(task, line):
    """The straight line of bookshelf-2 crosses a shelf: the episode goes on, marked."""
    t2 = make_task("bookshelf-2")
    env = ReachEnv(t2, Path(np.array([t2.start, t2.goal])), EnvConfig(p_reset=0.0))
    env.reset(seed=0)  # the final collision weight
    a = (t2.goal - t2.start) / t2.robot.limits.velocity  # along the straight line
    a /= np.abs(a).max()
    a = (a * 0.3).astype(np.float32)
    collided = False
    for _ in range(300):
        _, _, term, trunc, info = env.step(a)
        if info["collision"]:
            collided = True
            assert info["r_collision"] == -10.0
        if term or trunc:
            break
    assert collided and env.episode_collision
    assert not info["is_success"]


def test_prepare_reference_and_goal_conditioning(task, line):
    env = _env(task, line)
    env.reset(seed=0)
    for _ in range(30):
        env.step(np.full(6, 0.1, dtype=np.float32))
    with pytest.raises(ConfigError, match="ends"):
        env.prepare_reference(env.episode_path())  # nowhere near the goal
    with pytest.raises(ConfigError, match="ends"):
        env.reset(options={"reference": env.episode_path()})
    mid = 0.5 * (task.start + task.goal)
    ref = env.prepare_reference(Path(np.array([task.start, mid, task.goal - 0.1])))
    np.testing.assert_array_equal(ref.end, task.goal)  # goal appended
    np.testing.assert_array_equal(env.reference().waypoints, line.waypoints)  # unchanged
    g2 = task.goal + 0.05
    genv = ReachEnv(
        task,
        config=EnvConfig(goal_conditioned=True),
        goals=[(task.goal, line), (g2, Path(np.array([task.start, g2])))],
    )
    assert genv.observation_space.shape == (18,)
    seen = set()
    for s in range(20):
        obs, info = genv.reset(seed=s)
        seen.add(info["goal_index"])
        np.testing.assert_allclose(obs[12:], genv.normalize_q(genv.goal), atol=1e-6)
    assert seen == {0, 1}
    obs, info = genv.reset(seed=0, options={"goal_index": 1})
    np.testing.assert_array_equal(genv.goal, g2)
    with pytest.raises(ConfigError, match=r"needs options\['goal_index'\]"):
        genv.reset(options={"reference": line})


# ----------------------------------------------------------------------------- bad input


def test_bad_inputs(task, line):
    env = _env(task, line)
    env.reset(seed=0)
    q, _qd = env.sim.state()
    for bad in (np.zeros(5), np.array([np.nan, 0, 0, 0, 0, 0]), np.full(6, np.inf)):
        with pytest.raises(CommandError, match="action"):
            env.step(bad)
    np.testing.assert_array_equal(env.sim.q, q)
    assert env.episode_steps == 0
    off = Path(np.array([task.start + 0.2, task.goal]))
    with pytest.raises(ConfigError, match="starts"):
        ReachEnv(task, off)
    with pytest.raises(ConfigError, match="ends"):
        ReachEnv(task, Path(np.array([task.start, task.start + 0.1])))
    with pytest.raises(ConfigError, match="reference"):
        ReachEnv(task)
    with pytest.raises(ConfigError, match="p_reset"):
        EnvConfig(p_reset=1.5)
    with pytest.raises(ConfigError, match="max_steps"):
        EnvConfig(max_steps=0)
    with pytest.raises(UnknownNameError, match="BookShelf-1-v0"):
        make_env("reftraj/BookShelf-9-v0")
    with pytest.raises(ConfigError, match="goal_index"):
        env.reset(options={"goal_index": 3})


# ----------------------------------------------------------------------------- gymnasium


def test_check_env(task, line):
    check_env(_env(task, line), skip_render_check=True)


def test_gymnasium_make_and_vector():
    env = gym.make("reftraj/BookShelf-1-v0")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (12,)
    check_env(env.unwrapped, skip_render_check=True)
    venv = gym.make_vec("reftraj/BookShelf-1-v0", num_envs=2, vectorization_mode="sync")
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, 12)
    obs, r, term, _trunc, _info = venv.step(np.zeros((2, 6), dtype=np.float32))
    assert r.shape == (2,) and term.shape == (2,)
    venv.close()


def test_registered_ids_truncate_by_time_limit():
    """spec.max_episode_steps is set (it was None): gymnasium.make wraps a TimeLimit, which
    truncates; max_episode_steps shortens the episode."""
    env = gym.make("reftraj/BookShelf-1-v0")
    assert env.spec is not None and env.spec.max_episode_steps == 300
    assert gym.spec("reftraj/BookShelfGoals-v0").max_episode_steps == 300
    short = gym.make("reftraj/BookShelf-1-v0", max_episode_steps=4, p_reset=0.0)
    assert isinstance(short, gym.wrappers.TimeLimit) or "TimeLimit" in str(short)
    short.reset(seed=0)
    ends = [short.step(np.zeros(6, dtype=np.float32))[3] for _ in range(4)]
    assert ends == [False, False, False, True]
    assert short.unwrapped.episode_steps == 4  # the env's own limit (300) not reached


def test_every_registered_id_makes():
    for env_id in ["reftraj/OpenComputer-v0", *[f"reftraj/BookShelf-{k}-v0" for k in (2, 6)]]:
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(env.action_space.sample())


def test_goal_env():
    env = gym.make("reftraj/BookShelfGoals-v0", n_goals=3)
    obs, _info = env.reset(seed=1)
    assert obs.shape == (18,) and len(env.unwrapped.goals) == 3


# ----------------------------------------------------------------------------- dict observations


@pytest.mark.filterwarnings("ignore:.*different from the unwrapped")
def test_goal_dict_wrapper_api_and_reward(task, line):
    from reftraj.env import GoalDictWrapper

    env = GoalDictWrapper(_env(task, line, p_reset=0.0))
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    assert obs["observation"].shape == (12,) and obs["desired_goal"].shape == (6,)
    rng = np.random.default_rng(0)
    ags, dgs, infos, rewards = [], [], [], []
    for _ in range(40):
        obs, r, te, tr, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        ags.append(obs["achieved_goal"])
        dgs.append(obs["desired_goal"])
        infos.append(info)
        rewards.append(r)
        # one step: the env's own reward back (float32 observations: ~1e-6)
        assert env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info) == (
            pytest.approx(r, abs=1e-5)
        )
        if te or tr:
            break
    ag, dg = np.array(ags), np.array(dgs)
    batch = env.compute_reward(ag, dg, np.array(infos, dtype=object))
    np.testing.assert_allclose(batch, rewards, atol=1e-5)
    # relabelled to the achieved configuration: distance 0, goal bonus, the rest unchanged
    relabel = env.compute_reward(ag, ag, infos)
    w = env.unwrapped.config.reward
    expect = np.array([i["r_goal_free"] for i in infos]) + w.w2
    np.testing.assert_allclose(relabel, expect, rtol=1e-12)


def test_goal_dict_wrapper_bad_input(task, line):
    from reftraj.env import GoalDictWrapper

    with pytest.raises(ConfigError, match="ReachEnv"):
        GoalDictWrapper(gym.make("CartPole-v1"))
    env = GoalDictWrapper(_env(task, line))
    env.reset(seed=0)
    obs, _, _, _, info = env.step(np.zeros(6, dtype=np.float32))
    with pytest.raises(ConfigError, match="shape"):
        env.compute_reward(obs["achieved_goal"], obs["desired_goal"][:3], info)
    with pytest.raises(ConfigError, match="r_goal_free"):
        env.compute_reward(obs["achieved_goal"], obs["desired_goal"], {"r_goal": 0.0})
    with pytest.raises(ConfigError, match="2 dicts"):
        env.compute_reward(np.zeros((2, 6)), np.zeros((2, 6)), [info])


def test_one_codec_for_env_policy_and_goal_dict(task, line):
    """The env, Policy (rebuilding observations outside the env) and GoalDictWrapper scale by
    the one ObservationCodec: the same observations, bit for bit."""
    from reftraj.env import GoalDictWrapper
    from reftraj.learners import Policy

    rng = np.random.default_rng(0)
    for plant in ("acceleration", "jerk"):
        env = ReachEnv(task, line, EnvConfig(plant=plant, goal_conditioned=True, p_reset=0.0))
        pol = Policy(
            lambda o: np.zeros(6, dtype=np.float32),
            goal_conditioned=True,
            observe_acceleration=plant == "jerk",
            dt=env.config.dt,
            plant=plant,
        )
        pol.reset(task)
        wrapped = GoalDictWrapper(env)
        d, _ = wrapped.reset(seed=0)
        obs = env._observe()
        np.testing.assert_array_equal(pol.observation(env.sim.q, env.sim.qd), obs)
        np.testing.assert_array_equal(d["desired_goal"], obs[-6:])
        for _ in range(20):
            a = rng.uniform(-1, 1, 6).astype(np.float32)
            d, *_ = wrapped.step(a)
            obs = env._observe()
            np.testing.assert_array_equal(pol.observation(env.sim.q, env.sim.qd), obs)
            np.testing.assert_array_equal(d["observation"], obs[: env.codec.state_dim])
        np.testing.assert_array_equal(env.codec.command(a), a * task.robot.limits.velocity)
        np.testing.assert_allclose(env.codec.positions_from(obs[:6]), env.sim.q, atol=1e-6)
