"""The fast engine against the reference (autograd) engine of reftraj.learners.td3.

Same seed, same initial weights, same calls: both engines consume the same random numbers (the
loop in ``TD3.update`` draws them), so they differ only by float32 rounding (autograd and the
hand-written passes add up in other orders). Stated tolerances, relative to
``max(1, max |reference|)``: 1e-5 for every parameter, target and Adam moment after 20 whole
updates, and for the losses they report; 1e-4 for the weights and the learning curve of a
short training (acting, storing, episodes, updates: 240 gradient steps), where the actions
the two actors choose feed back into the buffers. (Beyond a few hundred steps a ReLU or an
Adam step on a near-zero gradient can tip either way, and the runs part like two seeds.)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch

from reftraj.errors import ConfigError
from reftraj.learners.engine import FastEngine, supports
from reftraj.learners.protocol import Episode
from reftraj.learners.replay import PrioritizedReplay
from reftraj.learners.td3 import TD3, ReferenceEngine
from reftraj.learners.td3_config import TD3Config
from tests.test_td3 import clean_episode, fill

OBS, ACT = 5, 2


def _config(engine: str, **kw: Any) -> TD3Config:
    base: dict[str, Any] = {"buffer_size": 3000, "start_steps": 0, "top_k": 2}
    base.update(kw)
    return TD3Config(engine=engine, **base)


def _episode(rng: np.random.Generator, ret: float, goal: int = 0) -> Episode:
    return clean_episode(rng, OBS, ACT, t=25, ret=ret, goal=goal)


def _tensors(learner: TD3) -> dict[str, torch.Tensor]:
    return {
        "actor": learner.actor.flat.detach(),
        "critic": learner.critic.flat.detach(),
        "actor_target": learner.actor_target,
        "critic_target": learner.critic_target,
        "actor_m": learner.actor_opt.exp_avg,
        "critic_v": learner.critic_opt.exp_avg_sq,
    }


def _rel(a: torch.Tensor | float, b: torch.Tensor | float) -> float:
    ta, tb = torch.as_tensor(a, dtype=torch.float64), torch.as_tensor(b, dtype=torch.float64)
    return float((ta - tb).abs().max() / max(1.0, float(tb.abs().max())))


def _assert_close(fast: TD3, ref: TD3, tol: float) -> None:
    for k, (x, y) in enumerate(zip(_tensors(fast).values(), _tensors(ref).values(), strict=True)):
        assert _rel(x, y) <= tol, (list(_tensors(fast))[k], _rel(x, y))


@pytest.mark.parametrize(
    "kw",
    [
        {},  # the paper's: prioritized replay + Q-filtered BC
        {"prioritized": False, "self_imitation": False},  # plain TD3
        {"q_filter": False, "per_alpha": 1.0, "per_beta": 1.0},
        {"hidden": (9, 5, 3), "batch_size": 20, "policy_delay": 3, "gamma": 0.97},
        {"n_goals": 3, "goal_top_k": 2, "bc_weight": 2.5},
    ],
)
def test_fast_engine_matches_the_reference_over_whole_updates(kw: dict[str, Any]) -> None:
    """20 gradient steps in two update() calls, the top-K buffer becoming ready between them
    (so steps without and with BC), chunks of 16 and a remainder."""
    runs, stats = [], []
    for engine in ("fast", "reference"):
        learner = TD3(OBS, ACT, _config(engine, **kw), seed=7)
        rng = np.random.default_rng(8)
        fill(learner, 400, rng)
        out = [learner.update(9)]
        for k in range(learner.config.n_goals * 2):
            learner.end_episode(_episode(rng, 1.0 + k, goal=k % learner.config.n_goals))
        assert learner.self_imitating == learner.config.self_imitation
        out.append(learner.update(11))
        runs.append(learner)
        stats.append(out)
    fast, ref = runs
    assert isinstance(fast.engine, FastEngine) and isinstance(ref.engine, ReferenceEngine)
    _assert_close(fast, ref, 1e-5)
    for a, b in zip(stats[0], stats[1], strict=True):
        assert a.keys() == b.keys()
        for key in a:
            assert (np.isnan(a[key]) and np.isnan(b[key])) or _rel(a[key], b[key]) <= 1e-5, key
    if isinstance(fast.replay, PrioritizedReplay) and isinstance(ref.replay, PrioritizedReplay):
        np.testing.assert_allclose(fast.replay.priorities(), ref.replay.priorities(), rtol=1e-4)
    for ga, gb in ((fast._rng, ref._rng), (fast.replay.rng, ref.replay.rng)):
        assert ga.bit_generator.state == gb.bit_generator.state  # the same random numbers


def test_fast_engine_matches_the_reference_over_a_short_training() -> None:
    """The full variant driven as the training loop drives it: acting (with exploration),
    storing, episodes offered to the top-K buffer, one update per episode."""
    curves, runs = [], []
    for engine in ("fast", "reference"):
        learner = TD3(OBS, ACT, _config(engine), seed=3)
        rng = np.random.default_rng(4)
        fill(learner, 200, rng)
        curve = []
        for ep in range(8):
            obs = rng.uniform(-1, 1, OBS).astype(np.float32)
            for _ in range(30):
                action = learner.act(obs, explore=True)
                nxt = np.clip(obs + 0.1 * np.resize(action, OBS), -1, 1).astype(np.float32)
                learner.observe(obs, action, float(-np.abs(nxt).sum()), nxt, False)
                obs = nxt
            learner.end_episode(_episode(rng, float(ep)))
            curve.append(learner.update(30))
        curves.append(curve)
        runs.append(learner)
    _assert_close(runs[0], runs[1], 1e-4)
    assert runs[0].grad_steps == 240 and runs[0].self_imitating
    for a, b in zip(*curves, strict=True):
        for key in ("critic_loss", "q_mean", "actor_loss", "bc_loss"):
            assert _rel(a[key], b[key]) <= 1e-4, key


def test_engine_choice() -> None:
    assert supports(TD3Config()) and not supports(TD3Config(device="cuda"))
    assert TD3(OBS, ACT, _config("auto")).engine.name == "fast"
    assert TD3(OBS, ACT, _config("reference")).engine.name == "reference"
    with pytest.raises(ConfigError, match="engine"):
        TD3(OBS, ACT, _config("fast", device="cuda"))
    with pytest.raises(ConfigError, match="engine"):
        TD3Config(engine="turbo")
