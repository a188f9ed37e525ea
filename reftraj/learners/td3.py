"""The paper's learner: TD3 with prioritized replay and Q-filtered self-imitation.

TD3 (Fujimoto et al. 2018) keeps an actor ``pi`` and twin critics ``Q1, Q2`` with target copies
``pi', Q1', Q2'``. One gradient step on a minibatch ``(s, a, r, s', d)`` from the replay buffer:

1. target: ``a' = clip(pi'(s') + clip(N(0, policy_noise), -noise_clip, noise_clip), -1, 1)``,
   ``y = r + gamma * (1 - d) * min(Q1'(s', a'), Q2'(s', a'))``;
2. critics: minimise ``mean(w * (Q1(s, a) - y)^2) + mean(w * (Q2(s, a) - y)^2)`` with the
   importance-sampling weights ``w`` of prioritized replay (all ones for uniform replay), then
   write ``max(|Q1 - y|, |Q2 - y|)`` back as the transitions' new TD errors (priorities);
3. every ``policy_delay`` steps, the actor (with the just-updated critic):
   ``L_actor = -mean(Q1(s, pi(s))) + lambda_BC * L_BC`` where, on a batch ``(s_i, a_i)`` from
   the top-K buffer of the best clean episodes (once it is ready),
   ``L_BC = mean_i [Q1(s_i, a_i) > Q1(s_i, pi(s_i))] * ||pi(s_i) - a_i||^2`` (the Q-filter of
   Nair et al. 2018: imitate a stored action only where the critic rates it above the actor's;
   the mean counts filtered-out samples as zero); then the targets move by Polyak averaging,
   ``theta' <- (1 - tau) theta' + tau theta``.

The defaults are the paper's (appendix): 128-64 ReLU networks, Adam with learning rate 1e-3
for both, gamma 0.9, target decay 0.995 (tau = 0.005), minibatch 100, a prioritized buffer of
1e5 transitions with alpha 0.6 and beta 0.4, top-K with K = 5 (K = 2 per goal and a 20% fill
for goal-conditioned training).

Speed: the update runs on hand-written forward and backward passes of the flat-parameter
networks (:mod:`reftraj.learners.networks`) on preallocated buffers (two arenas shared by
passes that are never alive together, so the working set stays in the L2 cache) with a fused
Adam, so a gradient step is a few dozen tensor operations; small-array bookkeeping (target
discounts, IS weights, noise, loss statistics) is done in NumPy, which is cheaper per call.
Uniform replay and the top-K buffer are sampled 16 minibatches per call (the same i.i.d.
draws); prioritized replay is sampled step by step, as its priorities change every step.
Where numba is installed (:mod:`reftraj._jit`) the minibatch plumbing is compiled: the replay
rows go straight from the buffers into the staging arrays (with the discounts and weights) in
one kernel call per step, the target-policy noise is drawn 16 steps at a time (the same
numbers: one generator, the same order), prioritized sampling and the priority update are the
replay buffer's kernels, and the Q-filtered BC gradient is one kernel; every number is the
NumPy path's (the tests compare both).
``benchmarks/perf_learner.py`` measures the step against a plain autograd implementation of
the same math: on the 2-core development machine about 0.5-0.65 ms per step against
2.1-2.8 ms (3.7-4.3x), sampling excluded (stand-in buffers there: the NumPy plumbing); with
prioritized sampling and priority updates included about 0.8-0.95 ms on the NumPy path and
0.65-0.75 ms with the compiled plumbing (plain TD3 with uniform replay: ~0.55 and ~0.5 ms).
What the full variant adds is about half the BC passes (actor on 2B rows, Q1 on 3B rows) and
half prioritized replay: random rows of the sum tree, and about eight small calls per step
(kernels, NumPy's power and the BLAS row sums that the exact numbers need) that run with cold
caches right after the tensor work, ~4 us each.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import replace
from typing import Any

import numpy as np
import torch
from torch import Tensor

from reftraj import _jit
from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners._state import F32, check_int, ckpt_get, ckpt_int, ckpt_rng
from reftraj.learners._td3_kernels import _bc_grad_kernel, _stage_bc_kernel, _stage_kernel
from reftraj.learners._torch_runtime import Staging, flush_denormal, torch_threads
from reftraj.learners.networks import (
    Actor,
    ActorPass,
    Arena,
    FlatAdam,
    Q1Pass,
    TwinCritic,
    TwinPass,
    numpy_actor,
)
from reftraj.learners.protocol import (
    Episode,
    Policy,
    available_learners,
    register_learner,
    register_policy_loader,
)
from reftraj.learners.replay import Batch, PrioritizedReplay, UniformReplay
from reftraj.learners.td3_config import TD3Config
from reftraj.learners.topk import GoalTopK, TopKEpisodes
from reftraj.sim import DEFAULT_PLANT

__all__ = ["TD3", "TD3Config"]

_STATE_VERSION = 1


def _policy(act: Any, goal_conditioned: bool, plant: str) -> Policy:
    return Policy(
        act,
        goal_conditioned=goal_conditioned,
        name="td3",
        observe_acceleration=plant == "jerk",
        plant=plant,
    )


class TD3:
    """TD3 with prioritized replay and Q-filtered behaviour cloning on the top-K episodes.

    Implements :class:`~reftraj.learners.protocol.Learner`. Observations and actions are the
    env's normalised ones (actions in [-1, 1]).

    Args:
        obs_dim: observation size.
        act_dim: action size.
        config: hyperparameters (default :class:`TD3Config`).
        seed: seeds a ``torch.Generator`` (network initialisation) and NumPy generators
            (exploration, target noise, replay, top-K sampling); the global generators are
            never touched. Same seed, same config, same calls: same weights.
        goal_conditioned: the observation ends with the goal (passed on to :meth:`policy`).
        plant: the simulator plant the env ran on (:data:`reftraj.sim.PLANTS`); the policy
            carries it, so that it is evaluated on the plant it was trained for; on ``"jerk"``
            the observation carries the accelerations.

    Attributes:
        actor: the :class:`~reftraj.learners.networks.Actor`.
        critic: the :class:`~reftraj.learners.networks.TwinCritic`.
        replay: the transition buffer (prioritized or uniform).
        top_k: the buffer of the best episodes (None without self-imitation).
        env_steps: transitions observed so far; grad_steps: gradient steps done so far.

    Raises:
        ConfigError: a dimension is not a positive integer.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        config: TD3Config | None = None,
        seed: int = 0,
        *,
        goal_conditioned: bool = False,
        plant: str = DEFAULT_PLANT,
    ) -> None:
        obs_dim, act_dim = check_int(obs_dim, "obs_dim"), check_int(act_dim, "act_dim")
        seed = check_int(seed, "seed", 0)
        cfg = config if config is not None else TD3Config()
        if not isinstance(cfg, TD3Config):
            raise ConfigError(
                f"config must be a TD3Config, got {type(cfg).__name__}", input="config"
            )
        self.config = cfg
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.goal_conditioned = bool(goal_conditioned)
        self.plant = str(plant)
        self.seed = seed
        self.device = torch.device(cfg.device)
        dev = self.device

        seqs = np.random.SeedSequence(self.seed).spawn(3)
        self._rng = np.random.Generator(np.random.PCG64(seqs[0]))  # exploration, target noise
        self._replay_rng = np.random.Generator(np.random.PCG64(seqs[1]))
        self._topk_rng = np.random.Generator(np.random.PCG64(seqs[2]))
        self._gen = torch.Generator(device="cpu").manual_seed(self.seed)  # initialisation

        o, a = self.obs_dim, self.act_dim
        self.actor = Actor(o, a, cfg.hidden, generator=self._gen).to(dev)
        self.critic = TwinCritic(o, a, cfg.hidden, generator=self._gen).to(dev)
        self._actor_p = self.actor.flat.detach()
        self._critic_p = self.critic.flat.detach()
        self._actor_t = self._actor_p.clone()
        self._critic_t = self._critic_p.clone()
        self.actor_opt = FlatAdam(self._actor_p, cfg.actor_lr, eps=cfg.adam_eps)
        self.critic_opt = FlatAdam(self._critic_p, cfg.critic_lr, eps=cfg.adam_eps)

        self.replay = self._new_replay(self._replay_rng)
        self.top_k = self._new_top_k(self._topk_rng)
        self.env_steps = 0
        self.grad_steps = 0
        self._update_credit = 0.0

        # the actor for act(): NumPy views of the parameters (a copy refreshed after each
        # update when the networks live on another device)
        sizes = self.actor.layout.sizes
        self._actor_np = self._actor_p.numpy() if dev.type == "cpu" else self._actor_p.cpu().numpy()
        self._act_np = numpy_actor(self._actor_np, sizes)
        self._build_step()

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_env(cls, env: Any, config: TD3Config | None = None, seed: int = 0) -> TD3:
        """A learner for ``env`` (a :class:`~reftraj.env.ReachEnv`, possibly gymnasium-wrapped):
        dimensions from its spaces, ``n_goals`` from ``len(env.goals)``, goal conditioning from
        its config."""
        base = getattr(env, "unwrapped", env)
        try:
            obs_dim = int(env.observation_space.shape[0])
            act_dim = int(env.action_space.shape[0])
        except (AttributeError, TypeError, IndexError) as exc:
            raise ConfigError(
                "env must have Box observation_space and action_space", input="env"
            ) from exc
        cfg = config if config is not None else TD3Config()
        goals = getattr(base, "goals", None)
        if goals is not None and len(goals) != cfg.n_goals:
            cfg = replace(cfg, n_goals=len(goals))
        env_cfg = getattr(base, "config", None)
        goal_conditioned = bool(getattr(env_cfg, "goal_conditioned", False))
        plant = str(getattr(env_cfg, "plant", DEFAULT_PLANT))
        return cls(obs_dim, act_dim, cfg, seed, goal_conditioned=goal_conditioned, plant=plant)

    def _new_replay(self, rng: np.random.Generator) -> UniformReplay:
        c = self.config
        if c.prioritized:
            return PrioritizedReplay(
                c.buffer_size, self.obs_dim, self.act_dim, rng, c.per_alpha, c.per_beta, c.per_eps
            )
        return UniformReplay(c.buffer_size, self.obs_dim, self.act_dim, rng)

    def _new_top_k(self, rng: np.random.Generator) -> TopKEpisodes | GoalTopK | None:
        c = self.config
        if not c.self_imitation:
            return None
        if c.n_goals > 1:
            return GoalTopK(
                c.n_goals, c.goal_top_k, self.obs_dim, self.act_dim, rng, c.goal_min_fill
            )
        return TopKEpisodes(c.top_k, self.obs_dim, self.act_dim, rng)

    def _build_step(self) -> None:
        """Preallocate every buffer of the update and bind the layer views."""
        c, o, a, dev = self.config, self.obs_dim, self.act_dim, self.device
        b = c.batch_size
        din = o + a
        self._pa = self.actor.layout.views(self._actor_p)
        self._pa_t = self.actor.layout.views(self._actor_t)
        self._ga = self.actor.layout.views(self.actor_opt.grad)
        self._pc = self.critic.layout.views(self._critic_p)
        self._pc_t = self.critic.layout.views(self._critic_t)
        self._gc = self.critic.layout.views(self.critic_opt.grad)
        # critic step inputs: x = [s | a], xn = [s' | a'(filled by the target actor)]
        self._st = Staging(
            dev,
            {
                "x": (b, din),
                "xn": (b, din),
                "r": (b, 1),
                "disc": (b, 1),
                "w2": (b, 1),
                "noise": (b, a),
                # actor step: rows [s; s_bc; s_bc] | [pi(s); pi(s_bc); a_bc]
                "xa": (b + 2 * b, din),
            },
        )
        # Two arenas hold every activation: passes never alive at the same time share one
        # (X: the online critic's activations, then the actor's; Y: everything short-lived).
        ax, ay = Arena(None), Arena(None)
        self._make_passes(ax, ay)
        ax = Arena(torch.empty(ax.peak, device=dev))
        ay = Arena(torch.empty(ay.peak, device=dev))
        self._make_passes(ax, ay)
        xa = self._st.t["xa"]

        def zeros(*shape: int, dtype: torch.dtype = torch.float32) -> Tensor:
            return torch.zeros(shape, device=dev, dtype=dtype)

        self._minq = zeros(b, 1)
        self._y = zeros(b, 1)
        self._td = zeros(2, b, 1)
        self._dq = zeros(2, b, 1)
        self._ga_out = zeros(2 * b, a)  # dL/dpi for [s; s_bc]
        self._mask = zeros(b, 1, dtype=torch.bool)
        self._diff = zeros(b, a)
        # per-step statistics (written by the step) and their sums over an update() call:
        # critic: 2 * critic loss, sum of Q1; actor: sum Q1(s, pi(s)), masked BC sum, n passing
        self._crow_t, self._cacc = zeros(2), zeros(2)
        self._arow_t, self._aacc = zeros(3), zeros(3)
        self._a_bc = xa[2 * b :, o:]
        self._ga_out_b = self._ga_out[:b]
        self._ga_out_bc = self._ga_out
        self._ga_out_tail = self._ga_out[b:]
        self._td_flat, self._dq_flat = self._td.view(-1), self._dq.view(-1)
        self._g_bc_flat, self._diff_flat = self._ga_out_tail.view(-1), self._diff.view(-1)
        self._crow = [self._crow_t[0], self._crow_t[1]]
        self._arow = [self._arow_t[0], self._arow_t[1], self._arow_t[2]]
        self._aacc0 = self._aacc[0]
        q1_bc = self._p_q1_bc.q
        self._pi_bc = xa[b : 2 * b, o:]
        self._q1_spi, self._q1_sa = q1_bc[b : 2 * b], q1_bc[2 * b :]
        self._sums = [0.0] * 5  # the CPU statistics of an update() call, as _cacc then _aacc
        self._np_stats = dev.type == "cpu"
        if self._np_stats:
            self._td_np, self._dq_np = self._td.numpy(), self._dq.numpy()
            self._q1_np = self._p_critic.q1.numpy()
            self._q1_head_np = {
                False: self._p_q1.q_head.numpy(),
                True: self._p_q1_bc.q_head.numpy(),
            }
            self._g_bc_np, self._diff_np = self._ga_out_tail.numpy(), self._diff.numpy()
            self._mask_np = self._mask.numpy()
            self._td_np2 = self._td_np[:, :, 0]  # (2, B): the twin TD errors
            xa_np = self._st.np["xa"]
            self._pi_bc_np, self._a_bc_np = xa_np[b : 2 * b, o:], xa_np[2 * b :, o:]
            self._q1_spi_np, self._q1_sa_np = self._q1_spi.numpy(), self._q1_sa.numpy()
            self._g_raw_np = np.zeros((b, a), dtype=np.float32)  # the BC gradient, unscaled
        # the compiled plumbing (numba): per-chunk noise, the sampled slots and weights
        self._jit = _jit.enabled()
        self._noise_chunk = np.zeros((self._CHUNK, b, a), dtype=np.float32)
        self._idx_buf = np.zeros(b, dtype=np.int64)
        self._w_buf = np.zeros(b, dtype=np.float64)
        self._ones64 = np.ones(b, dtype=np.float64)

    def _make_passes(self, ax: Arena, ay: Arena) -> None:
        """The hand-written passes of a step on the staging buffers, in the order they run."""
        o, b = self.obs_dim, self.config.batch_size
        t = self._st.t
        x, xn, xa = t["x"], t["xn"], t["xa"]
        # critic step: the target actor on s' writes a' into xn; target and online critics
        self._p_target_actor = ActorPass(self._pa_t, xn[:, :o], xn[:, o:], fwd=ay.reset())
        self._p_target_critic = TwinPass(self._pc_t, xn, fwd=ay.reset())
        self._p_critic = TwinPass(self._pc, x, self._gc, fwd=ax.reset(), bwd=ay.reset())
        # actor step: pi on [s] or [s; s_bc] writes into xa's action columns, then Q1 on the
        # rows [s, pi(s)], [s_bc, pi(s_bc)], [s_bc, a_bc]
        self._p_actor = ActorPass(
            self._pa, xa[:b, :o], xa[:b, o:], self._ga, fwd=ax.reset(), bwd=ay.reset()
        )
        self._p_actor_bc = ActorPass(
            self._pa, xa[: 2 * b, :o], xa[: 2 * b, o:], self._ga, fwd=ax.reset(), bwd=ay.reset()
        )
        self._p_q1 = Q1Pass(self._pc, xa[:b], o, b, arena=ay.reset())
        self._p_q1_bc = Q1Pass(self._pc, xa[: 3 * b], o, b, arena=ay.reset())

    # ------------------------------------------------------------------ acting
    def act(self, observation: F32, explore: bool) -> F32:
        """Action in [-1, 1]^act_dim for one observation (obs_dim,), float32.

        With ``explore``: uniform random during the first ``start_steps`` env steps, then the
        actor's action plus Gaussian noise (std ``exploration_noise``), clipped to [-1, 1].

        Raises:
            ConfigError: the observation has the wrong shape or is not finite.
        """
        obs = np.asarray(observation, dtype=np.float32)
        if obs.shape != (self.obs_dim,):
            raise ConfigError(
                f"observation must have shape ({self.obs_dim},), got {obs.shape}",
                input="observation",
            )
        if explore and self.env_steps < self.config.start_steps:
            return self._rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)
        if not np.isfinite(obs).all():
            raise ConfigError("observation must be finite", input="observation")
        out = self._act_np(obs)
        if explore and self.config.exploration_noise > 0:
            out += self.config.exploration_noise * self._rng.standard_normal(
                self.act_dim, dtype=np.float32
            )
            np.clip(out, -1.0, 1.0, out=out)
        return out

    def observe(
        self,
        observation: F32,
        action: F32,
        reward: float,
        next_observation: F32,
        terminated: bool,
    ) -> None:
        """Store one transition (``terminated``: no bootstrapping from next_observation)."""
        self.replay.add(observation, action, reward, next_observation, bool(terminated))
        self.env_steps += 1

    def end_episode(self, episode: Episode) -> None:
        """Offer the finished episode to the top-K buffer (when self-imitating)."""
        if self.top_k is not None:
            self.top_k.offer(episode)

    def policy(self) -> Policy:
        """The current greedy actor as a :class:`~reftraj.learners.protocol.Policy` (a snapshot:
        later training does not change it)."""
        act = numpy_actor(self._actor_p.detach().cpu().numpy().copy(), self.actor.layout.sizes)
        return _policy(act, self.goal_conditioned, self.plant)

    def policy_state(self) -> dict[str, Any]:
        """The greedy actor as plain data (float32 weights, layer sizes, goal conditioning):
        what :meth:`policy_from_state` rebuilds, and what policy files hold."""
        return {
            "actor": self._actor_p.detach().cpu().numpy().copy(),
            "sizes": [int(s) for s in self.actor.layout.sizes],
            "goal_conditioned": bool(self.goal_conditioned),
            "plant": self.plant,
        }

    @staticmethod
    def policy_from_state(state: dict[str, Any]) -> Policy:
        """A :class:`Policy` from :meth:`policy_state` output.

        Raises:
            CheckpointError: missing keys or weights that do not fit the layer sizes.
        """
        try:
            sizes = tuple(int(s) for s in state["sizes"])
            flat = np.ascontiguousarray(state["actor"], dtype=np.float32)
            goal_conditioned = bool(state["goal_conditioned"])
            plant = str(state.get("plant", "velocity"))  # files before plants: the paper's
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(f"policy state is malformed: {exc!r}", input="policy") from exc
        n = sum(i * o + o for i, o in itertools.pairwise(sizes))
        if len(sizes) < 2 or flat.shape != (n,):
            raise CheckpointError(
                f"policy weights have shape {flat.shape}, layer sizes {sizes} need ({n},)",
                input="policy",
            )
        return _policy(numpy_actor(flat, sizes), goal_conditioned, plant)

    # ------------------------------------------------------------------ updating
    @property
    def self_imitating(self) -> bool:
        """Whether the behaviour-cloning loss is active (the top-K buffer is ready)."""
        return self.top_k is not None and self.top_k.ready

    def update(self, n_steps: int) -> dict[str, float]:
        """Run ``updates_per_step * n_steps`` gradient steps (fraction carried over).

        Args:
            n_steps: env steps since the last update (the training loop passes the length of
                the finished episode).

        Returns:
            Means over the steps: ``critic_loss``, ``q_mean`` (mean Q1 of the minibatches),
            and over the actor steps ``actor_loss`` (including lambda_BC * L_BC), ``bc_loss``
            (L_BC, 0 while self-imitation is off) and ``q_filter_fraction`` (top-K samples
            passing the Q-filter). NaN where no step of that kind ran. Empty while the replay
            buffer holds fewer than ``batch_size`` transitions (nothing is done then).

        Raises:
            ConfigError: ``n_steps`` is not a non-negative integer.
        """
        n_steps = check_int(n_steps, "n_steps", 0)
        c = self.config
        if len(self.replay) < c.batch_size:
            return {}
        total = self._update_credit + c.updates_per_step * int(n_steps)
        n = math.floor(total + 1e-9)
        self._update_credit = max(0.0, total - n)
        if n == 0:
            return {}
        self._cacc.zero_()
        self._aacc.zero_()
        self._sums[:] = [0.0] * 5
        n_actor = 0
        bc = self.self_imitating  # the buffers do not change during an update
        n_bc = ((self.grad_steps + n) // c.policy_delay - self.grad_steps // c.policy_delay) * bc
        with torch_threads(c.num_threads), flush_denormal(c.flush_denormal):
            if self._compiled_plumbing():
                n_actor = self._run_compiled(n, n_bc)
            else:
                bc_batches = self._bc_batches(n_bc)
                for batch in self._batches(n):
                    n_actor += self._step(batch, bc_batches)
        if self.device.type != "cpu":
            self._actor_np[:] = self._actor_p.cpu().numpy()
        sums = self._sums
        totals = [
            x + y for x, y in zip(sums, self._cacc.tolist() + self._aacc.tolist(), strict=True)
        ]
        cs = totals[:2]
        b = c.batch_size
        out = {"critic_loss": 0.5 * cs[0] / n, "q_mean": cs[1] / (n * b)}
        if n_actor:
            s = totals[2:]
            bc_loss = s[1] / b / n_actor
            out["actor_loss"] = -s[0] / b / n_actor + c.bc_weight * bc_loss
            out["bc_loss"] = bc_loss
            out["q_filter_fraction"] = s[2] / b / n_actor
        else:
            out["actor_loss"] = out["bc_loss"] = out["q_filter_fraction"] = math.nan
        return out

    _CHUNK = 16  # uniform minibatches drawn per replay call (a few hundred kB of rows)

    def _batches(self, n: int) -> Iterator[Batch]:
        """The minibatches of ``n`` steps. Prioritized replay is sampled step by step (each step
        changes the priorities); uniform replay draws ``_CHUNK`` steps' worth per call, the same
        i.i.d. uniform draws with less per-call work."""
        b = self.config.batch_size
        if isinstance(self.replay, PrioritizedReplay):
            for _ in range(n):
                yield self.replay.sample(b)
            return
        done = 0
        while done < n:
            k = min(self._CHUNK, n - done)
            big = self.replay.sample(k * b)
            for j in range(k):
                sl = slice(j * b, (j + 1) * b)
                yield Batch(
                    big.obs[sl],
                    big.actions[sl],
                    big.rewards[sl],
                    big.next_obs[sl],
                    big.dones[sl],
                    big.weights[sl],
                    big.indices[sl],
                )
            done += k

    def _bc_batches(self, n: int) -> Iterator[tuple[F32, F32]]:
        """``n`` top-K minibatches ``(obs, actions)``, drawn ``_CHUNK`` at a time."""
        b = self.config.batch_size
        done = 0
        while done < n:
            k = min(self._CHUNK, n - done)
            obs, act = self.top_k.sample(k * b)  # type: ignore[union-attr]
            for j in range(k):
                yield obs[j * b : (j + 1) * b], act[j * b : (j + 1) * b]
            done += k

    def _step(self, batch: Batch, bc_batches: Iterator[tuple[F32, F32]]) -> bool:
        """One gradient step on ``batch`` (and the delayed actor step, with the next top-K
        minibatch when self-imitating); returns whether the actor moved."""
        c = self.config
        st = self._st
        nx, t = st.np, st.t
        o = self.obs_dim
        x, xn = nx["x"], nx["xn"]
        x[:, :o] = batch.obs
        x[:, o:] = batch.actions
        xn[:, :o] = batch.next_obs
        nx["r"][:, 0] = batch.rewards
        disc = nx["disc"][:, 0]
        np.subtract(1.0, batch.dones, out=disc)
        disc *= c.gamma
        np.multiply(batch.weights, 2.0 / c.batch_size, out=nx["w2"][:, 0])
        noise = nx["noise"]
        self._rng.standard_normal(dtype=np.float32, out=noise)
        noise *= c.policy_noise
        np.clip(noise, -c.noise_clip, c.noise_clip, out=noise)
        st.push("x", "xn", "r", "disc", "w2", "noise")
        td = self._critic_math(t["x"], t["xn"], t["r"], t["disc"], t["w2"], t["noise"])
        if isinstance(self.replay, PrioritizedReplay):
            td_np = td.numpy() if self.device.type == "cpu" else td.cpu().numpy()
            self.replay.update_priorities(batch.indices, np.abs(td_np[:, :, 0]).max(axis=0))

        self.grad_steps += 1
        if self.grad_steps % c.policy_delay:
            return False
        bc = self.self_imitating
        b = c.batch_size
        xa = nx["xa"]
        xa[:b, :o] = batch.obs
        if bc:
            s_bc, a_bc = next(bc_batches)
            xa[b : 2 * b, :o] = s_bc
            xa[2 * b :, :o] = s_bc
            xa[2 * b :, o:] = a_bc
        st.push("xa")
        self._actor_math(t["xa"], bc)
        return True

    def _compiled_plumbing(self) -> bool:
        """Whether :meth:`update` runs :meth:`_run_compiled`: numba is on and the buffers are
        the library's own (a stand-in buffer, or one whose ``sample`` was replaced on the
        instance, gets the generic path, which calls ``sample``)."""
        replay, top_k = self.replay, self.top_k
        return (
            self._jit
            and type(replay) in (UniformReplay, PrioritizedReplay)
            and "sample" not in vars(replay)
            and (
                top_k is None
                or (type(top_k) in (TopKEpisodes, GoalTopK) and "sample" not in vars(top_k))
            )
        )

    def _run_compiled(self, n: int, n_bc: int) -> int:
        """:meth:`_batches` + :meth:`_step` for ``n`` steps with the compiled plumbing (the
        same numbers); ``n_bc`` top-K minibatches are drawn. Returns the actor steps done.

        Per chunk of up to ``_CHUNK`` steps, one generator call each draws the target noise,
        the uniform slots (uniform replay) or the stratified draws' uniforms (prioritized
        replay: the slots still follow each step's priorities) and the top-K rows, as the
        step-by-step calls would draw them. (Only when a step raises, for a non-finite TD error
        or all priorities 0, are the generators then up to a chunk ahead of the NumPy path's.)"""
        c = self.config
        b = c.batch_size
        st = self._st
        nx, t = st.np, st.t
        replay = self.replay
        per = isinstance(replay, PrioritizedReplay)
        cols = replay._columns()
        x, xn, r, disc, w2, noise, xa = (
            nx[k] for k in ("x", "xn", "r", "disc", "w2", "noise", "xa")
        )
        out = (self._idx_buf, self._w_buf)
        gamma, w_scale = np.float32(c.gamma), np.float32(2.0 / b)
        cpu = self.device.type == "cpu"
        critic_in = (t["x"], t["xn"], t["r"], t["disc"], t["w2"], t["noise"])
        critic_math, actor_math = self._critic_math, self._actor_math
        sample = getattr(replay, "_sample_weights", None)
        update_priorities = getattr(replay, "_update_max_abs", None)
        delay = c.policy_delay
        bc = self.self_imitating
        bc_left, bc_pos, bc_k = n_bc, 0, 0
        bc_obs = bc_act = np.zeros((0, 0), dtype=np.float32)
        bc_idx = np.zeros(0, dtype=np.int64)
        n_actor = 0
        done = 0
        while done < n:
            k = min(self._CHUNK, n - done)
            nz = self._noise_chunk[:k]
            self._rng.standard_normal(dtype=np.float32, out=nz)
            nz *= c.policy_noise
            np.clip(nz, -c.noise_clip, c.noise_clip, out=nz)
            if per:  # the stratified draws' uniforms (the prefix sums follow the priorities)
                chunk_u = replay._draw_uniforms(k * b)  # type: ignore[attr-defined]
            else:
                chunk_idx = replay._draw_indices(k * b)
            for j in range(k):
                if per:
                    idx, w = sample(b, out, chunk_u[j * b : (j + 1) * b])  # type: ignore[misc]
                else:
                    idx, w = chunk_idx[j * b : (j + 1) * b], self._ones64
                _stage_kernel(idx, w, *cols, nz[j], x, xn, r, disc, w2, noise, xa, gamma, w_scale)
                if not cpu:
                    st.push("x", "xn", "r", "disc", "w2", "noise")
                td = critic_math(*critic_in)
                if per:
                    td2 = self._td_np2 if cpu else td.cpu().numpy()[:, :, 0]
                    update_priorities(idx, td2)  # type: ignore[misc]
                self.grad_steps += 1
                if self.grad_steps % delay == 0:
                    if bc:
                        if bc_pos == bc_k:  # the next chunk of top-K minibatches
                            bc_k = min(self._CHUNK, bc_left)
                            bc_left -= bc_k
                            bc_obs, bc_act, bc_idx = self.top_k._draw(bc_k * b)  # type: ignore[union-attr]
                            bc_pos = 0
                        rows = bc_idx[bc_pos * b : (bc_pos + 1) * b]
                        _stage_bc_kernel(rows, bc_obs, bc_act, xa, b)
                        bc_pos += 1
                    if not cpu:
                        st.push("xa")
                    actor_math(t["xa"], bc)
                    n_actor += 1
            done += k
        return n_actor

    # -- the tensor work, eager: hand-written passes on preallocated buffers
    def _critic_math(
        self, x: Tensor, xn: Tensor, r: Tensor, disc: Tensor, w2: Tensor, noise: Tensor
    ) -> Tensor:
        """The critic update on the staged inputs; returns the TD errors (2, B, 1)."""
        self._p_target_actor.forward(noise)  # a' = clip(pi'(s') + noise, -1, 1) into xn
        qn = self._p_target_critic.forward()
        torch.amin(qn, 0, out=self._minq)
        torch.addcmul(r, disc, self._minq, out=self._y)
        q = self._p_critic.forward()
        td, dq = self._td, self._dq
        torch.sub(q, self._y, out=td)
        torch.mul(td, w2, out=dq)
        if self._np_stats:  # NumPy views of the CPU tensors: cheaper per call than torch ops
            self._sums[0] += float(np.vdot(self._dq_np, self._td_np))
            self._sums[1] += float(self._q1_np.sum())
        else:
            row = self._crow
            torch.dot(self._dq_flat, self._td_flat, out=row[0])
            torch.sum(self._p_critic.q1, dim=(0, 1), out=row[1])
            self._cacc.add_(self._crow_t)
        self._p_critic.backward(dq)
        self.critic_opt.step()
        return td

    def _actor_math(self, xa: Tensor, bc: bool) -> None:
        """The actor and target updates on the staged inputs."""
        c = self.config
        b = c.batch_size
        actor, q1p = (self._p_actor_bc, self._p_q1_bc) if bc else (self._p_actor, self._p_q1)
        actor.forward()
        q1p.forward()
        q1p.action_grad(-1.0 / b, self._ga_out_b)
        np_stats, row, sums = self._np_stats, self._arow, self._sums
        if np_stats:
            sums[2] += float(self._q1_head_np[bc].sum())
        else:
            torch.sum(q1p.q_head, dim=(0, 1), out=row[0])
        if bc and np_stats and self._jit:
            scale = np.float32(2.0 * c.bc_weight / b)
            n_keep = _bc_grad_kernel(
                self._pi_bc_np,
                self._a_bc_np,
                self._q1_sa_np,
                self._q1_spi_np,
                c.q_filter,
                scale,
                self._diff_np,
                self._mask_np,
                self._g_raw_np,
                self._g_bc_np,
            )
            sums[3] += float(np.vdot(self._g_raw_np, self._diff_np))
            sums[4] += float(n_keep)
        elif bc:
            mask, diff, g_bc = self._mask, self._diff, self._ga_out_tail
            torch.sub(self._pi_bc, self._a_bc, out=diff)
            if c.q_filter:
                torch.gt(self._q1_sa, self._q1_spi, out=mask)
                torch.mul(diff, mask, out=g_bc)
            else:
                g_bc.copy_(diff)
            if np_stats:
                sums[3] += float(np.vdot(self._g_bc_np, self._diff_np))
                sums[4] += float(np.count_nonzero(self._mask_np)) if c.q_filter else float(b)
            else:
                if c.q_filter:
                    torch.sum(mask, dim=(0, 1), dtype=torch.float32, out=row[2])
                else:
                    row[2].fill_(float(b))
                torch.dot(self._g_bc_flat, self._diff_flat, out=row[1])
                self._aacc.add_(self._arow_t)
            g_bc.mul_(2.0 * c.bc_weight / b)
        elif not np_stats:
            self._aacc0.add_(row[0])
        actor.backward(self._ga_out_bc if bc else self._ga_out_b)
        self.actor_opt.step()
        self._actor_t.lerp_(self._actor_p, c.tau)
        self._critic_t.lerp_(self._critic_p, c.tau)

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bit-identically: online and target weights, Adam
        states, replay and top-K buffers, every generator's state and the step counters."""
        return {
            "version": _STATE_VERSION,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "config": self.config.to_dict(),
            "actor": self._actor_p.cpu().clone(),
            "critic": self._critic_p.cpu().clone(),
            "actor_target": self._actor_t.cpu().clone(),
            "critic_target": self._critic_t.cpu().clone(),
            "actor_opt": self.actor_opt.state_dict(),
            "critic_opt": self.critic_opt.state_dict(),
            "replay": self.replay.state_dict(),
            "top_k": None if self.top_k is None else self.top_k.state_dict(),
            "rng": {
                "numpy": self._rng.bit_generator.state,
                "replay": self._replay_rng.bit_generator.state,
                "top_k": self._topk_rng.bit_generator.state,
                "torch": self._gen.get_state(),
            },
            "counters": {
                "env_steps": self.env_steps,
                "grad_steps": self.grad_steps,
                "update_credit": self._update_credit,
            },
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output. Everything is validated before anything changes.

        Raises:
            CheckpointError: a key is missing or malformed (wrong shape, dtype, type); the
                message names it and the learner is left as it was.
        """
        w = "TD3"
        version = ckpt_get(state, "version", w)
        if version != _STATE_VERSION:
            raise CheckpointError(
                f"TD3 checkpoint has version {version!r}, this reftraj reads {_STATE_VERSION}",
                input="version",
            )
        ckpt_int(state, "obs_dim", w, self.obs_dim)
        ckpt_int(state, "act_dim", w, self.act_dim)
        weights = {
            k: _ckpt_tensor(state, k, like)
            for k, like in (
                ("actor", self._actor_p),
                ("critic", self._critic_p),
                ("actor_target", self._actor_t),
                ("critic_target", self._critic_t),
            )
        }
        opts = {}
        for key, opt in (("actor_opt", self.actor_opt), ("critic_opt", self.critic_opt)):
            d, sub = ckpt_get(state, key, w), f"{key}."
            opts[key] = {
                "exp_avg": _ckpt_tensor(d, "exp_avg", opt.exp_avg, sub),
                "exp_avg_sq": _ckpt_tensor(d, "exp_avg_sq", opt.exp_avg_sq, sub),
                "step": _ckpt_tensor(d, "step", opt.step_t, sub),
            }
        counters = ckpt_get(state, "counters", w)
        env_steps = ckpt_int(counters, "env_steps", w, prefix="counters.")
        grad_steps = ckpt_int(counters, "grad_steps", w, prefix="counters.")
        credit = ckpt_get(counters, "update_credit", w, "counters.")
        if isinstance(credit, bool) or not isinstance(credit, int | float) or not 0 <= credit < 1:
            raise CheckpointError(
                f"TD3 checkpoint key 'counters.update_credit' must be in [0, 1), got {credit!r}",
                input="counters.update_credit",
            )
        rng_state = ckpt_get(state, "rng", w)
        gens = {
            k: ckpt_rng(rng_state, k, w, self._rng, "rng.") for k in ("numpy", "replay", "top_k")
        }
        torch_state = ckpt_get(rng_state, "torch", w, "rng.")
        probe = torch.Generator()
        try:
            probe.set_state(torch_state)
        except (TypeError, RuntimeError, ValueError) as exc:
            raise CheckpointError(
                f"TD3 checkpoint key 'rng.torch' is not a torch generator state: {exc}",
                input="rng.torch",
            ) from exc
        # buffers: load into fresh ones (their own validation), swapped in only at the end
        replay = self._new_replay(gens["replay"])
        top_k = self._new_top_k(gens["top_k"])
        for key, buf in (("replay", replay), ("top_k", top_k)):
            sub = ckpt_get(state, key, w)
            if buf is None:
                if sub is not None:
                    raise CheckpointError(
                        f"TD3 checkpoint key {key!r} holds a buffer, but this learner has "
                        "self_imitation=False",
                        input=key,
                    )
                continue
            if sub is None:
                raise CheckpointError(
                    f"TD3 checkpoint key {key!r} is empty, but this learner needs a "
                    f"{type(buf).__name__}",
                    input=key,
                )
            try:
                buf.load_state_dict(sub)
            except CheckpointError as exc:
                raise CheckpointError(
                    f"TD3 checkpoint key {key!r}: {exc}", input=f"{key}.{exc.input}"
                ) from exc
            except (KeyError, TypeError, ValueError, AttributeError) as exc:
                raise CheckpointError(
                    f"TD3 checkpoint key {key!r} is malformed: {exc}", input=key
                ) from exc

        # commit (nothing below can fail on a validated state)
        with torch.no_grad():
            self._actor_p.copy_(weights["actor"])
            self._critic_p.copy_(weights["critic"])
            self._actor_t.copy_(weights["actor_target"])
            self._critic_t.copy_(weights["critic_target"])
        self.actor_opt.load_state_dict(opts["actor_opt"])
        self.critic_opt.load_state_dict(opts["critic_opt"])
        self._rng.bit_generator.state = gens["numpy"].bit_generator.state
        self._replay_rng, self._topk_rng = gens["replay"], gens["top_k"]
        self.replay, self.top_k = replay, top_k
        self._gen.set_state(torch_state)
        self.env_steps, self.grad_steps = env_steps, grad_steps
        self._update_credit = float(credit)
        if self.device.type != "cpu":
            self._actor_np[:] = self._actor_p.cpu().numpy()


def _ckpt_tensor(state: Any, key: str, like: Tensor, prefix: str = "") -> Tensor:
    """``state[key]`` of a TD3 checkpoint: a finite tensor with ``like``'s shape and dtype."""
    v = ckpt_get(state, key, "TD3", prefix)
    name = prefix + key
    if not isinstance(v, Tensor):
        raise CheckpointError(
            f"TD3 checkpoint key {name!r} must be a tensor, got {type(v).__name__}", input=name
        )
    if tuple(v.shape) != tuple(like.shape) or v.dtype != like.dtype:
        raise CheckpointError(
            f"TD3 checkpoint key {name!r} has shape {tuple(v.shape)} and dtype {v.dtype}, "
            f"expected {tuple(like.shape)} and {like.dtype}",
            input=name,
        )
    if v.dtype.is_floating_point and not bool(torch.isfinite(v).all()):
        raise CheckpointError(f"TD3 checkpoint key {name!r} is not finite", input=name)
    return v


def _factory(env: Any, seed: int, **kwargs: Any) -> TD3:
    """``make_learner("td3", env, seed, config=TD3Config(...))`` or with config keywords."""
    config = kwargs.pop("config", None)
    if config is not None and kwargs:
        raise ConfigError(
            f"give either config or TD3Config keywords, not both (got {sorted(kwargs)})",
            input="config",
        )
    if config is None:
        config = TD3Config.from_dict(kwargs)
    return TD3.from_env(env, config=config, seed=seed)


if "td3" not in available_learners():
    register_learner("td3", _factory)
    register_policy_loader("td3", TD3.policy_from_state)
