"""Tests of reftraj.learners.replay: uniform and prioritized replay and their checkpoints.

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

from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners.replay import Batch, PrioritizedReplay, UniformReplay
from reftraj.learners.sumtree import SumTree

OBS, ACT = 3, 2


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


def assert_tree_sums(tree: SumTree) -> None:
    """Every internal node of ``tree`` is the sum of its children (rtol 1e-12)."""
    for child, parent in itertools.pairwise(tree.levels()):
        expected = child.reshape(-1, tree.fanout).sum(axis=1)
        np.testing.assert_allclose(parent, expected, rtol=1e-12, atol=0.0)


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
    np.testing.assert_array_equal(buf.tree.leaves(np.arange(4)), pri)
    assert_tree_sums(buf.tree)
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
# the learner's sampling methods (draw, slots, update_from_td, columns)


@pytest.mark.parametrize("cls", [UniformReplay, PrioritizedReplay])
def test_chunked_draws_select_what_sample_draws(cls: type[UniformReplay]) -> None:
    """``sample(b)`` is ``gather(*slots(draw(b)))``, and one ``draw`` for several batches
    gives the batches that consecutive ``sample`` calls give (the priorities unchanged)."""
    a, b = cls(400, OBS, ACT, rng(8)), cls(400, OBS, ACT, rng(8))
    for buf in (a, b):
        fill(buf, 300)
        if isinstance(buf, PrioritizedReplay):
            buf.update_priorities(np.arange(300), np.linspace(0.1, 3.0, 300))
    draws = a.draw(3 * 16)
    out = (np.zeros(16, np.int64), np.zeros(16))
    for j in range(3):
        idx, w = a.slots(draws[j * 16 : (j + 1) * 16], out)
        batch = b.sample(16)
        np.testing.assert_array_equal(idx, batch.indices)
        np.testing.assert_allclose(w, batch.weights, rtol=1e-7)
    obs, act, rew, next_obs, dones = a.columns()
    assert obs.shape == next_obs.shape == (400, OBS) and act.shape == (400, ACT)
    assert dones.shape == (400,)
    np.testing.assert_array_equal(rew[:300], np.arange(300.0))
    np.testing.assert_array_equal(a.gather(idx, w.astype(np.float32)).obs, obs[idx])


def test_update_from_td_is_update_priorities_of_the_largest_error() -> None:
    a = PrioritizedReplay(64, OBS, ACT, rng(1))
    b = PrioritizedReplay(64, OBS, ACT, rng(1))
    for buf in (a, b):
        fill(buf, 50)
    td = rng(2).normal(size=(2, 16)).astype(np.float32)
    idx = np.array([3, 3, 9, 0, 49, 12, 3, 7, 8, 9, 10, 11, 1, 2, 4, 5])  # with repeats
    a.update_from_td(idx, td)
    b.update_priorities(idx, np.abs(td).max(axis=0))
    np.testing.assert_array_equal(a.priorities(), b.priorities())
    assert a.max_priority == b.max_priority
    for bad in (np.nan, np.inf):
        before = a.priorities()
        td[1, 5] = bad
        with pytest.raises(ConfigError, match="td_errors"):
            a.update_from_td(idx, td)
        np.testing.assert_array_equal(a.priorities(), before)


def test_sampling_repairs_a_descent_onto_an_empty_leaf() -> None:
    """Rounding can steer the descent onto a zero-priority leaf; the search then falls back
    to an exact prefix scan. Forced here by overstating an internal node."""
    buf = PrioritizedReplay(64, OBS, ACT, rng(3))
    tree = buf._tree = SumTree(64, fanout=32, top_size=2)  # leaves below a top of 2 nodes
    fill(buf, 2)  # leaves 0 and 1 hold priority 1, the rest 0
    tree._nodes[64] = 10.0  # the first node of the top claims 10 instead of 2
    tree._dirty = True
    idx, w = buf.slots(buf.draw(8))
    assert set(idx.tolist()) <= {0, 1}
    assert idx[-1] == 1  # prefixes beyond the real mass of node 0: the last positive leaf
    np.testing.assert_array_equal(w, 1.0)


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
        np.testing.assert_array_equal(b.tree.leaves(np.arange(len(b))), b.priorities())
        np.testing.assert_array_equal(b.tree.leaves(np.arange(len(b), 10)), 0.0)
        assert math.isclose(b.tree.total, math.fsum(b.priorities()), rel_tol=1e-12)
        assert_tree_sums(b.tree)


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
