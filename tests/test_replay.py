"""Tests of reftraj.learners.replay: sum tree, uniform and prioritized replay, top-K buffers.

Tolerances: sums of float64 priorities are compared with a relative tolerance of 1e-12
(they are recomputed from the children, so only the summation order differs); sampling
frequencies are compared per bin within 5 binomial standard deviations over 200,000 draws
(stratified sampling has a smaller variance than that, so the test is conservative).
"""

from __future__ import annotations

import itertools
import math
import pickle
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners.protocol import Episode
from reftraj.learners.replay import (
    Batch,
    GoalTopK,
    PrioritizedReplay,
    SumTree,
    TopKEpisodes,
    UniformReplay,
)

OBS, ACT = 3, 2
SETTINGS = settings(max_examples=60, deadline=None)


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def fill(buf: UniformReplay, n: int, start: int = 0) -> None:
    """Add n transitions whose obs, action and reward all encode their number."""
    for i in range(start, start + n):
        buf.add(
            np.full(OBS, i, np.float32),
            np.full(ACT, i, np.float32),
            float(i),
            np.full(OBS, i + 0.5, np.float32),
            i % 7 == 0,
        )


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


def check_tree(tree: SumTree, expected_leaves: np.ndarray) -> None:
    """Leaves equal ``expected_leaves``, padding is 0, every node is the sum of its children."""
    levels = tree.levels()
    leaves = levels[0]
    n = tree.capacity
    np.testing.assert_array_equal(leaves[:n], expected_leaves)
    assert np.all(leaves[n:] == 0.0)
    for child, parent in itertools.pairwise(levels):
        sums = child.reshape(-1, tree.fanout).sum(axis=1)
        np.testing.assert_allclose(parent, sums, rtol=1e-12, atol=0.0)
    assert math.isclose(tree.total, math.fsum(expected_leaves), rel_tol=1e-12, abs_tol=0.0)


# ------------------------------------------------------------------------------------------
# sum tree


@SETTINGS
@given(
    capacity=st.integers(1, 300),
    fanout=st.integers(2, 9),
    top_size=st.integers(1, 20),
    data=st.data(),
)
def test_sum_tree_sums_after_random_updates_with_duplicates(
    capacity: int, fanout: int, top_size: int, data: st.DataObject
) -> None:
    tree = SumTree(capacity, fanout=fanout, top_size=top_size)
    ref = np.zeros(capacity)
    seen_max = 0.0
    for _ in range(data.draw(st.integers(1, 5))):
        k = data.draw(st.integers(1, 40))
        idx = data.draw(st.lists(st.integers(0, capacity - 1), min_size=k, max_size=k))
        pri = data.draw(
            st.lists(st.one_of(st.just(0.0), st.floats(1e-6, 1e3)), min_size=k, max_size=k)
        )
        tree.update(np.array(idx), np.array(pri))
        for i, p in zip(idx, pri, strict=True):  # sequential: the last write wins
            ref[i] = p
        seen_max = max(seen_max, *ref[idx])  # overwritten within the batch: never stored
        check_tree(tree, ref)
    assert tree.max_priority == seen_max
    np.testing.assert_array_equal(tree.leaves(np.arange(capacity)), ref)


def test_sum_tree_duplicate_indices_last_write_wins() -> None:
    tree = SumTree(10, fanout=2, top_size=1)
    tree.update(np.array([3, 5, 3, 3, 5]), np.array([1.0, 2.0, 7.0, 4.0, 0.5]))
    expected = np.zeros(10)
    expected[3], expected[5] = 4.0, 0.5
    check_tree(tree, expected)


@pytest.mark.parametrize(("fanout", "top_size"), [(2, 1), (3, 2), (32, 4096)])
def test_find_by_hand(fanout: int, top_size: int) -> None:
    tree = SumTree(4, fanout=fanout, top_size=top_size)
    tree.update(np.arange(4), np.array([1.0, 0.0, 2.0, 3.0]))
    # intervals: leaf 0 [0, 1), leaf 1 empty, leaf 2 [1, 3), leaf 3 [3, 6]
    prefix = np.array([0.0, 0.999, 1.0, 2.999, 3.0, 5.999, 6.0])
    np.testing.assert_array_equal(tree.find(prefix), [0, 0, 2, 2, 3, 3, 3])


@pytest.mark.parametrize(("fanout", "top_size"), [(2, 1), (32, 4096)])
def test_find_at_total_with_trailing_zeros_gives_last_positive_leaf(
    fanout: int, top_size: int
) -> None:
    tree = SumTree(16, fanout=fanout, top_size=top_size)
    tree.update(np.array([0, 1]), np.array([1.0, 2.0]))
    np.testing.assert_array_equal(tree.find(np.array([3.0, 2.5, 0.5])), [1, 1, 0])


@SETTINGS
@given(
    capacity=st.integers(1, 200),
    fanout=st.integers(2, 8),
    top_size=st.integers(1, 16),
    seed=st.integers(0, 2**32 - 1),
)
def test_find_returns_the_leaf_whose_interval_contains_the_prefix(
    capacity: int, fanout: int, top_size: int, seed: int
) -> None:
    g = rng(seed)
    pri = g.exponential(size=capacity) * (g.random(capacity) < 0.7)  # ~30% zeros
    if not pri.any():
        pri[g.integers(capacity)] = 1.0
    tree = SumTree(capacity, fanout=fanout, top_size=top_size)
    tree.update(np.arange(capacity), pri)
    total = tree.total
    prefix = np.concatenate([g.random(50) * total, [0.0, total]])
    leaf = tree.find(prefix)
    upper = np.cumsum(pri)
    lower = upper - pri
    tol = 1e-9 * total
    assert np.all(pri[leaf] > 0.0)
    assert np.all(lower[leaf] <= prefix + tol)
    assert np.all((prefix < upper[leaf] + tol) | (leaf == np.flatnonzero(pri)[-1]))


def test_find_on_a_full_1e5_tree_matches_a_prefix_scan() -> None:
    g = rng(1)
    n = 100_000
    pri = g.random(n) ** 3
    tree = SumTree(n)
    tree.update(np.arange(n), pri)
    tree.update(g.integers(0, n, 5000), g.random(5000))  # a second round, with repeats
    pri = tree.leaves(np.arange(n))
    check_tree(tree, pri)
    prefix = g.random(20_000) * tree.total
    leaf = tree.find(prefix)
    expected = np.searchsorted(np.cumsum(pri), prefix, side="right")
    mismatch = leaf != expected
    # Only rounding at an interval edge may differ, and then by one leaf
    assert mismatch.sum() <= 2
    assert np.all(np.abs(leaf - expected)[mismatch] <= 1)


def test_sum_tree_rejects_bad_input() -> None:
    with pytest.raises(ConfigError, match="capacity"):
        SumTree(0)
    with pytest.raises(ConfigError, match="fanout"):
        SumTree(10, fanout=1)
    tree = SumTree(10)
    with pytest.raises(ConfigError, match="empty"):
        tree.find(np.array([0.0]))
    with pytest.raises(ConfigError, match="indices"):
        tree.update(np.array([10]), np.array([1.0]))
    with pytest.raises(ConfigError, match="indices"):
        tree.update(np.array([-1]), np.array([1.0]))
    with pytest.raises(ConfigError, match="priorities"):
        tree.update(np.array([1]), np.array([-1.0]))
    with pytest.raises(ConfigError, match="priorities"):
        tree.update(np.array([1]), np.array([np.nan]))
    with pytest.raises(ConfigError, match="priorities"):
        tree.update(np.array([1, 2]), np.array([1.0]))
    tree.update(np.array([1]), np.array([2.0]))
    with pytest.raises(ConfigError, match="prefix"):
        tree.find(np.array([2.5]))
    with pytest.raises(ConfigError, match="prefix"):
        tree.find(np.array([-0.1]))


# ------------------------------------------------------------------------------------------
# uniform replay


def test_uniform_batch_shapes_dtypes_and_contents() -> None:
    buf = UniformReplay(50, OBS, ACT, rng())
    fill(buf, 20)
    b = buf.sample(64)
    assert isinstance(b, Batch)
    for name, shape in [
        ("obs", (64, OBS)),
        ("actions", (64, ACT)),
        ("rewards", (64,)),
        ("next_obs", (64, OBS)),
        ("dones", (64,)),
        ("weights", (64,)),
    ]:
        arr = getattr(b, name)
        assert arr.shape == shape and arr.dtype == np.float32, name
    assert b.indices.dtype == np.int64
    np.testing.assert_array_equal(b.weights, 1.0)
    i = b.indices.astype(np.float32)  # transition number == slot (no wrap yet)
    np.testing.assert_array_equal(b.obs, np.repeat(i[:, None], OBS, axis=1))
    np.testing.assert_array_equal(b.actions[:, 0], i)
    np.testing.assert_array_equal(b.rewards, i)
    np.testing.assert_array_equal(b.next_obs[:, 0], i + 0.5)
    np.testing.assert_array_equal(b.dones, (b.indices % 7 == 0).astype(np.float32))


def test_uniform_sampling_is_uniform() -> None:
    buf = UniformReplay(10, OBS, ACT, rng(3))
    fill(buf, 5)
    counts = np.bincount(
        np.concatenate([buf.sample(100).indices for _ in range(2000)]), minlength=10
    )
    n, p = 200_000, 1 / 5
    assert counts[5:].sum() == 0
    assert np.all(np.abs(counts[:5] - n * p) < 5 * math.sqrt(n * p * (1 - p)))


def test_ring_buffer_overwrites_the_oldest() -> None:
    buf = UniformReplay(4, OBS, ACT, rng())
    fill(buf, 6)
    assert len(buf) == 4 and buf.capacity == 4
    b = buf.sample(500)
    # slots 0 and 1 now hold transitions 4 and 5
    np.testing.assert_array_equal(b.rewards, np.array([4, 5, 2, 3], np.float32)[b.indices])
    assert set(b.rewards.tolist()) == {2.0, 3.0, 4.0, 5.0}


def test_add_batch_matches_adding_one_by_one_and_wraps() -> None:
    one, many = UniformReplay(5, OBS, ACT, rng()), UniformReplay(5, OBS, ACT, rng())
    fill(one, 3)
    fill(many, 3)
    fill(one, 9, start=3)  # 12 in total, more than twice the capacity
    i = np.arange(3, 12)
    many.add_batch(
        np.repeat(i[:, None], OBS, 1),
        np.repeat(i[:, None], ACT, 1),
        i.astype(float),
        np.repeat(i[:, None] + 0.5, OBS, 1),
        i % 7 == 0,
    )
    a, b = one.state_dict(), many.state_dict()
    for key in ("obs", "actions", "rewards", "next_obs", "dones", "size", "pos"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_add_rejects_bad_shapes_and_values() -> None:
    buf = UniformReplay(5, OBS, ACT, rng())
    z = np.zeros(OBS, np.float32)
    with pytest.raises(ConfigError, match="obs"):
        buf.add(np.zeros(OBS + 1), np.zeros(ACT), 0.0, z, False)
    with pytest.raises(ConfigError, match="action"):
        buf.add(z, np.zeros(ACT + 1), 0.0, z, False)
    with pytest.raises(ConfigError, match="next_obs"):
        buf.add(z, np.zeros(ACT), 0.0, np.zeros((1, OBS)), False)
    with pytest.raises(ConfigError, match="reward"):
        buf.add(z, np.zeros(ACT), float("nan"), z, False)
    with pytest.raises(ConfigError, match="actions"):
        buf.add_batch(
            np.zeros((2, OBS)), np.zeros((3, ACT)), np.zeros(2), np.zeros((2, OBS)), [0, 0]
        )
    with pytest.raises(ConfigError, match="obs"):
        buf.add_batch(
            np.full((2, OBS), np.inf), np.zeros((2, ACT)), np.zeros(2), np.zeros((2, OBS)), [0, 0]
        )
    assert len(buf) == 0


@pytest.mark.parametrize("cls", [UniformReplay, PrioritizedReplay])
def test_bad_configs(cls: type[UniformReplay]) -> None:
    for bad in (0, -3, 1.5, True, "10"):
        with pytest.raises(ConfigError, match="capacity"):
            cls(bad, OBS, ACT, rng())  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="obs_dim"):
        cls(10, 0, ACT, rng())
    with pytest.raises(ConfigError, match="act_dim"):
        cls(10, OBS, -1, rng())
    with pytest.raises(ConfigError, match="rng"):
        cls(10, OBS, ACT, 0)  # type: ignore[arg-type]
    buf = cls(10, OBS, ACT, rng())
    with pytest.raises(ConfigError, match="empty"):
        buf.sample(4)
    fill(buf, 3)
    for bad in (0, -1, 2.0):
        with pytest.raises(ConfigError, match="batch_size"):
            buf.sample(bad)  # type: ignore[arg-type]


def test_prioritized_bad_hyperparameters() -> None:
    with pytest.raises(ConfigError, match="alpha"):
        PrioritizedReplay(10, OBS, ACT, rng(), alpha=-0.1)
    for beta in (-0.01, 1.01, float("nan")):
        with pytest.raises(ConfigError, match="beta"):
            PrioritizedReplay(10, OBS, ACT, rng(), beta=beta)
    for eps in (0.0, -1e-6):
        with pytest.raises(ConfigError, match="eps"):
            PrioritizedReplay(10, OBS, ACT, rng(), eps=eps)
    buf = PrioritizedReplay(10, OBS, ACT, rng(), alpha=0.0, beta=1.0)  # the edges are fine
    with pytest.raises(ConfigError, match="beta"):
        buf.beta = 2.0


# ------------------------------------------------------------------------------------------
# prioritized replay


def test_prioritized_sampling_proportions() -> None:
    alpha, eps = 0.6, 1e-6
    buf = PrioritizedReplay(16, OBS, ACT, rng(7), alpha=alpha, eps=eps)
    fill(buf, 10)
    td = np.array([0.0, 0.1, 0.5, 1.0, 2.0, 3.0, 5.0, 0.01, 8.0, 0.3])
    buf.update_priorities(np.arange(10), td)
    p = (np.abs(td) + eps) ** alpha
    expected = p / p.sum()
    counts = np.bincount(
        np.concatenate([buf.sample(100).indices for _ in range(2000)]), minlength=16
    )
    n = 200_000
    assert counts[10:].sum() == 0  # empty slots are never drawn
    sigma = np.sqrt(n * expected * (1 - expected))
    assert np.all(np.abs(counts[:10] - n * expected) < 5 * sigma), (counts[:10], n * expected)


def test_importance_weights_by_hand() -> None:
    # alpha = beta = 1: P = (1/4, 3/4), N = 2, (N P)^-1 = (2, 2/3) -> normalised (1, 1/3)
    buf = PrioritizedReplay(4, OBS, ACT, rng(11), alpha=1.0, beta=1.0, eps=1e-12)
    fill(buf, 2)
    buf.update_priorities(np.array([0, 1]), np.array([1.0, -3.0]))
    seen = set()
    for _ in range(50):
        b = buf.sample(2)
        # stratified: segment [2, 4) always lands on transition 1
        assert b.indices[1] == 1
        if b.indices[0] == 0:
            np.testing.assert_allclose(b.weights, [1.0, 1 / 3], rtol=1e-6)
        else:
            np.testing.assert_allclose(b.weights, [1.0, 1.0], rtol=1e-6)
        seen.add(int(b.indices[0]))
    assert seen == {0, 1}


def test_importance_weights_match_the_formula() -> None:
    alpha, beta, eps = 0.6, 0.4, 1e-6
    buf = PrioritizedReplay(8, OBS, ACT, rng(5), alpha=alpha, beta=beta, eps=eps)
    fill(buf, 5)
    td = np.array([0.2, 1.0, 4.0, 0.05, 2.0])
    buf.update_priorities(np.arange(5), td)
    p = (np.abs(td) + eps) ** alpha
    prob = p / p.sum()
    for _ in range(20):
        b = buf.sample(6)
        w = (5 * prob[b.indices]) ** -beta
        np.testing.assert_allclose(b.weights, w / w.max(), rtol=1e-6)
        assert b.weights.max() == 1.0
    np.testing.assert_allclose(buf.priorities(), p, rtol=1e-12)


def test_new_transitions_get_the_max_priority() -> None:
    alpha, eps = 0.6, 1e-6
    buf = PrioritizedReplay(8, OBS, ACT, rng(), alpha=alpha, eps=eps)
    fill(buf, 3)
    np.testing.assert_array_equal(buf.priorities(), 1.0)  # p_1 = 1 (Schaul et al.)
    buf.update_priorities(np.arange(3), np.array([0.1, 9.0, 0.2]))
    top = (9.0 + eps) ** alpha
    assert buf.max_priority == pytest.approx(top, rel=1e-12)
    buf.update_priorities(np.array([1]), np.array([0.0]))  # lowering it keeps the maximum
    fill(buf, 1, start=3)
    i = np.arange(5, 8)
    buf.add_batch(np.zeros((3, OBS)), np.zeros((3, ACT)), np.zeros(3), np.zeros((3, OBS)), i > 0)
    pri = buf.priorities()
    assert pri[3] == pytest.approx(top, rel=1e-12)
    np.testing.assert_allclose(pri[4:], top, rtol=1e-12)
    assert pri[1] == pytest.approx(eps**alpha, rel=1e-12)


def test_prioritized_ring_overwrite_resets_the_tree_leaf() -> None:
    buf = PrioritizedReplay(4, OBS, ACT, rng())
    fill(buf, 4)
    buf.update_priorities(np.arange(4), np.array([3.0, 0.001, 0.001, 0.001]))
    assert buf.priorities()[0] > 1.0
    small = buf.priorities()[1]
    fill(buf, 2, start=4)  # overwrites slots 0 and 1 with max priority
    pri = buf.priorities()
    np.testing.assert_allclose(pri[:2], buf.max_priority)
    assert pri[2] == small
    check_tree(buf.tree, pri)
    b = buf.sample(200)
    np.testing.assert_array_equal(b.rewards, np.array([4, 5, 2, 3], np.float32)[b.indices])


def test_update_priorities_validation_and_duplicates() -> None:
    alpha, eps = 0.6, 1e-6
    buf = PrioritizedReplay(8, OBS, ACT, rng(), alpha=alpha, eps=eps)
    fill(buf, 4)
    buf.update_priorities(np.array([2, 0, 2]), np.array([1.0, 0.5, 5.0]))
    assert buf.priorities()[2] == pytest.approx((5.0 + eps) ** alpha)
    with pytest.raises(ConfigError, match="indices"):
        buf.update_priorities(np.array([4]), np.array([1.0]))  # slot not filled yet
    with pytest.raises(ConfigError, match="indices"):
        buf.update_priorities(np.array([-1]), np.array([1.0]))
    with pytest.raises(ConfigError, match="indices"):
        buf.update_priorities(np.array([0.0]), np.array([1.0]))
    with pytest.raises(ConfigError, match="td_errors"):
        buf.update_priorities(np.array([0, 1]), np.array([1.0]))
    with pytest.raises(ConfigError, match="td_errors"):
        buf.update_priorities(np.array([0]), np.array([np.nan]))
    UniformReplay(4, OBS, ACT, rng()).update_priorities(np.array([0]), np.array([1.0]))  # no-op


def test_uniform_priorities_when_alpha_is_zero() -> None:
    buf = PrioritizedReplay(8, OBS, ACT, rng(2), alpha=0.0)
    fill(buf, 8)
    buf.update_priorities(np.arange(8), np.arange(8.0) * 10)
    b = buf.sample(8)
    np.testing.assert_array_equal(b.indices, np.arange(8))  # stratified over equal masses
    np.testing.assert_array_equal(b.weights, 1.0)


@pytest.mark.parametrize("cls", [UniformReplay, PrioritizedReplay])
def test_same_seed_same_samples(cls: type[UniformReplay]) -> None:
    def run(seed: int) -> list[np.ndarray]:
        buf = cls(32, OBS, ACT, rng(seed))
        fill(buf, 20)
        out = []
        for step in range(5):
            b = buf.sample(16)
            buf.update_priorities(b.indices, np.sin(b.indices + step))
            out += [b.indices, b.weights]
        return out

    a, b, c = run(4), run(4), run(5)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y) for x, y in zip(a, c, strict=True))


# ------------------------------------------------------------------------------------------
# checkpoints of the transition buffers


def continue_sampling(buf: UniformReplay, steps: int = 6) -> list[np.ndarray]:
    out = []
    for step in range(steps):
        b = buf.sample(8)
        buf.update_priorities(b.indices, np.cos(b.indices * (step + 1)))
        fill(buf, 1, start=100 + step)
        out += [b.indices, b.obs, b.weights]
    return out


@pytest.mark.parametrize("cls", [UniformReplay, PrioritizedReplay])
@pytest.mark.parametrize("n", [0, 5, 13])  # empty, partly filled, wrapped
def test_state_dict_round_trip_gives_identical_future_samples(
    cls: type[UniformReplay], n: int
) -> None:
    a = cls(10, OBS, ACT, rng(1))
    fill(a, n)
    if n:
        b0 = a.sample(4)
        a.update_priorities(b0.indices, np.arange(4.0))
    state = pickle.loads(pickle.dumps(a.state_dict()))
    b = cls(10, OBS, ACT, rng(99))
    fill(b, 7)  # junk that must disappear
    b.load_state_dict(state)
    assert len(b) == len(a)
    if n == 0:
        fill(a, 2)
        fill(b, 2)
    for x, y in zip(continue_sampling(a), continue_sampling(b), strict=True):
        np.testing.assert_array_equal(x, y)
    if isinstance(b, PrioritizedReplay):
        check_tree(b.tree, b.tree.leaves(np.arange(10)))


def test_state_dict_survives_the_checkpoint_format() -> None:
    from reftraj.learners.checkpoint import from_storable, to_storable

    a = PrioritizedReplay(10, OBS, ACT, rng(1))
    fill(a, 6)
    a.update_priorities(np.arange(3), np.array([1.0, 2.0, 3.0]))
    b = PrioritizedReplay(10, OBS, ACT, rng(2))
    b.load_state_dict(from_storable(to_storable(a.state_dict())))
    np.testing.assert_array_equal(a.sample(20).indices, b.sample(20).indices)


def corrupt(state: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    bad = dict(state)
    if value is KeyError:
        del bad[key]
    else:
        bad[key] = value
    return bad


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("obs", KeyError),
        ("rng", KeyError),
        ("priorities", KeyError),
        ("obs", np.zeros((6, OBS + 1), np.float32)),
        ("actions", np.zeros((5, ACT), np.float32)),
        ("rewards", [0.0] * 6),
        ("next_obs", np.full((6, OBS), np.nan, np.float32)),
        ("capacity", 11),
        ("obs_dim", OBS + 1),
        ("size", 20),
        ("pos", 3),
        ("rng", {"bit_generator": "PCG64", "state": "garbage"}),
        ("priorities", np.zeros(6)),
        ("priorities", np.ones(7)),
        ("alpha", 0.7),
        ("beta", 1.5),
        ("max_priority", -1.0),
    ],
)
def test_corrupted_state_dict_raises_checkpoint_error_naming_the_key(key: str, value: Any) -> None:
    a = PrioritizedReplay(10, OBS, ACT, rng(1))
    fill(a, 6)
    b = PrioritizedReplay(10, OBS, ACT, rng(2))
    fill(b, 2)
    before = b.state_dict()
    with pytest.raises(CheckpointError, match=key) as info:
        b.load_state_dict(corrupt(a.state_dict(), key, value))
    assert info.value.input == key
    after = b.state_dict()  # nothing changed
    for k in before:
        if k != "rng":
            np.testing.assert_array_equal(before[k], after[k])
    assert before["rng"] == after["rng"]


def test_uniform_state_dict_needs_no_priorities_and_rejects_non_dicts() -> None:
    a = UniformReplay(10, OBS, ACT, rng(1))
    fill(a, 3)
    UniformReplay(10, OBS, ACT, rng(2)).load_state_dict(a.state_dict())
    with pytest.raises(CheckpointError):
        UniformReplay(10, OBS, ACT, rng(2)).load_state_dict([1, 2])  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------
# top-K episodes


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
    for key, value in [
        ("observations", KeyError),
        ("lengths", np.array([1, 2], np.int64)),
        ("actions", np.zeros((2, ACT), np.float32)),
        ("returns", np.array([1.0, 2.0, 3.0])),  # not sorted best first
        ("k", 4),
    ]:
        with pytest.raises(CheckpointError, match=key):
            TopKEpisodes(3, OBS, ACT, rng()).load_state_dict(corrupt(state, key, value))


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
