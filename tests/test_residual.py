"""Residual actions (``EnvConfig.residual``, reftraj.env.residual): a zero action is the follower
of the reference, a trained policy replays outside the env exactly as it acted inside, and its
policy file carries the follower."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from helpers import random_policy_state

from reftraj import ConfigError, make_task
from reftraj.control.pursuit import PathPursuit
from reftraj.env import EnvConfig, HeldController, ReachEnv
from reftraj.env.residual import ResidualController, ResidualSpec, as_trained
from reftraj.errors import CheckpointError, CommandError
from reftraj.learners import TrainConfig, load_policy, make_env_for_task, save_policy, train
from reftraj.learners.checkpoint import save_checkpoint
from reftraj.learners.demos import ReferenceFollower
from reftraj.learners.protocol import Policy
from reftraj.learners.td3_state import policy_from_state
from reftraj.rollout import rollout

TINY = {"start_steps": 200, "batch_size": 32, "buffer_size": 5000, "top_k": 2}


def _run_env(env: ReachEnv, act, steps: int) -> np.ndarray:
    obs, _ = env.reset(seed=0, options={"from_reference": False})
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(act(obs))
        if terminated or truncated:
            break
    return env.episode_path().waypoints


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"residual": -0.1}, "residual"),
        ({"residual": float("nan")}, "residual"),
        ({"residual": "big"}, "residual"),
        ({"residual_speed": 0.0}, "residual_speed"),
        ({"residual_speed": 1.5}, "residual_speed"),
        ({"residual_lookahead": 0.0}, "residual_lookahead"),
    ],
)
def test_bad_residual_settings_are_refused_by_name(kw, name):
    with pytest.raises(ConfigError, match=name) as err:
        EnvConfig(**kw)
    assert err.value.input == name


def test_a_zero_residual_action_is_the_follower(bs2, bs2_ref):
    """With s > 0 and zero actions the env moves exactly as the follower drives the plain env."""
    speed = 0.6
    plain = ReachEnv(bs2, bs2_ref, EnvConfig(p_reset=0.0))
    follower = ReferenceFollower(plain, speed=speed)
    plain.reset(seed=0)
    follower.reset()
    for _ in range(plain.max_steps):
        *_, terminated, truncated, info = plain.step(follower.act())
        if terminated or truncated:
            break
    assert terminated and info["is_success"]  # the follower reaches it cleanly
    want = plain.episode_path().waypoints
    env = ReachEnv(bs2, bs2_ref, EnvConfig(p_reset=0.0, residual=0.5, residual_speed=speed))
    got = _run_env(env, lambda obs: np.zeros(6, dtype=np.float32), env.max_steps)
    # the same motion, up to the float32 rounding of the follower's actions in the plain env
    assert got.shape == want.shape
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-6)


def test_the_action_moves_the_arm_away_from_the_follower(bs2, bs2_ref):
    env = ReachEnv(bs2, bs2_ref, EnvConfig(p_reset=0.0, residual=0.5))
    zero = _run_env(env, lambda obs: np.zeros(6, dtype=np.float32), 20)
    push = _run_env(env, lambda obs: np.ones(6, dtype=np.float32), 20)
    assert not np.allclose(zero, push)
    # a larger scale moves it farther from the follower in the same steps
    wide = ReachEnv(bs2, bs2_ref, EnvConfig(p_reset=0.0, residual=1.0))
    push_wide = _run_env(wide, lambda obs: np.ones(6, dtype=np.float32), 20)
    assert np.linalg.norm(push_wide[-1] - zero[-1]) > np.linalg.norm(push[-1] - zero[-1])


@pytest.mark.parametrize("repeat", [1, 3])
def test_a_residual_policy_replays_as_it_acted_in_the_env(bs2, bs2_ref, repeat):
    """The same actor through env.step and through rollout(as_trained(...)): the same motion."""
    cfg = EnvConfig(p_reset=0.0, residual=0.7, residual_speed=0.5, action_repeat=repeat)
    env = ReachEnv(bs2, bs2_ref, cfg)
    policy = policy_from_state(random_policy_state(bs2))
    inside = _run_env(env, policy.act_fn, 60)
    ctrl = env.as_trained(policy_from_state(random_policy_state(bs2)))
    assert isinstance(ctrl if repeat == 1 else ctrl.inner, ResidualController)
    outside = rollout(ctrl, bs2, max_steps=len(inside) - 1, stop_on_goal=False)
    np.testing.assert_array_equal(outside.trajectory.q, inside)
    # the base matters: the bare policy moves otherwise
    bare = rollout(as_trained(policy, repeat), bs2, max_steps=len(inside) - 1)
    assert not np.array_equal(bare.trajectory.q, inside)


def test_a_refused_action_leaves_the_follower_where_it_was(bs2, bs2_ref):
    env = ReachEnv(bs2, bs2_ref, EnvConfig(p_reset=0.0, residual=0.5))
    zero = np.zeros(6, dtype=np.float32)
    want = _run_env(env, lambda obs: zero, 30)
    env.reset(seed=0, options={"from_reference": False})
    for k in range(30):
        if k == 10:
            with pytest.raises(CommandError, match="finite"):
                env.step(np.full(6, np.nan))
        env.step(zero)
    np.testing.assert_array_equal(env.episode_path().waypoints, want)


def test_a_residual_env_needs_a_single_goal(bs2, bs2_ref):
    goals = [(bs2.goal, bs2_ref), (bs2.goal + 0.01, bs2_ref)]
    with pytest.raises(ConfigError, match="single goal") as err:
        ReachEnv(bs2, config=EnvConfig(residual=0.5, goal_conditioned=True), goals=goals)
    assert err.value.input == "residual"
    assert ReachEnv(bs2, bs2_ref, EnvConfig()).residual_spec() is None


def test_a_policy_file_carries_its_follower(bs2, bs2_ref, tmp_path):
    env = ReachEnv(bs2, bs2_ref, EnvConfig(residual=0.4, residual_speed=0.8, action_repeat=2))
    spec = env.residual_spec()
    state = random_policy_state(bs2)
    save_policy(tmp_path / "p.pt", "td3", state, action_repeat=2, residual=spec)
    back = load_policy(tmp_path / "p.pt")
    assert isinstance(back, HeldController) and isinstance(back.inner, ResidualController)
    got = back.inner.spec
    assert (got.scale, got.speed, got.lookahead, got.spacing) == (0.4, 0.8, 0.3, 0.02)
    np.testing.assert_array_equal(got.points, spec.points)
    want = rollout(env.as_trained(policy_from_state(state)), bs2, max_steps=50)
    np.testing.assert_array_equal(rollout(back, bs2, max_steps=50).trajectory.q, want.trajectory.q)
    # a file without the field (written before it existed): no residual
    save_policy(tmp_path / "plain.pt", "td3", state)
    assert isinstance(load_policy(tmp_path / "plain.pt"), Policy)


@pytest.mark.parametrize(
    ("residual", "match"),
    [
        ({"scale": 0.5, "speed": 0.7, "lookahead": 0.3, "spacing": 0.02}, "lacks 'points'"),
        (
            {"scale": -1.0, "speed": 0.7, "lookahead": 0.3, "spacing": 0.02, "points": [[0.0]]},
            "scale",
        ),
        (
            {"scale": 0.5, "speed": 3.0, "lookahead": 0.3, "spacing": 0.02, "points": [[0.0]]},
            "speed",
        ),
        ("half", "must be a table"),
    ],
)
def test_a_bad_residual_in_a_policy_file_is_refused(bs2, tmp_path, residual, match):
    body = {"learner": "td3", "policy": random_policy_state(bs2), "residual": residual}
    save_checkpoint(tmp_path / "bad.pt", "policy", body)
    with pytest.raises(CheckpointError, match=rf"bad\.pt.*{match}"):
        load_policy(tmp_path / "bad.pt")
    with pytest.raises(ConfigError, match="ResidualSpec or None"):
        save_policy(tmp_path / "x.pt", "td3", random_policy_state(bs2), residual={"scale": 1})
    assert not (tmp_path / "x.pt").exists()


def test_the_pursuit_refuses_bad_arguments_by_name():
    pts = np.zeros((3, 2))
    for kw, name in (
        ({"points": np.zeros((0, 2))}, "points"),
        ({"points": np.full((3, 2), np.nan)}, "points"),
        ({"velocity_limits": [1.0, 0.0]}, "velocity_limits"),
        ({"velocity_limits": [1.0]}, "velocity_limits"),
        ({"speed": 0.0}, "speed"),
        ({"lookahead": -1.0}, "lookahead"),
        ({"spacing": 0.0}, "spacing"),
    ):
        args = {
            "points": pts,
            "velocity_limits": [1.0, 1.0],
            "speed": 0.5,
            "lookahead": 0.1,
            "spacing": 0.02,
        }
        args.update(kw)
        with pytest.raises(ConfigError) as err:
            PathPursuit(**args)
        assert err.value.input == name


def test_the_pursuit_aims_ahead_along_the_path():
    pts = np.stack([np.linspace(0.0, 1.0, 51), np.zeros(51)], axis=1)  # 0.02 apart on x
    p = PathPursuit(pts, [1.0, 2.0], speed=0.5, lookahead=0.1, spacing=0.02)
    p.reset([0.0, 0.05])
    a = p.action(np.array([0.0, 0.05]))  # toward (0.1, 0): x forward, y back, x the faster
    assert a[0] == pytest.approx(0.5) and a[1] < 0.0
    p.reset([1.0, 0.0])
    assert p.action(np.array([1.0, 0.0])) == pytest.approx(np.zeros(2))  # at the end: stop


def test_training_a_residual_env_keeps_the_follower_in_its_policies(bs2, bs2_ref):
    cfg = TrainConfig(total_steps=600, eval_every=600, seed=0, learner_options=TINY)
    cfg = replace(cfg, env=replace(cfg.env, residual=0.5))
    env = make_env_for_task(bs2, bs2_ref, cfg)
    res = train(env, cfg)
    pol = res.policy()
    assert isinstance(pol, ResidualController)
    assert res.evaluations and np.isfinite(res.evaluations[-1]["eval_success"])
    with pytest.raises(ConfigError, match="demonstrations") as err:
        train(make_env_for_task(bs2, bs2_ref, cfg), replace(cfg, demonstrations=2))
    assert err.value.input == "demonstrations"


def test_a_spec_round_trips(bs2, bs2_ref):
    spec = ReachEnv(bs2, bs2_ref, EnvConfig(residual=0.3)).residual_spec()
    back = ResidualSpec.from_dict(spec.to_dict())
    assert (back.scale, back.speed, back.lookahead, back.spacing) == (0.3, 0.7, 0.3, 0.02)
    np.testing.assert_array_equal(back.points, spec.points)


def test_the_main_job_writes_a_residual_policy_that_replays(tmp_path):
    """`reftraj run` with env.residual: policy.pt carries the follower, and replays the run's RL."""
    from reftraj.run import run_task

    out = tmp_path / "run"
    rep = run_task(
        "bookshelf-1",
        out,
        budget=400,
        seed=0,
        progress=False,
        baselines=("rrt-pid",),
        optimum=False,
        paper_table=False,
        overrides={"env": {"residual": 0.5}, "td3": TINY},
    )
    pol = load_policy(out / "policy.pt")
    assert isinstance(pol, ResidualController) and pol.spec.scale == 0.5
    ref = np.load(out / "reference.npy")
    np.testing.assert_array_equal(pol.spec.points[0], ref[0])  # the run's reference, subdivided
    task = make_task("bookshelf-1")
    a = rollout(pol, task, max_steps=100).trajectory.q
    b = rollout(rep.train.policy(), task, max_steps=100).trajectory.q
    np.testing.assert_array_equal(a, b)
    assert "residual actions: 0.5 x the learner's action" in (out / "report.md").read_text()


def test_the_follower_alone_is_the_residual_base_with_zero_corrections(bs2, bs2_ref):
    env = ReachEnv(bs2, bs2_ref, EnvConfig(p_reset=0.0, residual=0.5))
    inside = _run_env(env, lambda obs: np.zeros(6, dtype=np.float32), env.max_steps)
    follower = env.residual_spec().follower()
    assert follower.plant == "acceleration"
    outside = rollout(follower, bs2, max_steps=len(inside) - 1, stop_on_goal=False)
    np.testing.assert_array_equal(outside.trajectory.q, inside)
