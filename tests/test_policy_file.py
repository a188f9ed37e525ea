"""Policy files record the training env's action repeat; a policy used before reset says so."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_policy_state

from reftraj.env import HeldController
from reftraj.errors import CheckpointError, ConfigError, ReftrajError
from reftraj.learners import load_policy, save_policy
from reftraj.learners.checkpoint import save_checkpoint
from reftraj.learners.protocol import Policy
from reftraj.learners.td3_state import policy_from_state
from reftraj.rollout import rollout
from reftraj.tasks.task import Task


def test_a_policy_file_applies_its_action_repeat(bookshelf2: Task, tmp_path) -> None:
    state = random_policy_state(bookshelf2)
    save_policy(tmp_path / "p3.pt", "td3", state, action_repeat=3)
    back = load_policy(tmp_path / "p3.pt")
    assert isinstance(back, HeldController) and back.repeat == 3
    assert back.plant == "acceleration"
    ref = rollout(HeldController(policy_from_state(state), 3), bookshelf2, max_steps=40)
    got = rollout(back, bookshelf2, max_steps=40)
    np.testing.assert_array_equal(got.trajectory.q, ref.trajectory.q)
    plain = rollout(policy_from_state(state), bookshelf2, max_steps=40)
    assert not np.array_equal(plain.trajectory.q, ref.trajectory.q)  # the repeat matters


def test_old_policy_files_load_with_repeat_one(bookshelf2: Task, tmp_path) -> None:
    state = random_policy_state(bookshelf2)
    save_checkpoint(tmp_path / "old.pt", "policy", {"learner": "td3", "policy": state})
    assert isinstance(load_policy(tmp_path / "old.pt"), Policy)
    save_policy(tmp_path / "p1.pt", "td3", state)  # the default: 1
    assert isinstance(load_policy(tmp_path / "p1.pt"), Policy)


def test_a_bad_action_repeat_is_refused(bookshelf2: Task, tmp_path) -> None:
    state = random_policy_state(bookshelf2)
    with pytest.raises(ConfigError, match="action_repeat must be an integer >= 1"):
        save_policy(tmp_path / "p.pt", "td3", state, action_repeat=0)
    bad = {"learner": "td3", "policy": state, "action_repeat": 2.5}
    save_checkpoint(tmp_path / "bad.pt", "policy", bad)
    with pytest.raises(CheckpointError, match=r"bad\.pt.*action_repeat.*got 2\.5"):
        load_policy(tmp_path / "bad.pt")


def test_observation_before_reset_is_a_reftraj_error(bookshelf2: Task) -> None:
    pol = policy_from_state(random_policy_state(bookshelf2))
    q = np.asarray(bookshelf2.start)
    for call in (pol.observation, pol.act):
        with pytest.raises(ConfigError, match=r"call reset\(task\) before") as info:
            call(q, np.zeros_like(q))
        assert isinstance(info.value, ReftrajError) and info.value.input == "reset"
