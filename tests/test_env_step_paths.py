"""ReachEnv.step's one-plant-step path and its action-repeat loop give the same numbers.

With ``action_repeat`` = 1 a step takes the short path of :func:`reftraj.env.stepping.run_action`
(no accumulation); with k = 3 the loop. Three steps of the first with one action are one step of
the second: same observations, the reward and the reward terms summed in the same order, the
same flags and measures, bit for bit, over whole episodes (one arriving, one truncated).
"""

from __future__ import annotations

import numpy as np
import pytest

from reftraj.env import EnvConfig, ReachEnv
from reftraj.env.reward import INFO_KEYS
from reftraj.planning.reference import plan_reference
from reftraj.tasks import make_task


@pytest.fixture(scope="module")
def bs1():
    task = make_task("bookshelf-1")
    return task, plan_reference(task, np.random.default_rng(0)).path


@pytest.mark.parametrize(("seed", "towards"), [(0, True), (1, False)])
def test_repeat_one_and_three_agree_bit_for_bit(bs1, seed: int, towards: bool) -> None:
    task, ref = bs1
    k, n = 3, 40
    held = ReachEnv(task, ref, EnvConfig(action_repeat=k, p_reset=0.0, max_steps=n))
    plain = ReachEnv(task, ref, EnvConfig(p_reset=0.0, max_steps=k * n))
    held.reset(seed=seed)
    plain.reset(seed=seed)
    rng = np.random.default_rng(seed)
    # straight at the goal with noise (the episode arrives) or at random (it is truncated)
    done = False
    while not done:
        a = rng.uniform(-1.0, 1.0, task.robot.nq)
        if towards:
            d = (task.goal - held.sim.q) / task.robot.limits.velocity
            a = d / np.max(np.abs(d)) + 0.3 * a
        a = np.clip(a, -1.0, 1.0).astype(np.float32)
        obs, r, term, trunc, info = held.step(a)
        rs, infos = [], []
        for _ in range(k):
            obs1, r1, term1, _, info1 = plain.step(a)
            rs.append(r1)
            infos.append(info1)
            if term1:
                break
        np.testing.assert_array_equal(obs, obs1)
        total = rs[0]
        for x in rs[1:]:
            total += x
        assert r == total and term == term1
        for key in INFO_KEYS:
            s = infos[0][key]
            for i in infos[1:]:
                s += i[key]
            assert info[key] == s, key
        assert info["progress"] == sum(i["progress"] for i in infos)
        assert info["path_distance"] == max(i["path_distance"] for i in infos)
        assert info["goal_distance"] == infos[-1]["goal_distance"]
        for key in ("collision", "limit_hit"):
            assert info[key] == any(i[key] for i in infos), key
        for key in ("reached", "is_success", "episode_collision"):
            assert info[key] == infos[-1][key], key
        assert set(info) == set(infos[-1])
        done = term or trunc
    assert term == towards and trunc == (not towards)
    assert held.episode_plant_steps == plain.episode_plant_steps
    np.testing.assert_array_equal(held.episode_path().waypoints, plain.episode_path().waypoints)
