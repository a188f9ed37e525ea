"""Speed of the TD3 learner: one gradient step, and training throughput on BookShelf task 1.

Run: ``python benchmarks/perf_learner.py`` (``--quick`` for a short run, ``--baseline REV`` to
measure another revision's learner beside this one, ``--no-training`` to skip the env
benchmark, ``--out FILE`` to write the report too). Prints, in one run and one process:

* ms per TD3 gradient step (batch 100, the paper's 128-64 networks, twin critics, delayed actor:
  the mean over a critic step and half an actor step), the replay sampling (and for
  prioritized replay the priority update) included, for plain TD3 (uniform replay, no
  self-imitation) and the full variant (prioritized replay, Q-filtered BC on a ready top-K
  buffer), of

  - ``naive``: a plain autograd implementation of the same math written here (``nn.Linear``
    layers, two separate critics, ``torch.optim.Adam``, a Polyak loop over parameters), on the
    same buffers, run on 1 thread with denormals flushed as the learner runs, so that the
    ratios compare implementations only; the issue's yardstick: engine >= 3.5x naive;
  - ``engine``: :class:`reftraj.learners.td3.TD3` with its default (fast) engine;
  - ``reference``: the same learner with ``TD3Config(engine="reference")``, the autograd step
    of :mod:`reftraj.learners.td3`;
  - ``baseline`` (with ``--baseline``, default ``main``): that revision's TD3, loaded from
    ``git archive`` into a temporary package ``reftraj_baseline`` (its imports rewritten) and
    timed in the same process, interleaved; the issue's yardstick: engine within 10% of it.

* training throughput: env steps per second on ``reftraj/BookShelf-1-v0`` (``gymnasium.make``:
  the acceleration plant, the default) for ~5000 env steps, updates included (one gradient
  step per env step at each episode end, as :func:`reftraj.learners.train.train` does), with
  this learner and with the baseline's on the same env, interleaved.

Timings are medians of interleaved repeats, so a change of machine load hits all alike; the
load average is printed before and after (other processes on a 2-core machine show up directly
in the numbers).
"""

from __future__ import annotations

import argparse
import copy
import importlib
import io
import itertools
import os
import re
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from reftraj.learners.replay import Batch, PrioritizedReplay, UniformReplay
from reftraj.learners.td3_config import TD3Config, default_gamma
from reftraj.learners.topk import TopKEpisodes

ROOT = Path(__file__).resolve().parent.parent

OBS, ACT = 12, 6  # BookShelf: 6 joint positions + 6 velocities, 6 velocity commands


# ------------------------------------------------------------------------------ the naive step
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
        # the discount TD3 takes on the acceleration plant when the config leaves it None
        self.gamma = cfg.gamma if cfg.gamma is not None else default_gamma("acceleration")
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
            y = r + self.gamma * (1.0 - d) * torch.min(self.q1_t(s2, a2), self.q2_t(s2, a2))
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


# ------------------------------------------------------------------------------ the baseline
def load_baseline(rev: str) -> Any:
    """The ``reftraj`` package of git revision ``rev`` as the module ``reftraj_baseline`` (its
    absolute imports rewritten), importable beside this one."""
    data = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "reftraj"], check=True, capture_output=True
    ).stdout
    tmp = Path(tempfile.mkdtemp(prefix="reftraj_baseline_"))
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(tmp, filter="data")
    pkg = tmp / "reftraj"
    for path in pkg.rglob("*.py"):  # only the imports: its env registrations stay this one's
        text = re.sub(
            r"^(\s*)(from|import) reftraj\b", r"\1\2 reftraj_baseline", path.read_text(), flags=re.M
        )
        path.write_text(text)
    pkg.rename(tmp / "reftraj_baseline")
    sys.path.insert(0, str(tmp))
    return importlib.import_module("reftraj_baseline.learners.td3")


# ------------------------------------------------------------------------------ the steps
def _fill(replay: Any, top_k: Any, rng: np.random.Generator) -> None:
    n = 20_000
    obs = rng.uniform(-1, 1, (n + 1, OBS)).astype(np.float32)
    act = rng.uniform(-1, 1, (n, ACT)).astype(np.float32)
    rew = rng.normal(size=n)
    done = rng.random(n) < 0.01
    replay.add_batch(obs[:-1], act, rew, obs[1:], done)
    if hasattr(replay, "update_priorities"):  # realistic, spread priorities
        replay.update_priorities(np.arange(n), np.abs(rng.normal(size=n)))
    if top_k is not None:  # the top-K buffer's own package's Episode
        ep_cls = sys.modules[type(top_k).__module__.replace(".topk", ".protocol")].Episode
        for k in range(top_k.k):
            t = 250
            top_k.offer(
                ep_cls(
                    obs[k * t : k * t + t + 1],
                    act[k * t : k * t + t],
                    rew[:t] + k,
                    True,
                    True,
                    False,
                )
            )


def _variant(full: bool, **extra: Any) -> dict[str, Any]:
    return {"prioritized": full, "self_imitation": full, "start_steps": 0, **extra}


def _learner_step(td3_module: Any, kw: dict[str, Any], seed: int = 0) -> Any:
    learner = td3_module.TD3(OBS, ACT, td3_module.TD3Config(**kw), seed=seed)
    _fill(learner.replay, learner.top_k, np.random.default_rng(seed))
    return learner.update


def _naive_step(kw: dict[str, Any], seed: int = 0) -> Any:
    cfg = TD3Config(**kw)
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

    def run(n: int) -> None:
        torch.set_flush_denormal(True)  # as the TD3 class does: a fair comparison
        try:
            for _ in range(n):
                bt = replay.sample(b)
                pr = net.step(bt, top_k.sample(b) if top_k is not None else None)
                replay.update_priorities(bt.indices, pr)
        finally:
            torch.set_flush_denormal(False)

    return run


def bench_steps(n: int, repeats: int, baseline: Any) -> dict[tuple[str, str], float]:
    """ms per gradient step: (variant, implementation) -> median over interleaved repeats."""
    import reftraj.learners.td3 as ours

    out: dict[tuple[str, str], float] = {}
    torch.set_num_threads(1)
    for full in (False, True):
        vname = "full (PER + BC)" if full else "plain TD3"
        runs: dict[str, Any] = {"naive": _naive_step(_variant(full))}
        if baseline is not None:
            runs["baseline"] = _learner_step(baseline, _variant(full))
        runs["engine"] = _learner_step(ours, _variant(full))
        runs["reference"] = _learner_step(ours, _variant(full, engine="reference"))
        for fn in runs.values():
            fn(20)  # warm up (and compile)
        times: dict[str, list[float]] = {k: [] for k in runs}
        for _ in range(repeats):
            for k, fn in runs.items():
                t0 = time.perf_counter()
                fn(n)
                times[k].append((time.perf_counter() - t0) / n * 1e3)
        for k, v in times.items():
            out[(vname, k)] = statistics.median(v)
    return out


def bench_training(td3_module: Any, env_steps: int, seed: int = 0) -> dict[str, float]:
    """Env steps/s on BookShelf-1 with the default TD3 of ``td3_module`` (updates at each
    episode end)."""
    import gymnasium

    import reftraj  # noqa: F401  (registers the envs)

    env = gymnasium.make("reftraj/BookShelf-1-v0")
    learner = td3_module.TD3.from_env(env, td3_module.TD3Config(), seed=seed)
    episode_cls = sys.modules[td3_module.__name__.replace(".td3", ".protocol")].Episode
    obs, _ = env.reset(seed=seed)
    n_obs = env.observation_space.shape[0]  # type: ignore[index]
    max_t = 1000
    obs_buf = np.zeros((max_t + 1, n_obs), dtype=np.float32)
    act_buf = np.zeros((max_t, learner.act_dim), dtype=np.float32)
    rew_buf = np.zeros(max_t)
    t_env = t_act = t_upd = 0.0
    steps = episodes = updates = 0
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
        base = env.unwrapped
        ep = episode_cls(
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
        "steps": steps,
        "episodes": episodes,
        "updates": updates,
        "steps_per_s": steps / wall,
        "env_us": t_env / steps * 1e6,
        "act_us": t_act / steps * 1e6,
        "update_ms": t_upd / max(updates, 1) * 1e3,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions, 2000 env steps")
    parser.add_argument("--baseline", default="main", help="git revision to compare ('' : none)")
    parser.add_argument("--env-steps", type=int, default=None, help="training benchmark steps")
    parser.add_argument("--no-training", action="store_true", help="skip the env benchmark")
    parser.add_argument("--out", type=Path, default=None, help="also write the report here")
    args = parser.parse_args(argv)
    n, repeats = (100, 5) if args.quick else (300, 9)
    from reftraj.run import provenance

    stamp = provenance()
    lines: list[str] = []

    def say(text: str = "") -> None:
        print(text, flush=True)
        lines.append(text)

    say(f"# {stamp['command']} at commit {stamp['commit']} on {stamp['date']}")
    baseline = load_baseline(args.baseline) if args.baseline else None
    say(
        f"torch {torch.__version__}, {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.2f} (1 min); baseline: {args.baseline or 'none'}"
    )
    res = bench_steps(n, repeats, baseline)
    say("\nms per TD3 gradient step, sampling included (batch 100, 128-64, policy delay 2):")
    say(
        f"  {'variant':<17} {'implementation':<10} {'ms':>7} {'naive/this':>11} {'this/baseline':>14}"
    )
    for (v, k), ms in res.items():
        rel = f"{ms / res[(v, 'baseline')]:13.3f}" if (v, "baseline") in res else ""
        say(f"  {v:<17} {k:<10} {ms:7.3f} {res[(v, 'naive')] / ms:10.2f}x {rel}")
    if not args.no_training:
        import reftraj.learners.td3 as ours

        steps = args.env_steps or (2000 if args.quick else 5000)
        mods = {"engine": ours, **({"baseline": baseline} if baseline is not None else {})}
        runs: dict[str, list[dict[str, float]]] = {k: [] for k in mods}
        for _ in range(1 if args.quick else 3):
            for k, mod in mods.items():
                runs[k].append(bench_training(mod, steps))
        say(
            f"\ntraining throughput, reftraj/BookShelf-1-v0 (acceleration plant), {steps} env steps:"
        )
        for k, rs in runs.items():
            med = {key: statistics.median(r[key] for r in rs) for key in rs[0]}
            each = ", ".join(f"{r['steps_per_s']:.0f}" for r in rs)
            say(
                f"  {k:<9} {med['steps_per_s']:5.0f} env steps/s (runs: {each}); per env step: env "
                f"{med['env_us']:.0f} us, act {med['act_us']:.0f} us; per gradient step "
                f"(incl. sampling): {med['update_ms']:.3f} ms"
            )
    say(f"\nload average after: {os.getloadavg()[0]:.2f} (1 min)")
    if args.out is not None:
        args.out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
