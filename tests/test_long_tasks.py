"""Long tasks: episode length from the reference, action repeat, curriculum along the reference."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from reftraj import CheckpointError, ConfigError, Robot, UnknownNameError, make_task
from reftraj.env import Curriculum, CurriculumConfig, EnvConfig, ReachEnv
from reftraj.env.action_repeat import HeldController
from reftraj.env.episode_length import (
    EpisodeLengthWarning,
    check_episode_steps,
    reference_time,
)
from reftraj.learners import episode_steps_for
from reftraj.learners.schedule import EpisodeSchedule
from reftraj.learners.train import TrainConfig, make_env_for_task
from reftraj.planning.path import Path
from reftraj.rollout import rollout
from reftraj.scene import Scene
from reftraj.tasks.task import Task

DT = 0.0035


@pytest.fixture(scope="module")
def long_task():
    """The UR5, no obstacles, the base and the last joint turned by 5 rad (a ~1.8 s motion)."""
    robot = Robot.load("ur5")
    start = np.array([0.0, -1.57, 1.57, -1.57, -1.57, -2.5])
    return Task("ur5-long", robot, Scene(name="empty"), start, start + np.array([5, 0, 0, 0, 0, 5]))


@pytest.fixture(scope="module")
def line(long_task):
    return Path(np.array([long_task.start, long_task.goal]))


@pytest.fixture(scope="module")
def paper():
    return make_task("bookshelf-1")


# ----------------------------------------------------------------------------- episode length


def test_episode_steps_follow_the_reference(long_task, line, paper):
    t = reference_time(long_task, line)
    assert t > 1.5  # 5 rad at 3.15 rad/s, plus the ramps
    assert episode_steps_for(long_task, line, "acceleration") == math.ceil(2 * t / DT - 1e-9)
    assert episode_steps_for(long_task, line, "acceleration", factor=1.0) == math.ceil(t / DT)
    # the paper's task: its straight line takes well under 1.05 s: the paper's 300 steps
    straight = Path(np.array([paper.start, paper.goal]))
    assert episode_steps_for(paper, straight, "velocity") == 300


def test_auto_length_is_the_envs_and_truncates_there(long_task, line):
    env = ReachEnv(long_task, line, EnvConfig(max_steps=None, p_reset=0.0))
    n = episode_steps_for(long_task, line, "acceleration")
    assert env.max_steps == n > 300
    env.reset(seed=0)
    hold = np.zeros(6, dtype=np.float32)
    for k in range(n):
        _, _, terminated, truncated, _ = env.step(hold)
        assert not terminated and truncated == (k == n - 1)
    # the default stays the paper's
    assert ReachEnv(long_task, line).max_steps == 300


def test_a_length_that_cannot_fit_the_reference_warns(long_task, line, paper):
    cfg = TrainConfig(env=EnvConfig(max_steps=300))
    with pytest.warns(EpisodeLengthWarning, match="max_steps = 300 steps"):
        make_env_for_task(long_task, line, cfg)
    straight = Path(np.array([paper.start, paper.goal]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", EpisodeLengthWarning)
        make_env_for_task(paper, straight, cfg)
        make_env_for_task(long_task, line, TrainConfig(env=EnvConfig(max_steps=None)))
        assert check_episode_steps(long_task, line, 10_000) == reference_time(long_task, line)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"factor": 0.5}, "factor"),
        ({"factor": float("nan")}, "factor"),
        ({"minimum": 0}, "minimum"),
        ({"dt": 0.0}, "dt"),
    ],
)
def test_episode_steps_for_refuses_bad_input(long_task, line, kwargs, name):
    with pytest.raises(ConfigError) as exc:
        episode_steps_for(long_task, line, "acceleration", **kwargs)
    assert exc.value.input == name
    with pytest.raises(UnknownNameError):
        episode_steps_for(long_task, line, "torque")


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"action_repeat": 0}, "action_repeat"),
        ({"action_repeat": 2.0}, "action_repeat"),
        ({"episode_factor": 0.9}, "episode_factor"),
        ({"max_steps": 0}, "max_steps"),
    ],
)
def test_env_config_refuses_bad_long_task_settings(kwargs, name):
    with pytest.raises(ConfigError) as exc:
        EnvConfig(**kwargs)
    assert exc.value.input == name


# ----------------------------------------------------------------------------- action repeat


def test_action_repeat_sums_every_plant_step(long_task, line):
    """One action of k = 3 is three actions of the paper's env: same states, reward summed."""
    held = ReachEnv(long_task, line, EnvConfig(action_repeat=3, p_reset=0.0, max_steps=10))
    plain = ReachEnv(long_task, line, EnvConfig(p_reset=0.0, max_steps=30))
    held.reset(seed=1)
    plain.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(5):
        a = rng.uniform(-1, 1, 6).astype(np.float32)
        obs, r, *_, info = held.step(a)
        rewards, progress = [], 0
        for _ in range(3):
            obs1, r1, *_, info1 = plain.step(a)
            rewards.append(r1)
            progress += info1["progress"]
        np.testing.assert_array_equal(obs, obs1)
        assert r == pytest.approx(sum(rewards), rel=1e-12, abs=1e-12)
        assert info["progress"] == progress
    assert held.episode_steps == 5 and held.episode_plant_steps == 15
    np.testing.assert_array_equal(held.episode_path().waypoints, plain.episode_path().waypoints)


def test_action_repeat_stops_at_the_plant_step_that_reaches_the_goal(paper):
    """The goal is checked at every plant step: an action ends where it is reached."""
    path = Path(np.array([paper.start, paper.goal]))
    env = ReachEnv(paper, path, EnvConfig(action_repeat=50, p_reset=0.0, plant="velocity"))
    env.reset(seed=0)
    direction = (paper.goal - paper.start) / env._vmax
    a = (direction / np.max(np.abs(direction))).astype(np.float32)
    terminated = False
    while not terminated:
        *_, terminated, truncated, info = env.step(a)
        assert not truncated
    assert info["goal_distance"] <= env.goal_radius
    # the first plant step inside the radius ended the action: the one before was outside
    before = env.episode_path().waypoints[-2]
    assert np.linalg.norm(before - paper.goal) > env.goal_radius
    assert env.episode_plant_steps < 50 * env.episode_steps


def test_held_controller_repeats_the_command(long_task):
    class Counter:
        plant = "acceleration"

        def reset(self, task):
            self.calls = 0

        def act(self, q, qd):
            self.calls += 1
            return np.full(6, 0.1 * self.calls)

    inner = Counter()
    ctrl = HeldController(inner, 4)
    r = rollout(ctrl, long_task, max_steps=10, plant="acceleration")
    assert inner.calls == 3  # steps 0, 4 and 8
    assert ctrl.plant == "acceleration"
    assert len(r.trajectory.q) == 11
    with pytest.raises(ConfigError):
        HeldController(inner, 0)


# ----------------------------------------------------------------------------- curriculum


def _along(**kw):
    return CurriculumConfig(kind="reference", success_window=4, success_rate=0.5, **kw)


def test_reference_curriculum_advances_with_the_success_rate():
    c = Curriculum(_along(smoothing_goals=2))
    assert c.goal_fraction == 0.25 and c.collision_penalty() == -10.0  # never free
    assert c.goal_radius() == pytest.approx(0.52)
    for clean in (True, False, False, False):  # 1 of 4: stays
        c.end_episode(clean, clean)
    assert c.goal_fraction == 0.25
    for clean in (True, True, False, False):  # 2 of 4: advances
        c.end_episode(clean, clean)
    assert c.goal_fraction == pytest.approx(0.35)
    assert c.goal_radius() == pytest.approx(0.52 - 0.26 * 0.1 / 0.75)
    for _ in range(4):  # a step too far: none of 4 reach it, one step back
        c.end_episode(False, False)
    assert c.goal_fraction == pytest.approx(0.25)
    for _ in range(4):
        c.end_episode(False, False)
    assert c.goal_fraction == pytest.approx(0.25)  # never below the first goal
    while c.goal_fraction < 1.0:
        c.end_episode(True, True)
    assert c.goal_radius() == pytest.approx(0.26) and not c.finished
    assert c.smoothing_scale() == 0.0
    c.end_episode(True, True)
    c.end_episode(True, True)
    assert c.finished and c.smoothing_scale() == 1.0
    restored = Curriculum(c.config)
    restored.load_state_dict(c.state_dict())
    assert restored.state_dict() == c.state_dict()
    with pytest.raises(CheckpointError):
        restored.load_state_dict({**c.state_dict(), "goal_fraction": 2.0})


def test_the_papers_curriculum_is_unchanged():
    c = Curriculum()
    assert c.goal_fraction == 1.0 and c.state_dict() == {"goals_reached": 0}
    c.end_episode(False, False)
    assert c.goals_reached == 0 and c.collision_penalty() == 0.0
    c.end_episode(True, False)
    assert c.goals_reached == 1
    with pytest.raises(UnknownNameError):
        CurriculumConfig(kind="random")
    with pytest.raises(ConfigError):
        CurriculumConfig(kind="reference", reference_start=0.0)
    with pytest.raises(ConfigError):
        CurriculumConfig(kind="reference", retreat_rate=0.6)


def test_schedule_sends_points_of_the_reference_and_keeps_the_reference(long_task, line):
    env = ReachEnv(long_task, line, EnvConfig(curriculum=_along(), p_reset=0.0, max_steps=5))
    sched = EpisodeSchedule(env, seed=0)
    opts = sched.options()
    s = 0.25 * line.length()
    np.testing.assert_allclose(opts["episode_goal"], line.interpolate(s))
    assert opts["reference"].length() == pytest.approx(s)
    assert opts["collision_weight"] == -10.0
    env.reset(seed=0, options=opts)
    np.testing.assert_array_equal(env.goal, opts["episode_goal"])
    # an episode that reaches the point of the reference does not replace the reference
    from reftraj.learners.protocol import Episode

    ep = Episode(
        np.zeros((3, env.observation_space.shape[0]), np.float32),
        np.zeros((2, 6), np.float32),
        np.zeros(2),
        terminated=True,
        reached=True,
        collided=False,
        from_start=True,
        goal_index=0,
    )
    path = Path(np.array([long_task.start, opts["episode_goal"]]))
    assert not sched.end_episode(ep, {"episode_path": path})
    assert sched.references[0] is env.reference(0)


def test_a_checkpoint_without_the_new_settings_is_the_same_run(tmp_path):
    """A checkpoint written before action_repeat / episode_factor / the curriculum kind existed
    ran with their defaults: it resumes; another value of them is another run."""
    from reftraj.learners.train_state import _check_same_run

    now = TrainConfig().to_dict()
    old = TrainConfig().to_dict()
    for key in ("action_repeat", "episode_factor"):
        del old["env"][key]
    for key in ("kind", "reference_start", "reference_step", "success_window", "success_rate"):
        del old["env"]["curriculum"][key]
    state = {"config": old, "task": {"name": "t"}}
    _check_same_run(tmp_path / "c.pt", state, now, {"name": "t"})
    other = TrainConfig(env=EnvConfig(action_repeat=4)).to_dict()
    with pytest.raises(CheckpointError, match=r"env\.action_repeat"):
        _check_same_run(tmp_path / "c.pt", state, other, {"name": "t"})
