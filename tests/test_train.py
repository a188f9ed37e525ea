"""The training loop (Algorithms 1-2): variants, determinism, checkpoints, reference updates."""

from __future__ import annotations

import math
from pathlib import Path as FsPath
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch

from reftraj import CheckpointError, ConfigError, UnknownNameError, make_task
from reftraj.learners import (
    VARIANTS,
    Episode,
    ReferenceRecord,
    TrainConfig,
    make_env_for_task,
    make_learner,
    register_learner,
    should_update_reference,
    train,
    variant,
)
from reftraj.learners.checkpoint import load_checkpoint, save_checkpoint
from reftraj.planning.path import Path
from reftraj.planning.reference import plan_reference

TINY = {"start_steps": 200, "batch_size": 32, "buffer_size": 5000, "top_k": 2}


@pytest.fixture(scope="module")
def task():
    return make_task("bookshelf-1")


@pytest.fixture(scope="module")
def ref(task):
    return plan_reference(task, np.random.default_rng(0)).path


def _cfg(steps: int = 900, **kw: Any) -> TrainConfig:
    base = {
        "total_steps": steps,
        "eval_every": 0,
        "checkpoint_every": 0,
        "seed": 3,
        "learner_options": TINY,
    }
    base.update(kw)
    return TrainConfig(**base)


def _flat(state: Any, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    if isinstance(state, dict):
        for k, v in state.items():
            out.update(_flat(v, f"{prefix}/{k}"))
    elif isinstance(state, list | tuple):
        for i, v in enumerate(state):
            out.update(_flat(v, f"{prefix}/{i}"))
    else:
        out[prefix] = state
    return out


def _same(a: Any, b: Any) -> bool:
    fa, fb = _flat(a), _flat(b)
    if fa.keys() != fb.keys():
        return False
    for k in fa:
        x, y = fa[k], fb[k]
        if isinstance(x, torch.Tensor):
            if not torch.equal(x, y):
                return False
        elif isinstance(x, np.ndarray):
            if not np.array_equal(x, y):
                return False
        elif isinstance(x, float) and math.isnan(x):
            if not (isinstance(y, float) and math.isnan(y)):
                return False
        elif x != y:
            return False
    return True


def _weights(learner: Any) -> dict[str, Any]:
    return {k: v for k, v in _flat(learner.state_dict()).items() if isinstance(v, torch.Tensor)}


# ----------------------------------------------------------------------------- variants


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_every_variant_trains(task, ref, name):
    cfg = variant(name, _cfg(700))
    res = train(make_env_for_task(task, ref, cfg), cfg)
    assert res.steps >= 700 and res.history
    assert {"return", "success", "goals_reached", "critic_loss"} <= set(res.history[-1])
    assert res.evaluations and "eval_success" in res.evaluations[-1]


def test_variant_contents():
    base = TrainConfig()
    nr = variant("no-reference", base)
    assert nr.env.reward.w7 == 0 and nr.env.reward.w8 == 0 and not nr.update_reference
    assert not variant("reference", base).update_reference
    assert not variant("no-curriculum", base).env.curriculum.enabled
    assert variant("no-self-imitation", base).learner_options["self_imitation"] is False
    plain = variant("plain-td3", base)
    assert plain.learner_options["prioritized"] is False and plain.env.reward.w7 == 0
    with pytest.raises(UnknownNameError, match="full"):
        variant("fancy", base)


def test_bad_train_config():
    with pytest.raises(ConfigError, match="total_steps"):
        TrainConfig(total_steps=0)
    with pytest.raises(ConfigError, match="max_wall_time"):
        TrainConfig(max_wall_time=-1)
    with pytest.raises(UnknownNameError, match="td3"):
        make_learner("nope", None)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- determinism


def test_same_seed_same_weights(task, ref):
    cfg = _cfg(800)
    a = train(make_env_for_task(task, ref, cfg), cfg)
    b = train(make_env_for_task(task, ref, cfg), cfg)
    wa, wb = _weights(a.learner), _weights(b.learner)
    assert wa and wa.keys() == wb.keys()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert [h["return"] for h in a.history] == [h["return"] for h in b.history]
    c = train(make_env_for_task(task, ref, _cfg(800, seed=4)), _cfg(800, seed=4))
    assert not all(torch.equal(wa[k], _weights(c.learner)[k]) for k in wa)


def test_checkpoint_resume_equals_uninterrupted(task, ref, tmp_path: FsPath):
    cfg = _cfg(1500)
    full = train(make_env_for_task(task, ref, cfg), cfg)
    part = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, stop_after_steps=700)
    assert part.steps < 1500 and (tmp_path / "checkpoint.pt").exists()
    resumed = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, resume=True)
    assert resumed.steps == full.steps
    assert [h["return"] for h in resumed.history] == [h["return"] for h in full.history]
    assert _same(_weights(resumed.learner), _weights(full.learner))
    np.testing.assert_array_equal(resumed.references[0].waypoints, full.references[0].waypoints)
    assert resumed.curriculum.goals_reached == full.curriculum.goals_reached
    assert resumed.schedule.state_dict()["rng"] == full.schedule.state_dict()["rng"]
    assert (tmp_path / "log.csv").exists() and (tmp_path / "log.jsonl").read_text().count(
        "\n"
    ) == len(full.history)


def test_bad_checkpoints_are_refused_and_nothing_overwritten(task, ref, tmp_path: FsPath):
    cfg = _cfg(400)
    ck = tmp_path / "checkpoint.pt"
    # corrupted
    ck.write_bytes(b"not a checkpoint at all")
    with pytest.raises(CheckpointError, match="corrupted"):
        train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, resume=True)
    assert ck.read_bytes() == b"not a checkpoint at all"
    # foreign torch file
    torch.save({"weights": torch.zeros(3)}, ck)
    before = ck.read_bytes()
    with pytest.raises(CheckpointError, match="not a reftraj checkpoint"):
        train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, resume=True)
    assert ck.read_bytes() == before
    # another kind / another configuration
    save_checkpoint(ck, "policy", {"x": 1})
    with pytest.raises(CheckpointError, match="expected a 'train'"):
        train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, resume=True)
    train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path / "run")
    before = (tmp_path / "run" / "checkpoint.pt").read_bytes()
    other = _cfg(400, seed=9)
    with pytest.raises(CheckpointError, match="another configuration"):
        train(make_env_for_task(task, ref, other), other, out_dir=tmp_path / "run", resume=True)
    assert (tmp_path / "run" / "checkpoint.pt").read_bytes() == before
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt", "train")


def test_checkpoint_round_trip_of_numpy(tmp_path: FsPath):
    state = {"a": np.arange(5, dtype=np.int16), "b": [np.ones((2, 2)), {"c": 1.5}], "s": "x"}
    save_checkpoint(tmp_path / "c.pt", "test", state)
    back = load_checkpoint(tmp_path / "c.pt", "test")
    assert back["a"].dtype == np.int16 and np.array_equal(back["a"], state["a"])
    assert np.array_equal(back["b"][0], np.ones((2, 2))) and back["b"][1] == {"c": 1.5}


# ----------------------------------------------------------------------------- reference updates


def _episode(length: int, ret: float, reached=True, collided=False, from_start=True) -> Episode:
    rewards = np.full(length, ret / length)
    return Episode(
        np.zeros((length + 1, 12), np.float32),
        np.zeros((length, 6), np.float32),
        rewards,
        terminated=reached,
        reached=reached,
        collided=collided,
        from_start=from_start,
    )


def test_reference_update_rule():
    planner = ReferenceRecord()
    assert should_update_reference(_episode(80, -50), planner, 0.3)  # any clean episode
    assert not should_update_reference(_episode(80, -50, collided=True), planner, 0.3)
    assert not should_update_reference(_episode(80, -50, reached=False), planner, 0.3)
    assert not should_update_reference(_episode(80, -50, from_start=False), planner, 0.3)
    rec = ReferenceRecord(steps=80, episode_return=-50.0, radius=0.3)
    assert should_update_reference(_episode(70, -40), rec, 0.3)  # fewer steps, higher return
    assert not should_update_reference(_episode(70, -60), rec, 0.3)  # fewer steps, lower return
    assert not should_update_reference(_episode(90, -40), rec, 0.3)  # more steps
    assert not should_update_reference(_episode(80, -40), rec, 0.3)  # same steps
    assert should_update_reference(_episode(95, -70), rec, 0.26)  # a tighter goal region


def test_reference_is_replaced_during_training(task):
    """A goal 0.5 rad from the start lies inside the first goal radius (0.52 rad): every episode
    from the start is a clean success, and the first one replaces the planner's reference."""
    d = task.goal - task.start
    goal = task.start + 0.5 * d / np.linalg.norm(d)
    near = task.with_goal(goal, name="near")
    line = Path(np.array([near.start, near.goal]))
    cfg = _cfg(40)
    res = train(make_env_for_task(near, line, cfg), cfg)
    updated = [h for h in res.history if h["reference_updated"]]
    assert updated and updated[0]["episode"] == next(
        h["episode"] for h in res.history if h["from_start"]
    )
    for h in updated:
        assert h["success"] and h["from_start"]
    assert not np.array_equal(res.references[0].waypoints, line.waypoints)
    assert np.array_equal(res.references[0].end, near.goal)
    # the loop holds the updated reference; the env keeps the one it was given
    np.testing.assert_array_equal(res.env.reference().waypoints, line.waypoints)
    assert res.curriculum.goals_reached == sum(h["reached"] for h in res.history) > 0


def test_train_accepts_wrapped_envs_and_gives_the_same_run(task, ref):
    """gymnasium.make's env (PassiveEnvChecker, OrderEnforcing, TimeLimit) under a
    RecordEpisodeStatistics trains exactly as the bare ReachEnv (train() took a bare ReachEnv
    only: it steered it through attributes outside the Gymnasium API)."""
    cfg = _cfg(700)
    bare = train(make_env_for_task(task, ref, cfg), cfg)
    made = gym.make("reftraj/BookShelf-1-v0")  # the same task, reference and settings
    wrapped = train(gym.wrappers.RecordEpisodeStatistics(made), cfg)
    assert wrapped.history == bare.history and len(bare.history) >= 2
    assert _same(_weights(wrapped.learner), _weights(bare.learner))
    assert wrapped.schedule.state_dict()["rng"] == bare.schedule.state_dict()["rng"]


def test_train_refuses_what_is_not_a_reach_env(task, ref):
    from reftraj.env import GoalDictWrapper

    cfg = _cfg(300)
    with pytest.raises(ConfigError, match="ReachEnv or a Gymnasium wrapper") as info:
        train(gym.make("Pendulum-v1"), cfg)
    assert info.value.input == "env"
    with pytest.raises(ConfigError, match="flat observations"):
        train(GoalDictWrapper(make_env_for_task(task, ref, cfg)), cfg)


# ----------------------------------------------------------------------------- plug-in learner


class _Zero:
    """A learner that does nothing: shows that train() needs only the protocol."""

    def __init__(self) -> None:
        self.episodes = 0

    def act(self, observation, explore):
        return np.zeros(6, dtype=np.float32)

    def observe(self, *args):
        pass

    def end_episode(self, episode):
        self.episodes += 1

    def update(self, n_steps):
        return {"episodes": float(self.episodes)}

    def policy(self):
        from reftraj.learners import Policy

        return Policy(lambda obs: np.zeros(6, dtype=np.float32))

    def state_dict(self):
        return {"episodes": self.episodes}

    def load_state_dict(self, state):
        self.episodes = state["episodes"]


def test_second_learner_plugs_in(task, ref, tmp_path):
    register_learner("zero-test", lambda env, seed, **kw: _Zero(), overwrite=True)
    cfg = TrainConfig(total_steps=600, learner="zero-test", eval_every=0)
    res = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path)
    assert res.learner.episodes == 2 and res.history[-1]["episodes"] == 2.0
    assert res.evaluations[-1]["eval_success"] == 0.0


def test_path_of_reference_kept_valid(task, ref):
    cfg = _cfg(300)
    env = make_env_for_task(task, ref, cfg)
    assert isinstance(env.reference(), Path) and task.checker.path_free(env.reference())


def test_best_evaluated_policy_is_kept(task, ref):
    # only evaluations after the curriculum finished compete: without a curriculum, all do
    cfg = variant("no-curriculum", _cfg(1200, eval_every=300))
    res = train(make_env_for_task(task, ref, cfg), cfg)
    assert res.best_evaluation is not None and res.best_evaluation in res.evaluations
    assert all(e["curriculum_finished"] for e in res.evaluations)
    key = [(-e["eval_success"], e["eval_time_to_goal"]) for e in res.evaluations]
    assert (-res.best_evaluation["eval_success"]) == min(k[0] for k in key)
    assert res.policy() is res.best_policy


def test_no_best_policy_before_the_curriculum_finishes(task, ref):
    cfg = _cfg(900, eval_every=300)
    res = train(make_env_for_task(task, ref, cfg), cfg)
    assert not any(e["curriculum_finished"] for e in res.evaluations)
    assert res.best_policy is None and res.best_evaluation is None


def test_policy_file_round_trip(task, ref, tmp_path):
    from reftraj.learners import load_policy, save_policy

    cfg = _cfg(600)
    res = train(make_env_for_task(task, ref, cfg), cfg)
    save_policy(tmp_path / "policy.pt", "td3", res.learner.policy_state())
    back = load_policy(tmp_path / "policy.pt")
    orig = res.learner.policy()
    obs = np.linspace(-0.9, 0.9, 12).astype(np.float32)
    np.testing.assert_array_equal(back.act_fn(obs), orig.act_fn(obs))
    save_checkpoint(tmp_path / "t.pt", "train", {"x": 1})
    with pytest.raises(CheckpointError, match="expected a 'policy'"):
        load_policy(tmp_path / "t.pt")


def test_best_policy_survives_resume(task, ref, tmp_path):
    cfg = variant("no-curriculum", _cfg(1500, eval_every=300))
    full = train(make_env_for_task(task, ref, cfg), cfg)
    train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, stop_after_steps=800)
    resumed = train(make_env_for_task(task, ref, cfg), cfg, out_dir=tmp_path, resume=True)
    assert _same(resumed.best_evaluation, full.best_evaluation)  # (NaN-aware)
    obs = np.linspace(-0.5, 0.5, 12).astype(np.float32)
    np.testing.assert_array_equal(resumed.policy().act_fn(obs), full.policy().act_fn(obs))


def test_a_verified_evaluation_competes_before_the_curriculum_finishes() -> None:
    from reftraj.learners.evaluation import competes

    nan = float("nan")
    # the velocity plant (nothing verified): only after the curriculum
    assert not competes({"curriculum_finished": False, "eval_verified": nan, "eval_success": 1.0})
    assert competes({"curriculum_finished": True, "eval_verified": nan})
    # an executable plant: a verified motion is executable whatever the curriculum's state
    assert competes({"curriculum_finished": False, "eval_verified": 0.5})
    assert not competes({"curriculum_finished": False, "eval_verified": 0.0, "eval_success": 1.0})
    assert competes({"curriculum_finished": True, "eval_verified": 0.0})
