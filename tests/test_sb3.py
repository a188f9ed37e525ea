"""The Stable-Baselines3 snippets of docs/environment.md (and env/goal_dict.py), run as written
for a few hundred steps: plain TD3 on ReachEnv, TD3 + HER on GoalDictWrapper. Skipped where
SB3 (the dev extra) is not installed."""

from __future__ import annotations

import inspect
import re
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import reftraj.env.goal_dict

pytest.importorskip("stable_baselines3", reason="stable-baselines3 (dev extra) is not installed")

DOC = Path(__file__).resolve().parent.parent / "docs" / "environment.md"
DOC_STEPS = "total_timesteps=100_000"
STEPS = 310  # > the HER snippet's learning_starts (300): both train


def _snippets() -> list[str]:
    """The python blocks of the Stable-Baselines3 section of docs/environment.md."""
    text = DOC.read_text()
    section = text[text.index("### Stable-Baselines3") :]
    section = section[: section.find("\n## ")]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 2, "the plain TD3 and the TD3 + HER snippets"
    for block in blocks:
        assert block.count(DOC_STEPS) == 1
    return blocks


def _run(code: str) -> dict[str, Any]:
    scope: dict[str, Any] = {}
    exec(compile(code.replace(DOC_STEPS, f"total_timesteps={STEPS}"), str(DOC), "exec"), scope)
    return scope


def test_plain_td3_snippet_trains() -> None:
    scope = _run(_snippets()[0])
    model, env = scope["model"], scope["env"]
    assert model.num_timesteps == STEPS and model._n_updates > 0
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == env.action_space.shape and np.all(np.abs(action) <= 1.0)


def test_td3_her_snippet_trains() -> None:
    code = _snippets()[1]
    # the docstring of env/goal_dict.py shows the same snippet
    doc = inspect.getdoc(reftraj.env.goal_dict) or ""
    assert textwrap.indent(code.strip(), "    ") in doc
    scope = _run(code)
    model, env = scope["model"], scope["env"]
    assert model.num_timesteps == STEPS and model._n_updates > 0  # it sampled the HER buffer
    assert model.learning_starts == env.unwrapped.config.max_steps
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (6,)
    # the buffer samples: HER relabels the goals with the wrapper's compute_reward
    batch = model.replay_buffer.sample(32)
    assert batch.rewards.shape == (32, 1) and np.isfinite(batch.rewards.cpu().numpy()).all()
