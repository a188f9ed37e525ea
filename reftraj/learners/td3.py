"""The paper's learner: TD3 with prioritized replay and Q-filtered self-imitation.

TD3 (Fujimoto et al. 2018) keeps an actor ``pi`` and twin critics ``Q1, Q2`` with target copies
``pi', Q1', Q2'``. One gradient step on a minibatch ``(s, a, r, s', d)`` from the replay buffer:

1. target: ``a' = clip(pi'(s') + clip(N(0, policy_noise), -noise_clip, noise_clip), -1, 1)``,
   ``y = r + gamma * (1 - d) * min(Q1'(s', a'), Q2'(s', a'))`` (:func:`td_target`);
2. critics: minimise ``mean(w * (Q1(s, a) - y)^2) + mean(w * (Q2(s, a) - y)^2)`` with the
   importance-sampling weights ``w`` of prioritized replay (all ones for uniform replay), then
   write ``max(|Q1 - y|, |Q2 - y|)`` back as the transitions' new TD errors (priorities)
   (:func:`critic_loss`);
3. every ``policy_delay`` steps, the actor (with the just-updated critic):
   ``L_actor = -mean(Q1(s, pi(s))) + lambda_BC * L_BC`` where, on a batch ``(s_i, a_i)`` from
   the top-K buffer of the best clean episodes (once it is ready),
   ``L_BC = mean_i [Q1(s_i, a_i) > Q1(s_i, pi(s_i))] * ||pi(s_i) - a_i||^2`` (the Q-filter of
   Nair et al. 2018: imitate a stored action only where the critic rates it above the actor's;
   the mean counts filtered-out samples as zero) (:func:`q_filtered_bc_loss`); then the
   targets move by Polyak averaging, ``theta' <- (1 - tau) theta' + tau theta``
   (:func:`polyak_`).

The defaults are the paper's (appendix; :class:`TD3Config`): 128-64 ReLU networks, Adam at
1e-3, gamma 0.9, tau 0.005, minibatch 100, 1e5 prioritized transitions (alpha 0.6, beta 0.4),
top-K with K = 5 (K = 2 per goal and a 20% fill for goal-conditioned training).

This module is the algorithm: the losses are pure functions, :class:`ReferenceEngine` is the
update step written with autograd on the ``nn.Module`` networks, and :meth:`TD3.update` is the
one loop that samples the minibatches and calls an engine. Change the math here (an n-step
target, another BC weight schedule): :class:`ReferenceEngine` follows, and
``TD3Config(engine="reference")`` runs it. The fast engine
(:class:`reftraj.learners.engine.FastEngine`, the default on the CPU) performs the standard
variant's step with hand-written passes, and is tested against this one. Around it:
:mod:`~reftraj.learners.td3_config` (the hyperparameters), :mod:`~reftraj.learners.td3_buffers`
(the buffers and an update's random draws), :mod:`~reftraj.learners.td3_state` (checkpoints and
policy files).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import numpy as np
import torch
from torch import Tensor

from reftraj.errors import ConfigError
from reftraj.learners._state import F32, F64, I64, check_array, check_int
from reftraj.learners._torch_runtime import flush_denormal, torch_threads
from reftraj.learners.engine import FastEngine, runs_fast
from reftraj.learners.networks import TD3Networks, numpy_actor
from reftraj.learners.protocol import (
    Episode,
    Policy,
    available_learners,
    register_learner,
    register_policy_loader,
)
from reftraj.learners.replay import UniformReplay
from reftraj.learners.td3_buffers import bc_minibatches, minibatch_randomness, new_replay, new_top_k
from reftraj.learners.td3_config import TD3Config, default_gamma
from reftraj.learners.td3_state import (
    learner_state,
    policy_from_state,
    policy_state,
    restore_learner,
)
from reftraj.sim import DEFAULT_PLANT

__all__ = [
    "TD3",
    "ReferenceEngine",
    "TD3Config",
    "critic_loss",
    "polyak_",
    "q_filtered_bc_loss",
    "td_target",
]


Q1 = Callable[[Tensor, Tensor], Tensor]


# ------------------------------------------------------------------------------ the math
def td_target(
    actor_target: Callable[[Tensor], Tensor],
    critic_target: Callable[[Tensor, Tensor], Tensor],
    next_obs: Tensor,
    rewards: Tensor,
    dones: Tensor,
    noise: Tensor,
    gamma: float,
) -> Tensor:
    """TD3's target ``y = r + gamma (1 - d) min_k Q_k'(s', clip(pi'(s') + noise, -1, 1))``.

    Args:
        actor_target: ``pi'``, observations (B, obs_dim) -> actions (B, act_dim).
        critic_target: ``(Q1', Q2')``, (obs, actions) -> values (2, B, 1).
        next_obs: ``s'``, (B, obs_dim).
        rewards: ``r``, (B, 1).
        dones: ``d``, (B, 1): 1 where the episode terminated (no bootstrapping).
        noise: the target-policy smoothing noise, already clipped, (B, act_dim).
        gamma: discount factor.

    Returns:
        ``y``, (B, 1) (no gradient flows through it).
    """
    with torch.no_grad():
        next_actions = (actor_target(next_obs) + noise).clamp(-1.0, 1.0)
        q_next = critic_target(next_obs, next_actions).amin(dim=0)
        return rewards + gamma * (1.0 - dones) * q_next


def critic_loss(q: Tensor, y: Tensor, weights: Tensor) -> tuple[Tensor, Tensor]:
    """The twin critics' importance-weighted squared TD error and the TD errors.

    Args:
        q: both critics' values ``Q_k(s, a)``, (2, B, 1).
        y: the target, (B, 1).
        weights: importance-sampling weights ``w``, (B, 1).

    Returns:
        ``sum_k mean(w (Q_k - y)^2)`` (a scalar) and the TD errors ``Q_k - y`` (2, B, 1).
    """
    td = q - y
    return (weights * td.square()).mean(dim=(1, 2)).sum(), td


def q_filtered_bc_loss(
    q1: Q1, obs: Tensor, actions: Tensor, policy_actions: Tensor, q_filter: bool
) -> tuple[Tensor, Tensor]:
    """Behaviour cloning on the top-K pairs, kept where the critic prefers the stored action.

    ``L_BC = mean_i m_i ||pi(s_i) - a_i||^2`` with ``m_i = [Q1(s_i, a_i) > Q1(s_i, pi(s_i))]``
    (all ones without the filter); the filter is a constant (no gradient through it).

    Args:
        q1: the first critic, (obs, actions) -> (B, 1).
        obs: ``s_i``, (B, obs_dim).
        actions: the stored actions ``a_i``, (B, act_dim).
        policy_actions: ``pi(s_i)``, (B, act_dim), differentiable.
        q_filter: apply the Q-filter.

    Returns:
        ``L_BC`` (a scalar) and the fraction of samples kept.
    """
    if q_filter:
        with torch.no_grad():
            keep = (q1(obs, actions) > q1(obs, policy_actions)).float()
    else:
        keep = torch.ones(obs.shape[0], 1, device=obs.device)
    err = (policy_actions - actions).square().sum(dim=1, keepdim=True)
    return (keep * err).mean(), keep.mean()


def polyak_(target: Tensor, online: Tensor, tau: float) -> None:
    """``target <- (1 - tau) target + tau online``, in place."""
    target.lerp_(online.detach(), tau)


class ReferenceEngine:
    """TD3's update step written with autograd on the ``nn.Module`` networks.

    The readable step, on any device: what :class:`~reftraj.learners.engine.FastEngine` is
    tested against, and where a changed loss goes first. Same interface as the fast engine
    (:mod:`reftraj.learners.engine`).

    Args:
        config: the hyperparameters.
        nets: the online and target parameters and their optimisers (updated in place).
    """

    name = "reference"

    def __init__(self, config: TD3Config, nets: TD3Networks) -> None:
        self.config, self.nets = config, nets
        self.device = nets.actor.flat.device
        self._obs = torch.zeros(0)

    def _tensor(self, x: Any) -> Tensor:
        return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32)).to(self.device)

    def critic_step(
        self, replay: UniformReplay, idx: I64, w: F64, noise: F32
    ) -> tuple[F32, float, float]:
        """The critic step on the replay slots ``idx`` with importance weights ``w``.

        ``noise`` is the target-policy smoothing noise (B, act_dim), already clipped. Returns
        the TD errors (2, B), the critic loss and the minibatch's mean Q1.
        """
        c, n = self.config, self.nets
        gamma = c.gamma
        assert gamma is not None, "TD3.__init__ resolves gamma from the plant"
        batch = replay.gather(idx, w.astype(np.float32))
        obs, actions, next_obs = map(self._tensor, (batch.obs, batch.actions, batch.next_obs))
        rewards, dones, weights = (
            self._tensor(v)[:, None] for v in (batch.rewards, batch.dones, batch.weights)
        )
        y = td_target(
            lambda s: n.actor(s, flat=n.actor_target),
            lambda s, a: n.critic(s, a, flat=n.critic_target),
            next_obs,
            rewards,
            dones,
            self._tensor(noise),
            gamma,
        )
        q = n.critic(obs, actions)
        loss, td = critic_loss(q, y, weights)
        (grad,) = torch.autograd.grad(loss, n.critic.flat)
        n.critic_opt.step(grad)
        self._obs = obs  # the actor step's states
        q1_mean = float(q[0].detach().mean())
        return td.detach()[:, :, 0].cpu().numpy(), float(loss.detach()), q1_mean

    def actor_step(self, bc: tuple[F32, F32, I64] | None) -> tuple[float, float, float]:
        """The actor step on the last critic step's states, and the targets' Polyak update.

        ``bc`` is the top-K minibatch of the BC loss, ``(obs, actions, rows)``, or None.
        Returns the actor loss (``lambda_BC * L_BC`` included), ``L_BC`` and the fraction
        of the top-K minibatch passing the Q-filter.
        """
        c, n = self.config, self.nets
        loss = -n.critic.q1(self._obs, n.actor(self._obs)).mean()
        bc_loss = kept = torch.zeros(())
        if bc is not None:
            obs_bc, act_bc = (self._tensor(v[bc[2]]) for v in bc[:2])
            bc_loss, kept = q_filtered_bc_loss(
                n.critic.q1, obs_bc, act_bc, n.actor(obs_bc), c.q_filter
            )
            loss = loss + c.bc_weight * bc_loss
        (grad,) = torch.autograd.grad(loss, n.actor.flat)  # the critic stays as it is
        n.actor_opt.step(grad)
        polyak_(n.actor_target, n.actor.flat, c.tau)
        polyak_(n.critic_target, n.critic.flat, c.tau)
        return float(loss.detach()), float(bc_loss.detach()), float(kept)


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
        actor: the :class:`~reftraj.learners.networks.Actor` (parameters ``actor.flat``).
        critic: the :class:`~reftraj.learners.networks.TwinCritic`.
        actor_target, critic_target: the target networks' flat parameters.
        actor_opt, critic_opt: their Adam optimisers.
        engine: what performs the update step (``engine.name``: "fast" or "reference").
        replay: the transition buffer (prioritized or uniform).
        top_k: the buffer of the best episodes (None without self-imitation).
        env_steps: transitions observed so far; grad_steps: gradient steps done so far.

    Raises:
        ConfigError: a dimension is not a positive integer, or ``engine="fast"`` where the
            fast engine does not run (another device than the CPU).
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
        if cfg.gamma is None:  # the plant's discount (GAMMAS)
            cfg = replace(cfg, gamma=default_gamma(str(plant)))
        self.config = cfg
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.goal_conditioned = bool(goal_conditioned)
        self.plant = str(plant)
        self.seed = seed
        self.device = torch.device(cfg.device)
        fast = runs_fast(cfg)  # the engine (checked before any work)

        seqs = np.random.SeedSequence(self.seed).spawn(3)
        self._rng = np.random.Generator(np.random.PCG64(seqs[0]))  # exploration, target noise
        self._replay_rng = np.random.Generator(np.random.PCG64(seqs[1]))
        self._topk_rng = np.random.Generator(np.random.PCG64(seqs[2]))
        self._gen = torch.Generator(device="cpu").manual_seed(self.seed)  # initialisation

        nets = TD3Networks.create(obs_dim, act_dim, cfg, self._gen, self.device)
        self.actor, self.critic = nets.actor, nets.critic
        self.actor_target, self.critic_target = nets.actor_target, nets.critic_target
        self.actor_opt, self.critic_opt = nets.actor_opt, nets.critic_opt
        self.engine = FastEngine(cfg, nets) if fast else ReferenceEngine(cfg, nets)

        self.replay = new_replay(cfg, obs_dim, act_dim, self._replay_rng)
        self.top_k = new_top_k(cfg, obs_dim, act_dim, self._topk_rng)
        self.env_steps = 0
        self.grad_steps = 0
        self._update_credit = 0.0
        self._slot_buf = (np.zeros(cfg.batch_size, np.int64), np.zeros(cfg.batch_size))
        # the actor for act(): NumPy views of the parameters (a copy refreshed after each
        # update when the networks live on another device)
        flat = self.actor.flat.detach()
        self._actor_np = flat.numpy() if self.device.type == "cpu" else flat.cpu().numpy()
        self._act_np = numpy_actor(self._actor_np, self.actor.layout.sizes)

    @classmethod
    def from_env(cls, env: Any, config: TD3Config | None = None, seed: int = 0) -> TD3:
        """A learner for ``env``, a :class:`~reftraj.env.ReachEnv` or a gymnasium wrapper of one.

        Dimensions from its spaces, ``n_goals`` from ``len(env.unwrapped.goals)``, goal
        conditioning and the plant from its config.

        Raises:
            ConfigError: ``env`` has no Box observation and action spaces.
        """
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

    # ------------------------------------------------------------------ acting
    def act(self, observation: F32, explore: bool) -> F32:
        """Action in [-1, 1]^act_dim for one observation (obs_dim,), float32.

        With ``explore``: uniform random during the first ``start_steps`` env steps, then the
        actor's action plus Gaussian noise (std ``exploration_noise``), clipped to [-1, 1].

        Raises:
            ConfigError: the observation is not numeric, has the wrong shape or is not finite.
        """
        obs = check_array(observation, "observation", (self.obs_dim,), np.float32)
        if explore and self.env_steps < self.config.start_steps:
            return self._rng.uniform(-1.0, 1.0, self.act_dim).astype(np.float32)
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
        """The current greedy actor as a :class:`~reftraj.learners.protocol.Policy`.

        A snapshot: later training does not change it.
        """
        return policy_from_state(policy_state(self))

    def policy_state(self) -> dict[str, Any]:
        """The greedy actor as plain data.

        Float32 weights, layer sizes, goal conditioning and plant: what
        :meth:`policy_from_state` rebuilds, and what policy files hold.
        """
        return policy_state(self)

    @staticmethod
    def policy_from_state(state: dict[str, Any]) -> Policy:
        """A :class:`Policy` from :meth:`policy_state` output.

        Raises:
            CheckpointError: missing keys or weights that do not fit the layer sizes.
        """
        return policy_from_state(state)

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
            passing the Q-filter, 0 while self-imitation is off); the actor's three are left
            out when no actor step ran. Empty while the replay buffer holds fewer than
            ``batch_size`` transitions, or when the steps round down to none (nothing is
            done then).

        Raises:
            ConfigError: ``n_steps`` is not a non-negative integer, or (prioritized replay) a
                TD error is not finite; the generators may then be up to a chunk of
                :data:`~reftraj.learners.td3_buffers.CHUNK` steps ahead.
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
        b, delay, engine, replay = c.batch_size, c.policy_delay, self.engine, self.replay
        n_actor = (self.grad_steps + n) // delay - self.grad_steps // delay
        top_k = self.top_k if self.self_imitating else None  # fixed in here
        bc = None if top_k is None else bc_minibatches(top_k, b, n_actor)
        critic_sums, actor_sums = [0.0, 0.0], [0.0, 0.0, 0.0]
        with torch_threads(c.num_threads), flush_denormal(c.flush_denormal):
            for noise, draws in minibatch_randomness(c, self.act_dim, self._rng, replay, n):
                for j in range(noise.shape[0]):
                    idx, w = replay.slots(draws[j * b : (j + 1) * b], self._slot_buf)
                    td, loss, q_mean = engine.critic_step(replay, idx, w, noise[j])
                    replay.update_from_td(idx, td)  # the new priorities (PER)
                    critic_sums[0] += loss
                    critic_sums[1] += q_mean
                    self.grad_steps += 1
                    if self.grad_steps % delay == 0:
                        stats = engine.actor_step(None if bc is None else next(bc))
                        for k in range(3):
                            actor_sums[k] += stats[k]
        self._sync_numpy_actor()
        out = {"critic_loss": critic_sums[0] / n, "q_mean": critic_sums[1] / n}
        if n_actor:  # the delayed actor's losses only when an actor step ran
            names = ("actor_loss", "bc_loss", "q_filter_fraction")
            out.update({k: s / n_actor for k, s in zip(names, actor_sums, strict=True)})
        return out

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bit-identically.

        Online and target weights, Adam states, replay and top-K buffers, every generator's
        state and the step counters (:mod:`reftraj.learners.td3_state`); tensors are copies.
        """
        return learner_state(self)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output.

        Everything is validated before anything changes: against this learner's own
        :meth:`state_dict` (keys, types, shapes, dtypes, finiteness, generator states), the
        buffers by fresh buffers' own restore.

        Raises:
            CheckpointError: a key is missing, unexpected or malformed; the message names it
                and the learner is left as it was.
        """
        restore_learner(self, state)

    def _sync_numpy_actor(self) -> None:
        """Refresh the NumPy copy of the actor that :meth:`act` runs (networks not on the CPU)."""
        if self.device.type != "cpu":
            self._actor_np[:] = self.actor.flat.detach().cpu().numpy()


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
