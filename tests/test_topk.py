"""Tests of reftraj.learners.topk: the top-K episode buffers of self-imitation.

Tolerances: sampling frequencies are compared per bin within 5 binomial standard deviations
over 200,000 draws.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners.protocol import Episode
from reftraj.learners.topk import GoalTopK, TopKEpisodes

OBS, ACT = 3, 2
SETTINGS = settings(max_examples=60, deadline=None)


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def episode(
    ret: float,
    length: int = 3,
    marker: float = 0.0,
    reached: bool = True,
    collided: bool = False,
    goal_index: int = 0,
) -> Episode:
    """An episode of ``length`` steps with return ``ret``; obs[t] = marker + t, action = same."""
    t = np.arange(length + 1, dtype=np.float32) + marker
    rewards = np.full(length, ret / length) if length else np.zeros(0)
    return Episode(
        observations=np.repeat(t[:, None], OBS, axis=1),
        actions=np.repeat(t[:length, None], ACT, axis=1),
        rewards=rewards,
        terminated=reached,
        reached=reached,
        collided=collided,
        goal_index=goal_index,
    )


def stored_markers(buf: TopKEpisodes | GoalTopK) -> set[float]:
    """Markers (first observation) of the stored episodes, read through sample()."""
    obs, act = buf.sample(4000)
    np.testing.assert_array_equal(obs[:, 0], act[:, 0])  # pairs stay aligned
    return {float(m) for m in np.unique(np.floor(obs[:, 0] / 100.0) * 100.0)}


def test_top_k_ordering_and_replacement() -> None:
    buf = TopKEpisodes(3, OBS, ACT, rng())
    assert not buf.ready and len(buf) == 0 and buf.worst_return == -math.inf
    assert buf.offer(episode(5.0, marker=100))
    assert buf.offer(episode(1.0, marker=200))
    assert buf.offer(episode(3.0, marker=300))
    assert buf.ready and buf.returns() == pytest.approx([5.0, 3.0, 1.0])
    assert buf.worst_return == pytest.approx(1.0)
    assert buf.offer(episode(4.0, marker=400))  # better than the worst: replaces it
    assert buf.returns() == pytest.approx([5.0, 4.0, 3.0])
    assert not buf.offer(episode(2.0, marker=500))  # worse than the worst
    assert not buf.offer(episode(10.0, marker=600, collided=True))
    assert not buf.offer(episode(10.0, marker=700, reached=False))
    assert not buf.offer(episode(10.0, length=0, marker=800))  # nothing to imitate
    assert not buf.offer(episode(3.0, marker=900))  # tie with the worst: keep the older
    assert stored_markers(buf) == {100.0, 300.0, 400.0}


def test_top_k_ties_among_the_worst_evict_the_newest() -> None:
    buf = TopKEpisodes(3, OBS, ACT, rng())
    buf.offer(episode(5.0, marker=100))
    buf.offer(episode(2.0, marker=200))
    buf.offer(episode(2.0, marker=300))
    assert buf.offer(episode(4.0, marker=400))
    assert stored_markers(buf) == {100.0, 200.0, 400.0}


@SETTINGS
@given(
    k=st.integers(1, 5),
    offers=st.lists(
        st.tuples(st.integers(-3, 3), st.booleans(), st.booleans()), min_size=0, max_size=25
    ),
)
def test_top_k_keeps_the_k_best_clean_successes_oldest_first_on_ties(
    k: int, offers: list[tuple[int, bool, bool]]
) -> None:
    buf = TopKEpisodes(k, OBS, ACT, rng())
    clean = []
    for age, (ret, reached, collided) in enumerate(offers):
        marker = 100.0 * (age + 1)
        accepted = buf.offer(episode(float(ret), marker=marker, reached=reached, collided=collided))
        if reached and not collided:
            clean.append((-ret, age, marker))
        best = sorted(clean)[:k]
        assert accepted == (reached and not collided and clean[-1] in best)
        assert buf.returns() == [float(-r) for r, _, _ in best]
    if len(buf):
        assert stored_markers(buf) == {m for _, _, m in sorted(clean)[:k]}


def test_top_k_samples_uniformly_over_transitions() -> None:
    buf = TopKEpisodes(2, OBS, ACT, rng(8))
    buf.offer(episode(1.0, length=1, marker=100))
    buf.offer(episode(2.0, length=3, marker=200))
    obs, act = buf.sample(200_000)
    assert obs.shape == (200_000, OBS) and act.shape == (200_000, ACT)
    assert obs.dtype == np.float32 and act.dtype == np.float32
    values, counts = np.unique(obs[:, 0], return_counts=True)
    # obs[T] (the observation after the last action) is never a training pair
    np.testing.assert_array_equal(values, [100.0, 200.0, 201.0, 202.0])
    n, p = 200_000, 0.25
    assert np.all(np.abs(counts - n * p) < 5 * math.sqrt(n * p * (1 - p)))
    np.testing.assert_array_equal(obs[:, 0], act[:, 0])


def test_top_k_bad_input() -> None:
    for bad in (0, -1):
        with pytest.raises(ConfigError, match="k"):
            TopKEpisodes(bad, OBS, ACT, rng())
    buf = TopKEpisodes(2, OBS, ACT, rng())
    with pytest.raises(ConfigError, match="empty"):
        buf.sample(3)
    buf.offer(episode(1.0))
    with pytest.raises(ConfigError, match="batch_size"):
        buf.sample(0)
    ep = episode(1.0)
    with pytest.raises(ConfigError, match=r"episode\.observations"):
        buf.offer(Episode(ep.observations[:-1], ep.actions, ep.rewards, True, True, False))
    with pytest.raises(ConfigError, match=r"episode\.actions"):
        buf.offer(Episode(ep.observations, ep.actions[:, :1], ep.rewards, True, True, False))
    with pytest.raises(ConfigError, match=r"episode\.rewards"):
        buf.offer(Episode(ep.observations, ep.actions, ep.rewards * np.nan, True, True, False))
    assert len(buf) == 1


def test_top_k_state_dict_round_trip_and_corruption() -> None:
    a = TopKEpisodes(3, OBS, ACT, rng(1))
    for i, ret in enumerate([3.0, 1.0, 2.0, 5.0]):
        a.offer(episode(ret, length=i + 1, marker=100 * (i + 1)))
    a.sample(5)
    state = pickle.loads(pickle.dumps(a.state_dict()))
    b = TopKEpisodes(3, OBS, ACT, rng(2))
    b.offer(episode(9.0))
    b.load_state_dict(state)
    assert b.returns() == a.returns()
    for x, y in zip(a.sample(50), b.sample(50), strict=True):
        np.testing.assert_array_equal(x, y)
    # the restored buffer keeps replacing like the original (ages survive)
    assert a.offer(episode(2.0, marker=900)) == b.offer(episode(2.0, marker=900))
    assert a.returns() == b.returns()
    missing = {key: value for key, value in state.items() if key != "observations"}
    with pytest.raises(CheckpointError, match="observations"):
        TopKEpisodes(3, OBS, ACT, rng()).load_state_dict(missing)
    for key, value in [
        ("lengths", np.array([1, 2], np.int64)),
        ("actions", np.zeros((2, ACT), np.float32)),
        ("returns", np.array([1.0, 2.0, 3.0])),  # not sorted best first
        ("k", 4),
    ]:
        with pytest.raises(CheckpointError, match=key):
            TopKEpisodes(3, OBS, ACT, rng()).load_state_dict({**state, key: value})


# ------------------------------------------------------------------------------------------
# top-K per goal


@pytest.mark.parametrize(
    ("n_goals", "k", "required"), [(10, 2, 4), (5, 2, 2), (3, 2, 2), (1, 2, 1)]
)
def test_goal_top_k_ready_at_20_percent(n_goals: int, k: int, required: int) -> None:
    buf = GoalTopK(n_goals, k, OBS, ACT, rng())
    for i in range(required):
        assert not buf.ready
        assert buf.offer(episode(1.0, goal_index=i % n_goals, marker=100 * (i + 1)))
    assert buf.ready and len(buf) == required


def test_goal_top_k_keeps_k_per_goal_and_samples_over_all() -> None:
    buf = GoalTopK(n_goals=3, k=2, obs_dim=OBS, act_dim=ACT, rng=rng(4))
    assert buf.offer(episode(1.0, goal_index=0, marker=100))
    assert buf.offer(episode(2.0, goal_index=0, marker=200))
    assert buf.offer(episode(3.0, goal_index=0, marker=300))  # replaces marker 100
    assert not buf.offer(episode(0.5, goal_index=0, marker=400))
    assert buf.offer(episode(0.5, goal_index=2, marker=500))  # other goal: its own buffer
    assert not buf.offer(episode(9.0, goal_index=1, collided=True))
    assert [len(b) for b in buf.buffers] == [2, 0, 1]
    assert stored_markers(buf) == {200.0, 300.0, 500.0}
    for bad in (3, -1, 1.0):
        with pytest.raises(ConfigError, match="goal_index"):
            buf.offer(episode(1.0, goal_index=bad))  # type: ignore[arg-type]


def test_goal_top_k_bad_config_and_state_round_trip() -> None:
    with pytest.raises(ConfigError, match="n_goals"):
        GoalTopK(0, 2, OBS, ACT, rng())
    with pytest.raises(ConfigError, match="k"):
        GoalTopK(3, 0, OBS, ACT, rng())
    with pytest.raises(ConfigError, match="min_fill"):
        GoalTopK(3, 2, OBS, ACT, rng(), min_fill=0.0)
    with pytest.raises(ConfigError, match="obs_dim"):
        GoalTopK(3, 2)
    with pytest.raises(ConfigError, match="empty"):
        GoalTopK(3, 2, OBS, ACT, rng()).sample(2)
    a = GoalTopK(3, 2, OBS, ACT, rng(1))
    for i in range(5):
        a.offer(episode(float(i), goal_index=i % 3, marker=100 * (i + 1)))
    a.sample(7)
    b = GoalTopK(3, 2, OBS, ACT, rng(2))
    b.offer(episode(5.0, goal_index=1))
    b.load_state_dict(pickle.loads(pickle.dumps(a.state_dict())))
    assert [x.returns() for x in a.buffers] == [x.returns() for x in b.buffers]
    for x, y in zip(a.sample(30), b.sample(30), strict=True):
        np.testing.assert_array_equal(x, y)
    bad = a.state_dict()
    bad["buffers"] = bad["buffers"][:2]
    with pytest.raises(CheckpointError, match="buffers"):
        b.load_state_dict(bad)
    bad = a.state_dict()
    del bad["buffers"][1]["ages"]
    with pytest.raises(CheckpointError, match="ages"):
        b.load_state_dict(bad)


def test_top_k_same_seed_same_samples() -> None:
    def run(seed: int) -> tuple[np.ndarray, np.ndarray]:
        buf = GoalTopK(2, 2, OBS, ACT, rng(seed))
        buf.offer(episode(1.0, length=5, goal_index=0, marker=100))
        buf.offer(episode(1.0, length=4, goal_index=1, marker=200))
        return buf.sample(32)

    np.testing.assert_array_equal(run(3)[0], run(3)[0])
    assert not np.array_equal(run(3)[0], run(4)[0])
