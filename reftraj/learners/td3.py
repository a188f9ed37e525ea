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

The defaults are the paper's (appendix): 128-64 ReLU networks, Adam with learning rate 1e-3
for both, gamma 0.9, target decay 0.995 (tau = 0.005), minibatch 100, a prioritized buffer of
1e5 transitions with alpha 0.6 and beta 0.4, top-K with K = 5 (K = 2 per goal and a 20% fill
for goal-conditioned training).

This module is the algorithm: the losses are pure functions, :class:`ReferenceEngine` is the
update step written with autograd on the ``nn.Module`` networks, and :meth:`TD3.update` is the
one loop that samples the minibatches and calls an engine. Change the math here (an n-step
target, another BC weight schedule): :class:`ReferenceEngine` follows, and
``TD3Config(engine="reference")`` runs it. The fast engine
(:class:`reftraj.learners.engine.FastEngine`, the default on the CPU) performs the standard
variant's step with hand-written passes, and is tested against this one.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import Any

import numpy as np
import torch
from torch import Tensor

from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners._state import F32, F64, I64, check_int, check_state, torch_generator_state
from reftraj.learners._torch_runtime import flush_denormal, torch_threads
from reftraj.learners.engine import FastEngine, supports
from reftraj.learners.networks import Actor, FlatAdam, TD3Networks, TwinCritic, numpy_actor
from reftraj.learners.protocol import (
    Episode,
    Policy,
    available_learners,
    register_learner,
    register_policy_loader,
)
from reftraj.learners.replay import PrioritizedReplay, UniformReplay
from reftraj.learners.td3_config import TD3Config
from reftraj.learners.topk import GoalTopK, TopKEpisodes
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

_STATE_VERSION = 1
_CHUNK = 16  # minibatches whose randomness is drawn per generator call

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
        """The critic step on the replay slots ``idx``.

        The critic step on the replay slots ``idx`` (importance weights ``w``, target
        noise ``noise``); returns the TD errors (2, B), the critic loss and mean Q1.
        """
        c, n = self.config, self.nets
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
            c.gamma,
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

        The actor step on the last critic step's states (with the top-K rows ``bc`` =
        (obs, actions, rows), or None) and the targets' Polyak update; returns the actor
        loss, the BC loss and the fraction passing the Q-filter.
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
        self.config = cfg
        self.obs_dim, self.act_dim = obs_dim, act_dim
        self.goal_conditioned = bool(goal_conditioned)
        self.plant = str(plant)
        self.seed = seed
        self.device = torch.device(cfg.device)
        if cfg.engine == "fast" and not supports(cfg):
            raise ConfigError(
                f"engine 'fast' runs on the CPU only, got device {cfg.device!r}; use 'auto' or "
                "'reference'",
                input="engine",
            )

        seqs = np.random.SeedSequence(self.seed).spawn(3)
        self._rng = np.random.Generator(np.random.PCG64(seqs[0]))  # exploration, target noise
        self._replay_rng = np.random.Generator(np.random.PCG64(seqs[1]))
        self._topk_rng = np.random.Generator(np.random.PCG64(seqs[2]))
        self._gen = torch.Generator(device="cpu").manual_seed(self.seed)  # initialisation

        self.actor = Actor(obs_dim, act_dim, cfg.hidden, generator=self._gen).to(self.device)
        self.critic = TwinCritic(obs_dim, act_dim, cfg.hidden, generator=self._gen).to(self.device)
        self.actor_target = self.actor.flat.detach().clone()
        self.critic_target = self.critic.flat.detach().clone()
        self.actor_opt = FlatAdam(self.actor.flat.detach(), cfg.actor_lr, eps=cfg.adam_eps)
        self.critic_opt = FlatAdam(self.critic.flat.detach(), cfg.critic_lr, eps=cfg.adam_eps)
        nets = TD3Networks(
            self.actor,
            self.critic,
            self.actor_target,
            self.critic_target,
            self.actor_opt,
            self.critic_opt,
        )
        fast = cfg.engine == "fast" or (cfg.engine == "auto" and supports(cfg))
        self.engine = FastEngine(cfg, nets) if fast else ReferenceEngine(cfg, nets)

        self.replay = self._new_replay(self._replay_rng)
        self.top_k = self._new_top_k(self._topk_rng)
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
        """A learner for ``env``.

        A learner for ``env`` (a :class:`~reftraj.env.ReachEnv`, possibly gymnasium-wrapped):
        dimensions from its spaces, ``n_goals`` from ``len(env.goals)``, goal conditioning from
        its config.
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
        """The current greedy actor as a :class:`~reftraj.learners.protocol.Policy`.

        The current greedy actor as a :class:`~reftraj.learners.protocol.Policy` (a snapshot:
        later training does not change it).
        """
        act = numpy_actor(self.actor.flat.detach().cpu().numpy().copy(), self.actor.layout.sizes)
        return _policy(act, self.goal_conditioned, self.plant)

    def policy_state(self) -> dict[str, Any]:
        """The greedy actor as plain data.

        The greedy actor as plain data (float32 weights, layer sizes, goal conditioning):
        what :meth:`policy_from_state` rebuilds, and what policy files hold.
        """
        return {
            "actor": self.actor.flat.detach().cpu().numpy().copy(),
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
            passing the Q-filter, 0 while self-imitation is off). NaN where no step of that
            kind ran. Empty while the replay buffer holds fewer than ``batch_size``
            transitions (nothing is done then).

        Raises:
            ConfigError: ``n_steps`` is not a non-negative integer, or a TD error is not
                finite (the generators may then be up to a chunk of 16 steps ahead).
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
        bc = self._bc_minibatches(n_actor) if self.self_imitating else None  # fixed in here
        critic_sums, actor_sums = [0.0, 0.0], [0.0, 0.0, 0.0]
        with torch_threads(c.num_threads), flush_denormal(c.flush_denormal):
            for noise, draws in self._minibatch_randomness(n):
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
        if self.device.type != "cpu":
            self._actor_np[:] = self.actor.flat.detach().cpu().numpy()
        out = {"critic_loss": critic_sums[0] / n, "q_mean": critic_sums[1] / n}
        if n_actor:  # the delayed actor's losses only when an actor step ran
            names = ("actor_loss", "bc_loss", "q_filter_fraction")
            out.update({k: s / n_actor for k, s in zip(names, actor_sums, strict=True)})
        return out

    def _minibatch_randomness(self, n: int) -> Iterator[tuple[F32, Any]]:
        """The random numbers of ``n`` steps.

        ``_CHUNK`` steps per generator call (the same numbers as step by step): the clipped
        target-policy noise (k, B, act_dim) and the replay's draws of k minibatches
        (:meth:`UniformReplay.draw`).
        """
        c = self.config
        done = 0
        while done < n:
            k = min(_CHUNK, n - done)
            noise = self._rng.standard_normal((k, c.batch_size, self.act_dim), dtype=np.float32)
            noise *= c.policy_noise
            np.clip(noise, -c.noise_clip, c.noise_clip, out=noise)
            yield noise, self.replay.draw(k * c.batch_size)
            done += k

    def _bc_minibatches(self, n: int) -> Iterator[tuple[F32, F32, I64]]:
        """``n`` top-K minibatches ``(obs, actions, rows)``, drawn ``_CHUNK`` at a time."""
        top_k, b = self.top_k, self.config.batch_size
        assert top_k is not None
        done = 0
        while done < n:
            k = min(_CHUNK, n - done)
            obs, act, rows = top_k.draw_rows(k * b)
            for j in range(k):
                yield obs, act, rows[j * b : (j + 1) * b]
            done += k

    # ------------------------------------------------------------------ checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue bit-identically.

        Online and target weights, Adam states, replay and top-K buffers, every generator's state
        and the step counters.
        """
        return {
            "version": _STATE_VERSION,
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "config": self.config.to_dict(),
            "actor": self.actor.flat.detach().cpu().clone(),
            "critic": self.critic.flat.detach().cpu().clone(),
            "actor_target": self.actor_target.cpu().clone(),
            "critic_target": self.critic_target.cpu().clone(),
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
        """Restore :meth:`state_dict` output.

        Everything is validated before anything changes: against this learner's own
        :meth:`state_dict` (keys, types, shapes, dtypes, finiteness, generator states), the buffers
        by fresh buffers' own restore.

        Raises:
            CheckpointError: a key is missing, unexpected or malformed; the message names it
                and the learner is left as it was.
        """
        mine = self.state_dict()
        check_state(
            state,
            mine,
            "TD3",
            equal=("version", "obs_dim", "act_dim"),
            opaque=("config", "replay", "top_k"),
        )
        credit = state["counters"]["update_credit"]
        if not 0 <= credit < 1:
            raise CheckpointError(
                f"TD3 checkpoint key 'counters.update_credit' must be in [0, 1), got {credit!r}",
                input="counters.update_credit",
            )
        torch_generator_state(state["rng"]["torch"], "TD3", "rng.torch")
        gens = {}
        for key in ("replay", "top_k"):
            gens[key] = np.random.Generator(np.random.PCG64())
            gens[key].bit_generator.state = state["rng"][key]
        # the buffers: loaded into fresh ones (their own validation), swapped in at the end
        replay, top_k = self._new_replay(gens["replay"]), self._new_top_k(gens["top_k"])
        for key, buf in (("replay", replay), ("top_k", top_k)):
            sub = state[key]
            if buf is None or sub is None:
                if (buf is None) != (sub is None):
                    raise CheckpointError(
                        f"TD3 checkpoint key {key!r} is {'empty' if sub is None else 'a buffer'}"
                        f", but this learner has self_imitation={self.config.self_imitation}",
                        input=key,
                    )
                continue
            try:
                buf.load_state_dict(sub)
            except CheckpointError as exc:
                raise CheckpointError(
                    f"TD3 checkpoint key {key!r}: {exc}", input=f"{key}.{exc.input}"
                ) from exc

        # commit (nothing below can fail on a validated state)
        with torch.no_grad():
            self.actor.flat.copy_(state["actor"])
            self.critic.flat.copy_(state["critic"])
            self.actor_target.copy_(state["actor_target"])
            self.critic_target.copy_(state["critic_target"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self._rng.bit_generator.state = state["rng"]["numpy"]
        self._replay_rng, self._topk_rng = gens["replay"], gens["top_k"]
        self.replay, self.top_k = replay, top_k
        self._gen.set_state(state["rng"]["torch"])
        self.env_steps = int(state["counters"]["env_steps"])
        self.grad_steps = int(state["counters"]["grad_steps"])
        self._update_credit = float(credit)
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
