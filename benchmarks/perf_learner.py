"""Speed of the TD3 learner: one gradient step, and training throughput on BookShelf task 1.

Run: ``python benchmarks/perf_learner.py`` (``--quick`` for a short run, ``--threads 1 2`` to
compare torch thread counts, ``--no-training`` to skip the env benchmark). Prints, in one run
and one process:

* ms per TD3 gradient step (batch 100, the paper's 128-64 networks, twin critics, delayed actor:
  the mean over a critic step and half an actor step) for

  - ``naive``: a plain autograd implementation of the same math written here (``nn.Linear``
    layers, two separate critics, ``torch.optim.Adam``, Polyak loop over parameters), the
    reference every ratio is taken against (run on 1 thread and with denormals flushed, as
    the TD3 class runs, so that the ratios compare implementations only);
  - ``ours``: :class:`reftraj.learners.td3.TD3` (hand-written gradients, fused flat Adam);

  each for plain TD3 (uniform replay, no self-imitation) and the full variant (prioritized
  replay, Q-filtered BC on a ready top-K buffer), with the replay sampling excluded (the same
  pre-drawn minibatch every step) and included (sampling, and for PER the priority update).
  Target: ours <= 0.6 ms per step on a 2-core machine.
* training throughput: env steps per second on ``reftraj/BookShelf-1-v0`` (``gymnasium.make``)
  for ~5000 env steps, updates included (one gradient step per env step at each episode end, as
  :func:`reftraj.learners.train.train` does), and the share of time in env, act and update.

Timings are medians of interleaved repeats, so a change of machine load hits all alike; the
load average is printed before and after (other processes on a 2-core machine show up directly
in the numbers).
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import itertools

from reftraj.learners.protocol import Episode
from reftraj.learners.replay import Batch, PrioritizedReplay, UniformReplay
from reftraj.learners.td3 import TD3
from reftraj.learners.td3_config import TD3Config
from reftraj.learners.topk import TopKEpisodes

OBS, ACT = 12, 6  # BookShelf: 6 joint positions + 6 velocities, 6 velocity commands


# ------------------------------------------------------------------------------ the reference
class _Critic(nn.Module):
    def __init__(self, o: int, a: int, hidden: tuple[int, ...]) -> None:
        super().__init__()
        sizes = (o + a, *hidden)
        layers: list[nn.Module] = []
        for i, j in itertools.pairwise(sizes):
            layers += [nn.Linear(i, j), nn.ReLU()]
        self.net = nn.Sequential(*layers, nn.Linear(sizes[-1], 1))

    def forward(self, s: Tensor, a: Tensor) -> Tensor:
        return self.net(torch.cat([s, a], 1))


class NaiveTD3:
    """TD3 + PER weights + Q-filtered BC written the usual way (Fujimoto et al.'s reference
    implementation plus the paper's additions): autograd, ``torch.optim.Adam``, two critics."""

    def __init__(self, cfg: TD3Config, seed: int = 0) -> None:
        self.cfg = cfg
        sizes = (OBS, *cfg.hidden)
        layers: list[nn.Module] = []
        for i, j in itertools.pairwise(sizes):
            layers += [nn.Linear(i, j), nn.ReLU()]
        self.actor = nn.Sequential(*layers, nn.Linear(sizes[-1], ACT), nn.Tanh())
        self.q1, self.q2 = _Critic(OBS, ACT, cfg.hidden), _Critic(OBS, ACT, cfg.hidden)
        self.actor_t = copy.deepcopy(self.actor)
        self.q1_t, self.q2_t = copy.deepcopy(self.q1), copy.deepcopy(self.q2)
        self.a_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.c_opt = torch.optim.Adam(
            [*self.q1.parameters(), *self.q2.parameters()], lr=cfg.critic_lr
        )
        self.gen = torch.Generator().manual_seed(seed)
        self.it = 0

    def step(self, batch: Batch, bc: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
        c = self.cfg
        s, a = torch.from_numpy(batch.obs), torch.from_numpy(batch.actions)
        r = torch.from_numpy(batch.rewards).unsqueeze(1)
        s2 = torch.from_numpy(batch.next_obs)
        d = torch.from_numpy(batch.dones).unsqueeze(1)
        w = torch.from_numpy(batch.weights).unsqueeze(1)
        self.it += 1
        with torch.no_grad():
            noise = torch.randn(a.shape, generator=self.gen) * c.policy_noise
            noise = noise.clamp(-c.noise_clip, c.noise_clip)
            a2 = (self.actor_t(s2) + noise).clamp(-1.0, 1.0)
            y = r + c.gamma * (1.0 - d) * torch.min(self.q1_t(s2, a2), self.q2_t(s2, a2))
        td1, td2 = self.q1(s, a) - y, self.q2(s, a) - y
        loss = (w * td1.pow(2)).mean() + (w * td2.pow(2)).mean()
        self.c_opt.zero_grad()
        loss.backward()
        self.c_opt.step()
        prio = torch.max(td1.abs(), td2.abs()).detach().squeeze(1).numpy()
        if self.it % c.policy_delay == 0:
            actor_loss = -self.q1(s, self.actor(s)).mean()
            if bc is not None:
                sb, ab = torch.from_numpy(bc[0]), torch.from_numpy(bc[1])
                pib = self.actor(sb)
                with torch.no_grad():
                    keep = (self.q1(sb, ab) > self.q1(sb, pib)).float()
                bc_loss = (((pib - ab) ** 2).sum(1, keepdim=True) * keep).mean()
                actor_loss = actor_loss + c.bc_weight * bc_loss
            self.a_opt.zero_grad()
            actor_loss.backward()
            self.a_opt.step()
            with torch.no_grad():
                for net, tgt in (
                    (self.actor, self.actor_t),
                    (self.q1, self.q1_t),
                    (self.q2, self.q2_t),
                ):
                    for p, tp in zip(net.parameters(), tgt.parameters(), strict=True):
                        tp.mul_(1.0 - c.tau).add_(p, alpha=c.tau)
        return prio


# ------------------------------------------------------------------------------ helpers
class _FixedReplay:
    """Hands out the same minibatch every time (sampling excluded from the timing); a request
    for k minibatches at once gets k copies."""

    def __init__(self, batch: Batch) -> None:
        self.batch = batch
        self._tiled: dict[int, Batch] = {}

    def sample(self, batch_size: int) -> Batch:
        k = batch_size // len(self.batch.rewards)
        if k not in self._tiled:
            b = self.batch
            self._tiled[k] = Batch(
                *(np.concatenate([getattr(b, f)] * k) for f in Batch.__dataclass_fields__)
            )
        return self._tiled[k]

    def __len__(self) -> int:
        return 10**9


class _FixedTopK:
    ready = True

    def __init__(self, obs: np.ndarray, act: np.ndarray) -> None:
        self.pair = (obs, act)

    def sample(self, batch_size: int) -> tuple[np.ndarray, np.ndarray]:
        k = batch_size // len(self.pair[0])
        return np.concatenate([self.pair[0]] * k), np.concatenate([self.pair[1]] * k)


def _fill(replay: UniformReplay, top_k: TopKEpisodes | None, rng: np.random.Generator) -> None:
    n = 20_000
    obs = rng.uniform(-1, 1, (n + 1, OBS)).astype(np.float32)
    act = rng.uniform(-1, 1, (n, ACT)).astype(np.float32)
    rew = rng.normal(size=n)
    done = rng.random(n) < 0.01
    replay.add_batch(obs[:-1], act, rew, obs[1:], done)
    if isinstance(replay, PrioritizedReplay):  # realistic, spread priorities
        idx = np.arange(n)
        replay.update_priorities(idx, np.abs(rng.normal(size=n)))
    if top_k is not None:
        for k in range(top_k.k):
            t = 250
            top_k.offer(
                Episode(
                    obs[k * t : k * t + t + 1],
                    act[k * t : k * t + t],
                    rew[:t] + k,
                    True,
                    True,
                    False,
                )
            )


def _variant(full: bool, **extra: Any) -> TD3Config:
    return TD3Config(prioritized=full, self_imitation=full, start_steps=0, **extra)


def _ours(cfg: TD3Config, fixed: bool, seed: int = 0) -> TD3:
    learner = TD3(OBS, ACT, cfg, seed=seed)
    rng = np.random.default_rng(seed)
    _fill(learner.replay, learner.top_k, rng)
    if fixed:
        batch = learner.replay.sample(cfg.batch_size)
        learner.replay = _FixedReplay(batch)  # type: ignore[assignment]
        if learner.top_k is not None:
            learner.top_k = _FixedTopK(*learner.top_k.sample(cfg.batch_size))  # type: ignore[assignment]
    return learner


def _naive(cfg: TD3Config, fixed: bool, seed: int = 0) -> Any:
    rng = np.random.default_rng(seed)
    replay: UniformReplay = (
        PrioritizedReplay(cfg.buffer_size, OBS, ACT, np.random.default_rng(1))
        if cfg.prioritized
        else UniformReplay(cfg.buffer_size, OBS, ACT, np.random.default_rng(1))
    )
    top_k = (
        TopKEpisodes(cfg.top_k, OBS, ACT, np.random.default_rng(2)) if cfg.self_imitation else None
    )
    _fill(replay, top_k, rng)
    net = NaiveTD3(cfg, seed)
    b = cfg.batch_size
    batch = replay.sample(b)
    pair = top_k.sample(b) if top_k is not None else None

    def run(n: int) -> None:
        torch.set_flush_denormal(True)  # as the TD3 class does: a fair comparison
        try:
            steps(n)
        finally:
            torch.set_flush_denormal(False)

    def steps(n: int) -> None:
        for _ in range(n):
            if fixed:
                net.step(batch, pair)
                continue
            bt = replay.sample(b)
            pr = net.step(bt, top_k.sample(b) if top_k is not None else None)
            if isinstance(replay, PrioritizedReplay):
                replay.update_priorities(bt.indices, pr)

    return run


def bench_steps(n: int, repeats: int, threads: list[int]) -> dict[tuple[str, str, str], float]:
    """ms per gradient step: (variant, sampling, implementation) -> median."""
    out: dict[tuple[str, str, str], float] = {}
    for full in (False, True):
        vname = "full (PER + BC)" if full else "plain TD3"
        for fixed in (True, False):
            sname = "excluded" if fixed else "included"
            runs: dict[str, Any] = {}
            torch.set_num_threads(1)
            runs["naive"] = _naive(_variant(full), fixed)
            for nt in threads:
                lab = "ours" if len(threads) == 1 else f"ours ({nt} thr)"
                learner = _ours(_variant(full, num_threads=nt), fixed)
                runs[lab] = learner.update
            for fn in runs.values():
                fn(20)  # warm up
            times: dict[str, list[float]] = {k: [] for k in runs}
            for _ in range(repeats):
                for k, fn in runs.items():
                    t0 = time.perf_counter()
                    fn(n)
                    times[k].append((time.perf_counter() - t0) / n * 1e3)
            for k, v in times.items():
                out[(vname, sname, k)] = statistics.median(v)
    return out


def bench_training(env_steps: int, seed: int = 0) -> dict[str, float]:
    """Env steps/s on BookShelf-1 with the default TD3 (updates at each episode end)."""
    import gymnasium

    import reftraj  # noqa: F401  (registers the envs)

    t0 = time.perf_counter()
    env = gymnasium.make("reftraj/BookShelf-1-v0")
    t_make = time.perf_counter() - t0
    learner = TD3.from_env(env, TD3Config(), seed=seed)
    obs, _ = env.reset(seed=seed)
    n_obs = env.observation_space.shape[0]  # type: ignore[index]
    max_t = 1000
    obs_buf = np.zeros((max_t + 1, n_obs), dtype=np.float32)
    act_buf = np.zeros((max_t, learner.act_dim), dtype=np.float32)
    rew_buf = np.zeros(max_t)
    t_env = t_act = t_upd = 0.0
    steps = episodes = updates = successes = 0
    t_start = time.perf_counter()
    while steps < env_steps:
        obs_buf[0] = obs
        t = 0
        term = trunc = False
        info: dict[str, Any] = {}
        while not (term or trunc):
            ta = time.perf_counter()
            action = learner.act(obs, explore=True)
            tb = time.perf_counter()
            nxt, rew, term, trunc, info = env.step(action)
            tc = time.perf_counter()
            learner.observe(obs, action, float(rew), nxt, term)
            t_act += tb - ta
            t_env += tc - tb
            act_buf[t], rew_buf[t] = action, rew
            t += 1
            obs_buf[t] = nxt
            obs = nxt
        steps += t
        episodes += 1
        successes += int(bool(info.get("is_success", False)))
        base = env.unwrapped
        ep = Episode(
            obs_buf[: t + 1].copy(),
            act_buf[:t].copy(),
            rew_buf[:t].copy(),
            terminated=bool(term),
            reached=bool(info.get("reached", term)),
            collided=bool(getattr(base, "episode_collision", False)),
        )
        tu = time.perf_counter()
        learner.end_episode(ep)
        if learner.update(t):
            updates += t
        t_upd += time.perf_counter() - tu
        obs, _ = env.reset()
    wall = time.perf_counter() - t_start
    return {
        "make_s": t_make,
        "steps": steps,
        "episodes": episodes,
        "successes": successes,
        "updates": updates,
        "wall_s": wall,
        "steps_per_s": steps / wall,
        "env_us": t_env / steps * 1e6,
        "act_us": t_act / steps * 1e6,
        "update_ms": t_upd / max(updates, 1) * 1e3,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, 2000 env steps")
    parser.add_argument("--threads", type=int, nargs="+", default=[1], help="torch threads")
    parser.add_argument("--env-steps", type=int, default=None, help="training benchmark steps")
    parser.add_argument("--no-training", action="store_true", help="skip the env benchmark")
    args = parser.parse_args(argv)
    n, repeats = (100, 5) if args.quick else (300, 9)
    print(
        f"torch {torch.__version__}, {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.2f} (1 min)"
    )
    res = bench_steps(n, repeats, args.threads)
    print("\nms per TD3 gradient step (batch 100, 128-64, twin critics, policy delay 2):")
    print(f"  {'variant':<17} {'sampling':<9} {'implementation':<16} {'ms':>7} {'vs naive':>9}")
    for (v, s, k), ms in res.items():
        ref = res[(v, s, "naive")]
        print(f"  {v:<17} {s:<9} {k:<16} {ms:7.3f} {ref / ms:8.2f}x")
    if not args.no_training:
        steps = args.env_steps or (2000 if args.quick else 5000)
        tr = bench_training(steps)
        print(f"\ntraining throughput, reftraj/BookShelf-1-v0 (make: {tr['make_s']:.2f} s):")
        print(
            f"  {tr['steps']} env steps, {tr['episodes']} episodes, {tr['updates']} gradient "
            f"steps in {tr['wall_s']:.1f} s: {tr['steps_per_s']:.0f} env steps/s "
            f"({tr['successes']} clean successes)"
        )
        print(
            f"  per env step: env {tr['env_us']:.0f} us, act {tr['act_us']:.0f} us; "
            f"per gradient step (incl. sampling): {tr['update_ms']:.3f} ms"
        )
    print(f"\nload average after: {os.getloadavg()[0]:.2f} (1 min)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
