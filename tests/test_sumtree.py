"""Tests of reftraj.learners.sumtree: the vectorized sum tree of prioritized replay.

Tolerances: sums of float64 priorities are compared with a relative tolerance of 1e-12
(they are recomputed from the children, so only the summation order differs); a tree rebuilt
from its leaves equals the incrementally updated one bit for bit.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from reftraj.errors import ConfigError
from reftraj.learners.sumtree import SumTree

SETTINGS = settings(max_examples=60, deadline=None)


def rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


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


def test_restore_replaces_all_leaves_and_the_maximum() -> None:
    tree = SumTree(40, fanout=4, top_size=3)
    tree.update(np.arange(40), np.full(40, 9.0))
    new = rng(2).random(25) + 0.1
    tree.restore(new)
    expected = np.concatenate([new, np.zeros(15)])
    check_tree(tree, expected)
    assert tree.max_priority == new.max()
    np.testing.assert_array_equal(tree.find(np.array([tree.total])), [24])
    tree.restore(np.zeros(0))
    check_tree(tree, np.zeros(40))
    assert tree.max_priority == 0.0


@pytest.mark.parametrize(
    ("capacity", "fanout", "top_size"),
    [(1, 2, 1), (37, 3, 2), (300, 2, 4), (1000, 7, 10), (100_000, 32, 4096)],
)
def test_a_rebuilt_tree_is_the_updated_tree_bit_for_bit(
    capacity: int, fanout: int, top_size: int
) -> None:
    """Every node is its children's sum added in order, after updates as after a rebuild
    from the leaves (what a resumed run's sampling relies on), and so is every search."""
    g = rng(capacity)
    tree = SumTree(capacity, fanout=fanout, top_size=top_size)
    for _ in range(6):
        k = int(g.integers(1, 200))
        idx = g.integers(0, capacity, k)
        tree.update(idx, g.exponential(size=k) ** 3 * (g.random(k) < 0.8))  # some zeros
    pri = tree.leaf_values(capacity)
    rebuilt = SumTree(capacity, fanout=fanout, top_size=top_size)
    rebuilt.restore(pri[: int(np.flatnonzero(pri)[-1]) + 1] if pri.any() else pri[:0])
    for x, y in zip(tree.levels(), rebuilt.levels(), strict=True):
        assert x.tobytes() == y.tobytes()
    assert tree.prefix_sums().tobytes() == rebuilt.prefix_sums().tobytes()
    if tree.total > 0:
        prefix = g.random(100) * tree.total
        np.testing.assert_array_equal(tree.find(prefix), rebuilt.find(prefix))


def test_update_finite_refuses_nan_and_inf_and_changes_nothing() -> None:
    tree = SumTree(50, fanout=4, top_size=3)
    tree.update(np.arange(50), np.linspace(0.1, 5.0, 50))
    before = [lv.copy() for lv in tree.levels()]
    for bad in (np.nan, np.inf):
        assert not tree.assign(np.array([3, 4, 4]), np.array([1.0, bad, 2.0]))
        for x, y in zip(tree.levels(), before, strict=True):
            np.testing.assert_array_equal(x, y)
        assert tree.max_priority == 5.0
    assert tree.assign(np.array([7, 3, 7]), np.array([9.0, 1.0, 6.0]))  # repeats
    assert tree.leaves(np.array([3, 7])).tolist() == [1.0, 6.0]
    assert tree.max_priority == 6.0
