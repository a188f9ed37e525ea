"""Tests of the TD3 learner (reftraj.learners.td3), its networks (reftraj.learners.networks)
and the fast engine's hand-written passes (reftraj.learners.engine.passes).

Numerical tolerances: float32 networks; hand-written gradients agree with autograd to 1e-5
(relative to the gradient's scale). The fast engine against the reference over whole updates:
tests/test_learner_engine.py.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import torch

from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners.checkpoint import load_checkpoint, save_checkpoint
from reftraj.learners.engine.kernels import _bc_grad_kernel
from reftraj.learners.engine.passes import ActorPass, Q1Pass, TwinPass
from reftraj.learners.networks import Actor, FlatAdam, TwinCritic, numpy_actor
from reftraj.learners.protocol import Episode, Learner, Policy, make_learner
from reftraj.learners.replay import PrioritizedReplay, UniformReplay
from reftraj.learners.td3 import TD3, q_filtered_bc_loss, td_target
from reftraj.learners.td3_config import TD3Config
from reftraj.learners.topk import GoalTopK, TopKEpisodes

OBS, ACT = 4, 2


def small_config(**kw: Any) -> TD3Config:
    base: dict[str, Any] = {"buffer_size": 2000, "start_steps": 0, "top_k": 2}
    base.update(kw)
    return TD3Config(**base)


def fill(learner: TD3, n: int, rng: np.random.Generator) -> None:
    """``n`` random transitions through observe()."""
    o, a = learner.obs_dim, learner.act_dim
    for _ in range(n):
        learner.observe(
            rng.uniform(-1, 1, o).astype(np.float32),
            rng.uniform(-1, 1, a).astype(np.float32),
            float(rng.normal()),
            rng.uniform(-1, 1, o).astype(np.float32),
            bool(rng.random() < 0.05),
        )


def clean_episode(
    rng: np.random.Generator, o: int, a: int, t: int = 30, ret: float = 1.0, goal: int = 0
) -> Episode:
    return Episode(
        rng.uniform(-1, 1, (t + 1, o)).astype(np.float32),
        rng.uniform(-1, 1, (t, a)).astype(np.float32),
        np.full(t, ret / t),
        terminated=True,
        reached=True,
        collided=False,
        goal_index=goal,
    )


def ready_learner(seed: int = 0, **kw: Any) -> TD3:
    """A learner with 300 transitions and a ready top-K buffer (when self-imitating)."""
    learner = TD3(OBS, ACT, small_config(**kw), seed=seed)
    rng = np.random.default_rng(100 + seed)
    fill(learner, 300, rng)
    for k in range(learner.config.top_k):
        learner.end_episode(clean_episode(rng, OBS, ACT, ret=1.0 + k))
    return learner


def np_mlp(x: np.ndarray, layers: list[tuple[np.ndarray, np.ndarray]], tanh: bool) -> np.ndarray:
    """float64 NumPy forward of an MLP (ReLU hidden layers)."""
    h = x.astype(np.float64)
    for k, (w, b) in enumerate(layers):
        h = h @ w.astype(np.float64) + b.astype(np.float64)
        if k < len(layers) - 1:
            h = np.maximum(h, 0.0)
    return np.tanh(h) if tanh else h


def flats(learner: TD3) -> list[torch.Tensor]:
    return [
        learner.actor.flat.detach().clone(),
        learner.critic.flat.detach().clone(),
        learner.actor_target.clone(),
        learner.critic_target.clone(),
        learner.actor_opt.exp_avg.clone(),
        learner.critic_opt.exp_avg_sq.clone(),
    ]


def all_equal(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


# ------------------------------------------------------------------------------ networks
def test_network_shapes_and_stacked_layout() -> None:
    g = torch.Generator().manual_seed(0)
    actor = Actor(12, 6, (128, 64), generator=g)
    critic = TwinCritic(12, 6, (128, 64), generator=g)
    assert actor.flat.shape == (12 * 128 + 128 + 128 * 64 + 64 + 64 * 6 + 6,)
    layers = critic.layers()
    assert [tuple(w.shape) for w, _ in layers] == [(2, 18, 128), (2, 128, 64), (2, 64, 1)]
    assert [tuple(b.shape) for _, b in layers] == [(2, 1, 128), (2, 1, 64), (2, 1, 1)]
    obs, act = torch.rand(5, 12) * 2 - 1, torch.rand(5, 6) * 2 - 1
    y = actor(obs)
    assert y.shape == (5, 6) and bool((y.abs() <= 1).all())
    q = critic(obs, act)
    assert q.shape == (2, 5, 1)
    # the two critics are different networks, and q1() is the first of them
    assert not torch.allclose(q[0], q[1])
    torch.testing.assert_close(critic.q1(obs, act), q[0])
    # init bound: uniform in +-1/sqrt(fan_in)
    w0 = layers[0][0]
    assert float(w0.abs().max()) <= 1 / math.sqrt(18) + 1e-7


def test_init_uses_the_given_generator_only() -> None:
    torch.manual_seed(123)
    before = torch.random.get_rng_state()
    a = Actor(3, 2, (8,), generator=torch.Generator().manual_seed(5))
    b = Actor(3, 2, (8,), generator=torch.Generator().manual_seed(5))
    assert torch.equal(a.flat, b.flat)
    assert torch.equal(before, torch.random.get_rng_state())


def _autograd_flat_grad(loss: torch.Tensor, flat: torch.nn.Parameter) -> torch.Tensor:
    (g,) = torch.autograd.grad(loss, flat)
    return g


def _close(a: torch.Tensor, b: torch.Tensor, tol: float = 1e-5) -> None:
    scale = max(1.0, float(b.abs().max()))
    assert float((a - b).abs().max()) <= tol * scale, float((a - b).abs().max())


@pytest.mark.parametrize("hidden", [(128, 64), (7,), (9, 5, 3)])
def test_actor_hand_gradients_match_autograd(hidden: tuple[int, ...]) -> None:
    g = torch.Generator().manual_seed(1)
    actor = Actor(OBS, ACT, hidden, generator=g)
    x = torch.rand(33, OBS, generator=g) * 2 - 1
    gy = torch.randn(33, ACT, generator=g)
    ref = _autograd_flat_grad((actor(x) * gy).sum(), actor.flat)
    grad = torch.zeros_like(actor.flat.detach())
    out = torch.empty(33, ACT)
    p = ActorPass(actor.layers(), x, out, actor.layout.views(grad))
    y = p.forward()
    torch.testing.assert_close(y, actor(x).detach(), rtol=0, atol=1e-6)
    p.backward(gy)
    _close(grad, ref)


@pytest.mark.parametrize("hidden", [(128, 64), (6,), (9, 5, 3)])
def test_twin_critic_hand_gradients_match_autograd(hidden: tuple[int, ...]) -> None:
    g = torch.Generator().manual_seed(2)
    critic = TwinCritic(OBS, ACT, hidden, generator=g)
    s = torch.rand(21, OBS, generator=g) * 2 - 1
    a = torch.rand(21, ACT, generator=g) * 2 - 1
    gq = torch.randn(2, 21, 1, generator=g)
    ref = _autograd_flat_grad((critic(s, a) * gq).sum(), critic.flat)
    x = torch.cat([s, a], 1)
    grad = torch.zeros_like(critic.flat.detach())
    p = TwinPass(critic.layers(), x, critic.layout.views(grad))
    torch.testing.assert_close(p.forward(), critic(s, a).detach(), rtol=0, atol=1e-6)
    p.backward(gq)
    _close(grad, ref)
    # only critic 1 is touched by a gradient on q[0]
    gq1 = gq.clone()
    gq1[1] = 0
    p.forward()
    p.backward(gq1)
    second = [gw[1] for gw, _ in critic.layout.views(grad)]
    assert all(float(t.abs().max()) == 0.0 for t in second)


@pytest.mark.parametrize("hidden", [(128, 64), (6,), (9, 5, 3)])
def test_q1_action_gradient_matches_autograd(hidden: tuple[int, ...]) -> None:
    g = torch.Generator().manual_seed(3)
    critic = TwinCritic(OBS, ACT, hidden, generator=g)
    s = torch.rand(30, OBS, generator=g) * 2 - 1
    a = (torch.rand(30, ACT, generator=g) * 2 - 1).requires_grad_(True)
    rows, scale = 12, -0.25
    (ref,) = torch.autograd.grad(scale * critic.q1(s, a)[:rows].sum(), a)
    x = torch.cat([s, a.detach()], 1)
    p = Q1Pass(critic.layers(), x, OBS, rows)
    torch.testing.assert_close(p.forward(), critic.q1(s, a).detach(), rtol=0, atol=1e-6)
    out = torch.empty(rows, ACT)
    p.action_grad(scale, out)
    _close(out, ref[:rows])


@pytest.mark.parametrize("hidden", [(128, 64), (5,)])
def test_numpy_actor_matches_the_torch_actor_and_shares_its_parameters(
    hidden: tuple[int, ...],
) -> None:
    g = torch.Generator().manual_seed(6)
    actor = Actor(OBS, ACT, hidden, generator=g)
    flat = actor.flat.detach()
    act = numpy_actor(flat.numpy(), actor.layout.sizes)
    obs = (torch.rand(OBS, generator=g) * 2 - 1).numpy()
    with torch.no_grad():
        ref = actor(torch.from_numpy(obs)[None])[0].numpy()
    out = act(obs)
    assert out.shape == (ACT,) and out.dtype == np.float32
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-6)
    with torch.no_grad():
        flat.mul_(0.5)  # an in-place change of the parameters is seen (a view, not a copy)
        ref2 = actor(torch.from_numpy(obs)[None])[0].numpy()
    assert not np.allclose(ref2, ref)
    np.testing.assert_allclose(act(obs), ref2, rtol=0, atol=1e-6)


@pytest.mark.parametrize("mode", ["fused", "ops"])
def test_flat_adam_matches_torch_adam(mode: str) -> None:
    g = torch.Generator().manual_seed(4)
    p0 = torch.randn(50, generator=g)
    ref = torch.nn.Parameter(p0.clone())
    opt = torch.optim.Adam([ref], lr=1e-2, eps=1e-8)
    mine = p0.clone()
    adam = FlatAdam(mine, 1e-2, mode=mode)
    for _ in range(5):
        grad = torch.randn(50, generator=g)
        ref.grad = grad.clone()
        opt.step()
        adam.grad.copy_(grad)
        adam.step()
    torch.testing.assert_close(mine, ref.detach(), rtol=1e-6, atol=1e-6)
    assert float(adam.step_t) == 5.0


def test_flat_adam_rejects_bad_settings() -> None:
    with pytest.raises(ConfigError, match="lr"):
        FlatAdam(torch.zeros(3), 0.0)
    for mode in ("sgd", "tensor"):
        with pytest.raises(ConfigError, match="mode"):
            FlatAdam(torch.zeros(3), 1e-3, mode=mode)


# ------------------------------------------------------------------------------ the TD3 math
def _set(view: torch.Tensor, values: Any) -> None:
    view.copy_(torch.as_tensor(np.asarray(values, dtype=np.float32)).reshape(view.shape))


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_target_matches_hand_calculation(engine: str) -> None:
    """y = r + gamma (1 - d) min_k Q_k'(s', clip(pi'(s') + clip(noise, -c, c), -1, 1)): the
    pure function, and what a critic step of either engine computes."""
    cfg = small_config(hidden=(2,), batch_size=4, gamma=0.9, noise_clip=0.5, engine=engine)
    learner = TD3(2, 1, cfg, seed=0)
    # target actor: pi'(s) = tanh(relu(s W1 + b1) W2 + b2)
    aw1, ab1 = np.array([[1.0, -1.0], [0.5, 2.0]]), np.array([0.0, 0.1])
    aw2, ab2 = np.array([[2.0], [-1.0]]), np.array([0.3])
    (w1, b1), (w2, b2) = learner.actor.layout.views(learner.actor_target)
    for v, val in ((w1, aw1), (b1, ab1), (w2, aw2), (b2, ab2)):
        _set(v, val)
    # target critics: Q_k'(s, a) = relu([s, a] C1_k + c1_k) C2_k + c2_k
    cw1 = np.array([[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]], [[0.5, -0.5], [1.0, 0.0], [2.0, -1.0]]])
    cb1 = np.array([[[0.1, 0.2]], [[0.0, 0.5]]])
    cw2 = np.array([[[1.0], [2.0]], [[-1.0], [3.0]]])
    cb2 = np.array([[[0.0]], [[0.25]]])
    (v1, u1), (v2, u2) = learner.critic.layout.views(learner.critic_target)
    for v, val in ((v1, cw1), (u1, cb1), (v2, cw2), (u2, cb2)):
        _set(v, val)
    s2 = np.array([[0.5, 0.5], [-1.0, 0.2], [0.9, -0.3], [0.0, 1.0]])
    r = np.array([1.0, -0.5, 0.25, 2.0])
    d = np.array([0.0, 1.0, 0.0, 0.0])
    noise = np.array([[0.9], [-0.2], [-0.7], [0.1]])  # 0.9 and -0.7 are clipped to +-0.5
    # by hand
    pi = np.tanh(np.maximum(s2 @ aw1 + ab1, 0) @ aw2 + ab2)
    a2 = np.clip(pi + np.clip(noise, -0.5, 0.5), -1, 1)
    xin = np.concatenate([s2, a2], 1)
    q = [np.maximum(xin @ cw1[k] + cb1[k], 0) @ cw2[k] + cb2[k] for k in range(2)]
    y = r[:, None] + 0.9 * (1 - d[:, None]) * np.minimum(q[0], q[1])
    assert np.any(pi + 0.5 > 1)  # the action clip is exercised
    assert not np.allclose(q[0], q[1])  # the min of the two critics differs from either alone

    def f32(x: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(x.astype(np.float32))

    got = td_target(
        lambda s: learner.actor(s, flat=learner.actor_target),
        lambda s, a: learner.critic(s, a, flat=learner.critic_target),
        f32(s2),
        f32(r[:, None]),
        f32(d[:, None]),
        f32(np.clip(noise, -0.5, 0.5)),
        0.9,
    )
    np.testing.assert_allclose(got.numpy(), y, rtol=0, atol=1e-5)
    # a critic step on these transitions: its TD errors are Q(s, a) - y
    replay = UniformReplay(8, 2, 1, np.random.default_rng(0))
    s, a = np.zeros((4, 2)), np.full((4, 1), 0.3)
    replay.add_batch(s, a, r, s2, d)
    with torch.no_grad():
        q_sa = learner.critic(f32(s), f32(a)).numpy()[:, :, 0]
    idx = np.arange(4)
    td, _, _ = learner.engine.critic_step(replay, idx, np.ones(4), np.clip(noise, -0.5, 0.5))
    np.testing.assert_allclose(td, q_sa - y[:, 0], rtol=0, atol=1e-5)


def test_q_filtered_bc_loss_by_hand() -> None:
    """The Q-filter keeps the samples whose stored action the critic rates higher; the loss
    is their mean squared action error (filtered-out samples count as zero) and only they
    carry a gradient."""
    s = torch.zeros(4, 1)
    a = torch.tensor([[0.9], [-0.9], [0.8], [-0.7]])
    pi = torch.tensor([[0.1], [0.2], [-0.1], [0.0]], requires_grad=True)

    def q1(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return act + obs  # increasing in the action: rows 0 and 2 pass

    loss, kept = q_filtered_bc_loss(q1, s, a, pi, q_filter=True)
    assert float(kept) == 0.5
    assert float(loss.detach()) == pytest.approx((0.8**2 + 0.9**2) / 4, rel=1e-6)
    (grad,) = torch.autograd.grad(loss, pi)
    np.testing.assert_allclose(grad.numpy()[:, 0], [2 * -0.8 / 4, 0.0, 2 * -0.9 / 4, 0.0], 1e-6)
    loss_all, kept_all = q_filtered_bc_loss(q1, s, a, pi, q_filter=False)
    assert float(kept_all) == 1.0
    assert float(loss_all.detach()) == pytest.approx(
        float(((pi - a) ** 2).mean().detach()), rel=1e-6
    )


# ------------------------------------------------------------------------------ the learner
def test_learner_protocol_and_variants_run() -> None:
    for kw in ({}, {"prioritized": False, "self_imitation": False}, {"q_filter": False}):
        learner = ready_learner(**kw)
        assert isinstance(learner, Learner)
        assert isinstance(
            learner.replay, PrioritizedReplay if kw.get("prioritized", True) else UniformReplay
        )
        out = learner.update(6)
        assert set(out) == {"critic_loss", "actor_loss", "bc_loss", "q_filter_fraction", "q_mean"}
        assert all(math.isfinite(v) for v in out.values())
        assert learner.grad_steps == 6
        if kw.get("self_imitation", True):
            assert isinstance(learner.top_k, TopKEpisodes) and learner.self_imitating
            assert 0.0 <= out["q_filter_fraction"] <= 1.0
            if not kw.get("q_filter", True):
                assert out["q_filter_fraction"] == 1.0
        else:
            assert learner.top_k is None and out["bc_loss"] == 0.0


def test_update_restores_the_denormal_and_thread_settings() -> None:
    def flushed() -> bool:
        return float(torch.tensor([1e-39]).mul_(1.0)) == 0.0

    threads = torch.get_num_threads()
    assert not flushed()
    learner = ready_learner(num_threads=1, flush_denormal=True)
    learner.update(2)
    assert not flushed() and torch.get_num_threads() == threads
    torch.set_flush_denormal(True)
    try:
        learner.update(2)
        assert flushed()  # a setting made by the caller is kept
    finally:
        torch.set_flush_denormal(False)


def test_update_waits_for_a_batch_and_counts_steps() -> None:
    learner = TD3(OBS, ACT, small_config(batch_size=50, updates_per_step=0.5), seed=0)
    fill(learner, 49, np.random.default_rng(0))
    assert learner.update(10) == {}
    fill(learner, 1, np.random.default_rng(1))
    learner.update(3)  # 1.5 steps: 1 now, the half carried over
    assert learner.grad_steps == 1
    learner.update(1)  # 0.5 + 0.5
    assert learner.grad_steps == 2
    with pytest.raises(ConfigError, match="n_steps"):
        learner.update(-1)


def test_goal_conditioned_path_runs() -> None:
    cfg = small_config(n_goals=3, goal_top_k=2, goal_min_fill=0.2)
    learner = TD3(3 * 2, 2, cfg, seed=0, goal_conditioned=True)
    assert isinstance(learner.top_k, GoalTopK)
    rng = np.random.default_rng(3)
    fill(learner, 200, rng)
    learner.end_episode(clean_episode(rng, 6, 2, goal=2))
    assert not learner.self_imitating  # 20% of 6 slots = 2 episodes
    learner.end_episode(clean_episode(rng, 6, 2, goal=0))
    assert learner.self_imitating
    out = learner.update(4)
    assert out["bc_loss"] > 0
    pol = learner.policy()
    assert pol.goal_conditioned


def test_act_exploration_and_policy() -> None:
    learner = TD3(OBS, ACT, small_config(start_steps=5, exploration_noise=0.3), seed=0)
    obs = np.linspace(-1, 1, OBS).astype(np.float32)
    greedy = learner.act(obs, explore=False)
    with torch.no_grad():
        ref = learner.actor(torch.from_numpy(obs)[None])[0].numpy()
    np.testing.assert_allclose(greedy, ref, atol=1e-6)
    rand = learner.act(obs, explore=True)  # uniform while env_steps < start_steps
    assert rand.shape == (ACT,) and rand.dtype == np.float32 and np.all(np.abs(rand) <= 1)
    assert not np.allclose(rand, greedy)
    fill(learner, 5, np.random.default_rng(0))
    noisy = np.array([learner.act(obs, explore=True) for _ in range(200)])
    assert np.all(np.abs(noisy) <= 1)
    assert 0.15 < float(np.std(noisy[:, 0] - greedy[0])) < 0.45
    pol = learner.policy()
    assert isinstance(pol, Policy)
    np.testing.assert_allclose(pol.act_fn(obs), greedy, atol=1e-6)
    fill(learner, 200, np.random.default_rng(1))
    learner.update(10)
    np.testing.assert_allclose(pol.act_fn(obs), greedy, atol=1e-6)  # a snapshot
    assert not np.allclose(learner.act(obs, explore=False), greedy)
    with pytest.raises(ConfigError, match="observation"):
        learner.act(np.zeros(OBS + 1, dtype=np.float32), explore=False)


def _drive(learner: TD3, rng: np.random.Generator, n_updates: int) -> None:
    """A little training: acting, storing, an episode and updates."""
    obs = rng.uniform(-1, 1, OBS).astype(np.float32)
    for _ in range(20):
        a = learner.act(obs, explore=True)
        nxt = rng.uniform(-1, 1, OBS).astype(np.float32)
        learner.observe(obs, a, float(rng.normal()), nxt, False)
        obs = nxt
    learner.end_episode(clean_episode(rng, OBS, ACT, ret=float(rng.uniform(5, 10))))
    learner.update(n_updates)


def test_same_seed_same_weights() -> None:
    runs = []
    for seed in (5, 5, 6):
        learner = TD3(OBS, ACT, small_config(), seed=seed)
        rng = np.random.default_rng(0)
        fill(learner, 200, rng)
        for _ in range(3):
            _drive(learner, rng, 7)
        runs.append(flats(learner))
    assert all_equal(runs[0], runs[1])
    assert not all_equal(runs[0], runs[2])


@pytest.mark.parametrize("q_filter", [True, False])
def test_bc_gradient_kernel_matches_the_torch_ops(q_filter: bool) -> None:
    g = np.random.default_rng(5)
    b, a = 64, 3
    pi = g.uniform(-1, 1, (b, a)).astype(np.float32)
    act = g.uniform(-1, 1, (b, a)).astype(np.float32)
    act[:4] = pi[:4]  # zero differences
    q_sa = g.normal(size=(b, 1)).astype(np.float32)
    q_spi = g.normal(size=(b, 1)).astype(np.float32)
    q_spi[::5] = q_sa[::5]  # ties: filtered out (strictly greater passes)
    scale = np.float32(2.0 * 2.5 / b)
    grad = np.zeros((b, a), np.float32)
    n, sq = _bc_grad_kernel(pi, act, q_sa, q_spi, q_filter, scale, grad)
    t_diff = torch.sub(torch.from_numpy(pi), torch.from_numpy(act))
    t_mask = torch.gt(torch.from_numpy(q_sa), torch.from_numpy(q_spi)) | (not q_filter)
    t_raw = torch.mul(t_diff, t_mask)
    np.testing.assert_allclose(grad, (t_raw * (2.0 * 2.5 / b)).numpy(), rtol=1e-6, atol=0)
    assert sq == pytest.approx(float((t_raw.double() ** 2).sum()), rel=1e-6)
    if q_filter:
        assert n == int(t_mask.sum()) < b
    else:
        assert n == b


@pytest.mark.parametrize("engine", ["fast", "reference"])
def test_state_dict_round_trip_continues_bit_identically(tmp_path: Any, engine: str) -> None:
    a = ready_learner(seed=3, engine=engine)
    rng = np.random.default_rng(11)
    _drive(a, rng, 5)
    save_checkpoint(tmp_path / "td3.pt", "td3-test", a.state_dict())
    state = load_checkpoint(tmp_path / "td3.pt", "td3-test")
    b = TD3(OBS, ACT, small_config(engine=engine), seed=99)
    b.load_state_dict(state)
    assert all_equal(flats(a), flats(b))
    assert (b.env_steps, b.grad_steps) == (a.env_steps, a.grad_steps)
    for learner in (a, b):
        _drive(learner, np.random.default_rng(12), 2)
    assert all_equal(flats(a), flats(b))
    obs = np.zeros(OBS, dtype=np.float32)
    np.testing.assert_array_equal(a.act(obs, explore=True), b.act(obs, explore=True))


def test_corrupted_state_dict_is_refused_and_changes_nothing() -> None:
    src = ready_learner(seed=4)
    src.update(3)
    learner = ready_learner(seed=5)
    before, n, steps = flats(learner), len(learner.replay), learner.grad_steps

    def refused(state: dict[str, Any], key: str) -> None:
        with pytest.raises(CheckpointError, match=key.split(".")[-1]) as exc:
            learner.load_state_dict(state)
        assert key in (exc.value.input or "")
        assert all_equal(before, flats(learner))
        assert (len(learner.replay), learner.grad_steps) == (n, steps)

    state = src.state_dict()
    del state["critic_target"]
    refused(state, "critic_target")
    state = src.state_dict()
    state["actor"] = state["actor"][:-1]
    refused(state, "actor")
    state = src.state_dict()
    state["critic_opt"]["exp_avg"] = torch.zeros(3)
    refused(state, "critic_opt.exp_avg")
    state = src.state_dict()
    del state["replay"]["priorities"]
    refused(state, "replay")
    state = src.state_dict()
    state["rng"]["numpy"] = {"bit_generator": "nope"}
    refused(state, "rng.numpy")
    state = src.state_dict()
    state["counters"]["grad_steps"] = -1
    refused(state, "counters.grad_steps")
    state = src.state_dict()
    state["actor"] = state["actor"].double()
    refused(state, "actor")
    state = src.state_dict()
    state["obs_dim"] = OBS + 1
    refused(state, "obs_dim")
    state = src.state_dict()
    state["counters"]["update_credit"] = 1.0
    refused(state, "counters.update_credit")
    state = src.state_dict()
    state["rng"]["torch"] = torch.zeros(3, dtype=torch.uint8)
    refused(state, "rng.torch")
    state = src.state_dict()
    state["counters"] = [1, 2]
    refused(state, "counters")
    state = src.state_dict()
    state["critic_opt"]["exp_avg_sq"][3] = float("nan")
    refused(state, "critic_opt.exp_avg_sq")
    state = src.state_dict()
    state["counters"]["bogus"] = 1  # an unexpected key is named, not ignored
    refused(state, "counters.bogus")
    state = src.state_dict()
    state["top_k"]["returns"] = state["top_k"]["returns"][::-1].copy()  # not sorted
    refused(state, "top_k.returns")
    state = src.state_dict()
    state["replay"]["pos"] = 7
    refused(state, "replay.pos")
    plain = TD3(OBS, ACT, small_config(self_imitation=False), seed=0)
    with pytest.raises(CheckpointError, match="self_imitation: True -> False"):
        plain.load_state_dict(src.state_dict())  # another configuration, named


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("gamma", 1.5),
        ("gamma", float("nan")),
        ("tau", 0.0),
        ("actor_lr", -1e-3),
        ("batch_size", 0),
        ("batch_size", 2.5),
        ("hidden", ()),
        ("hidden", (128, 0)),
        ("policy_delay", 0),
        ("per_beta", 2.0),
        ("per_eps", 0.0),
        ("goal_min_fill", 0.0),
        ("n_goals", 0),
        ("start_steps", -1),
        ("prioritized", "yes"),
        ("device", "no-such-device"),
        ("num_threads", 0),
        ("updates_per_step", -1.0),
        ("flush_denormal", 1),
    ],
)
def test_bad_config_values(key: str, value: Any) -> None:
    with pytest.raises(ConfigError, match=key):
        TD3Config(**{key: value})


def test_config_from_dict_and_bad_dims() -> None:
    cfg = TD3Config.from_dict({"hidden": [32, 16], "gamma": 0.99})
    assert cfg.hidden == (32, 16) and TD3Config.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match="bogus"):
        TD3Config.from_dict({"bogus": 1})
    with pytest.raises(ConfigError, match="obs_dim"):
        TD3(0, 2)
    with pytest.raises(ConfigError, match="config"):
        TD3(2, 2, config={"gamma": 0.9})  # type: ignore[arg-type]


def _fake_env(n_goals: int = 1, goal_conditioned: bool = False) -> Any:
    obs_dim = 3 * ACT if goal_conditioned else 2 * ACT
    base = SimpleNamespace(
        goals=[np.zeros(ACT)] * n_goals,
        config=SimpleNamespace(goal_conditioned=goal_conditioned),
        observation_space=SimpleNamespace(shape=(obs_dim,)),
        action_space=SimpleNamespace(shape=(ACT,)),
    )
    base.unwrapped = base
    return base


def test_registry_factory_and_from_env() -> None:
    learner = make_learner("td3", _fake_env(), seed=1, batch_size=32, buffer_size=500)
    assert isinstance(learner, TD3)
    assert (learner.obs_dim, learner.act_dim, learner.config.batch_size) == (2 * ACT, ACT, 32)
    goal = make_learner("td3", _fake_env(4, True), seed=1, config=small_config())
    assert isinstance(goal, TD3) and goal.config.n_goals == 4 and goal.goal_conditioned
    assert isinstance(goal.top_k, GoalTopK)
    with pytest.raises(ConfigError, match="config"):
        make_learner("td3", _fake_env(), seed=0, config=small_config(), gamma=0.5)
    with pytest.raises(ConfigError, match="bogus"):
        make_learner("td3", _fake_env(), seed=0, bogus=3)


def test_gamma_defaults_to_the_plants_discount_and_an_explicit_one_is_kept() -> None:
    from reftraj.learners.td3_config import GAMMAS, default_gamma

    assert TD3Config().gamma is None
    assert (default_gamma("velocity"), default_gamma("acceleration"), default_gamma("jerk")) == (
        0.9,
        0.98,
        0.98,
    )
    with pytest.raises(ConfigError, match="plant"):
        default_gamma("torque")
    for plant, gamma in GAMMAS.items():
        assert TD3(4, 2, small_config(), plant=plant).config.gamma == gamma
        env = _fake_env()
        env.config.plant = plant
        assert make_learner("td3", env, seed=0, buffer_size=500).config.gamma == gamma
        assert make_learner("td3", env, seed=0, gamma=0.5).config.gamma == 0.5


def test_a_checkpoint_of_another_discount_is_refused_naming_it() -> None:
    old = TD3(4, 2, small_config(gamma=0.9), plant="acceleration")
    state = old.state_dict()
    new = TD3(4, 2, small_config(), plant="acceleration")  # the plant's 0.98
    with pytest.raises(CheckpointError, match=r"gamma: 0\.9 -> 0\.98"):
        new.load_state_dict(state)
    TD3(4, 2, small_config(gamma=0.9, num_threads=None), plant="acceleration").load_state_dict(
        state
    )  # where the update runs may differ
