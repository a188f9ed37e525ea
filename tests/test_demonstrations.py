"""Demonstrations (reftraj.learners.demos, ``TrainConfig.demonstrations``): the follower of the
reference reaches the goal, and a training run seeds its replay buffer and top-K with it while
the curriculum counts only the learner's own episodes."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import pytest

from reftraj import ConfigError
from reftraj.env import EnvConfig, ReachEnv
from reftraj.learners import TrainConfig, make_env_for_task, train
from reftraj.learners.demos import ReferenceFollower
from reftraj.planning.path import Path

TINY = {"start_steps": 200, "batch_size": 32, "buffer_size": 5000, "top_k": 2}


@pytest.fixture(scope="module")
def task(bookshelf2):
    return bookshelf2  # its straight start-goal line collides: the path bends


@pytest.fixture(scope="module")
def ref(bookshelf2_reference):
    return bookshelf2_reference


def _drive(env: ReachEnv, follower: ReferenceFollower, **reset: Any) -> dict[str, Any]:
    env.reset(seed=0, options=reset or None)
    follower.reset()
    for _ in range(env.max_steps):
        _, _, terminated, truncated, info = env.step(follower.act())
        if terminated or truncated:
            return {"reached": terminated, **info}
    raise AssertionError("the episode never ended")


@pytest.mark.parametrize("plant", ["acceleration", "velocity"])
@pytest.mark.parametrize("speed", [0.4, 1.0])
def test_the_follower_reaches_the_goal_along_a_bent_reference(task, ref, plant, speed):
    env = ReachEnv(task, ref, EnvConfig(p_reset=0.0, plant=plant))
    out = _drive(env, ReferenceFollower(env, speed=speed))
    assert out["reached"] and out["is_success"] and not out["episode_collision"]
    # it went along the reference, not across: never farther than its lookahead from it
    path = out["episode_path"]
    pts = env.episode_progress.points
    far = max(float(np.min(np.linalg.norm(pts - q, axis=1))) for q in path.waypoints)
    assert far < 0.3


def test_the_follower_starts_where_the_arm_is_on_the_reference(task, ref):
    env = ReachEnv(task, ref, EnvConfig(p_reset=0.0, plant="acceleration"))
    # from a point 70% along the reference: it goes on to the goal, not back to the start
    out = _drive(env, ReferenceFollower(env), from_reference=True, reference_point=0.7)
    assert out["reached"] and out["is_success"]
    part = env.episode_plant_steps
    _drive(env, ReferenceFollower(env))
    assert part < 0.6 * env.episode_plant_steps


def test_the_follower_checks_its_settings(task, ref):
    env = ReachEnv(task, ref, EnvConfig())
    for kw, name in (({"speed": 0.0}, "speed"), ({"speed": 1.5}, "speed"),
                     ({"lookahead": -1.0}, "lookahead"), ({"speed": True}, "speed")):  # fmt: skip
        with pytest.raises(ConfigError, match=name):
            ReferenceFollower(env, **kw)
    with pytest.raises(ConfigError, match="before reset"):
        ReferenceFollower(env).act()


def test_demonstrations_seed_replay_and_top_k_not_the_curriculum(task, ref):
    base = TrainConfig(total_steps=1200, eval_every=0, checkpoint_every=0, seed=3,
                       learner_options=TINY, demonstrations=3)  # fmt: skip
    cfg = replace(base, env=replace(base.env, plant="acceleration", p_reset=0.0))
    res = train(make_env_for_task(task, ref, cfg), cfg)
    demos = [h for h in res.history if h["demonstration"]]
    assert [h["episode"] for h in demos] == [1, 2, 3]
    assert all(h["reached"] and h["success"] for h in demos)
    # the curriculum counts the learner's goals only
    own = sum(1 for h in res.history if h["reached"] and not h["demonstration"])
    assert res.curriculum.goals_reached == own
    # every demonstration step is in the replay buffer, and the top-K holds demonstrations
    assert res.learner.env_steps == res.steps
    assert len(res.learner.top_k) == 2  # k = 2: filled by the three clean demonstrations
    # the same run without demonstrations differs from the first episode on
    plain = train(make_env_for_task(task, ref, replace(cfg, demonstrations=0)),
                  replace(cfg, demonstrations=0))  # fmt: skip
    assert not plain.history[0]["demonstration"] and not plain.history[0]["reached"]


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"demonstrations": -1}, "demonstrations"),
        ({"demonstrations": True}, "demonstrations"),
        ({"demonstrations": 2.5}, "demonstrations"),
        ({"demo_speeds": ()}, "demo_speeds"),
        ({"demo_speeds": (0.5, 1.2)}, "demo_speeds"),
        ({"demo_speeds": (0.0,)}, "demo_speeds"),
    ],
)
def test_bad_demonstration_settings_are_refused(kw, name):
    with pytest.raises(ConfigError, match=name):
        TrainConfig(**kw)


def test_a_line_reference_gives_the_same_follower_motion_on_repeat(task):
    line = Path(np.array([task.start, task.goal]))
    env = ReachEnv(task, line, EnvConfig(p_reset=0.0, plant="acceleration"))
    a = _drive(env, ReferenceFollower(env))["episode_path"].waypoints
    b = _drive(env, ReferenceFollower(env))["episode_path"].waypoints
    np.testing.assert_array_equal(a, b)
