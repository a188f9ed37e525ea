"""Hyperparameters of the paper's TD3 variant (:class:`~reftraj.learners.td3.TD3`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any

import torch

from reftraj.errors import ConfigError

__all__ = ["ENGINES", "GAMMAS", "TD3Config", "default_gamma"]

ENGINES = ("auto", "fast", "reference")


#: The discount by plant when :attr:`TD3Config.gamma` is None: the paper's 0.9 on its velocity
#: plant (a command is applied at once: ~10 steps of horizon suffice); 0.98 (~50 steps, 0.175 s)
#: where the velocity follows the command within the acceleration limits and stopping from full
#: speed takes 0.1-0.3 s (measured: ``docs/learning.md``).
GAMMAS: dict[str, float] = {"velocity": 0.9, "acceleration": 0.98, "jerk": 0.98}


def default_gamma(plant: str) -> float:
    """The discount :class:`TD3` uses on ``plant`` when its config leaves ``gamma`` None.

    Raises:
        ConfigError: an unknown plant (the known ones are named).
    """
    if plant not in GAMMAS:
        raise ConfigError(
            f"plant must be one of {sorted(GAMMAS)}, got {plant!r}", input="plant", value=plant
        )
    return GAMMAS[plant]


@dataclass(frozen=True)
class TD3Config:
    """Hyperparameters of :class:`TD3` (defaults: the paper's appendix where it gives them).

    Attributes:
        hidden: hidden layer widths of actor and critics (paper: 128, 64).
        actor_lr: Adam learning rate of the actor (paper: 1e-3).
        critic_lr: Adam learning rate of the critics (paper: 1e-3).
        adam_eps: Adam's denominator offset (TensorFlow's default 1e-8; the paper used TF's
            defaults besides the learning rate).
        gamma: discount factor in [0, 1]; None (the default): the plant's,
            :func:`default_gamma`: the paper's 0.9 on its velocity plant, 0.98 on the
            acceleration and jerk plants, where stopping from full speed takes tens of control
            steps and 0.9's horizon of ~10 steps cannot see a collision or an overshoot coming
            in time (``docs/learning.md``).
        tau: Polyak step of the target networks in (0, 1] (paper: decay 0.995, tau 0.005).
        batch_size: minibatch size of the critic and actor updates (paper: 100), also the
            size of the top-K batch of the behaviour-cloning loss.
        policy_noise: std of the Gaussian target-policy smoothing noise, in action units
            (actions are in [-1, 1]; TD3's 0.2).
        noise_clip: the smoothing noise is clipped to +-noise_clip (TD3's 0.5).
        policy_delay: actor and target updates every this many critic updates (TD3's 2).
        exploration_noise: std of the Gaussian noise added to the actor's action when
            exploring (the sum is clipped to [-1, 1]); 0.2, not TD3's usual 0.1, chosen by
            experiment (``docs/learning.md``).
        start_steps: the first ``start_steps`` env steps act uniformly at random in [-1, 1]
            (filling the buffer before the actor means anything); 0 disables.
        buffer_size: replay capacity in transitions (paper: 1e5).
        prioritized: prioritized replay (paper) instead of uniform replay.
        per_alpha: priority exponent (paper: 0.6).
        per_beta: importance-sampling exponent (paper: 0.4, fixed).
        per_eps: added to |TD| before the exponent (1e-6).
        self_imitation: add the behaviour-cloning loss on the top-K episodes (paper).
        bc_weight: lambda_BC, the weight of L_BC against -Q1 in the actor loss. The paper does
            not give its value; 1.0 makes a unit squared action error (actions in [-1, 1])
            weigh like a unit of Q, and with gamma = 0.9 (0.98) the Q values stay of the order
            of ten (fifty) rewards, so neither term drowns the other.
        q_filter: apply L_BC only where Q1 rates the stored action above the actor's
            (Nair et al. 2018); False imitates every sample.
        top_k: episodes kept by the top-K buffer (paper: 5); self-imitation starts once it
            holds ``top_k`` episodes.
        goal_top_k: episodes kept per goal when ``n_goals`` > 1 (paper: 2).
        goal_min_fill: fraction of the ``n_goals * goal_top_k`` slots that must hold episodes
            before self-imitation starts (paper: 0.2).
        n_goals: number of training goals; > 1 uses a per-goal top-K buffer
            (:class:`~reftraj.learners.topk.GoalTopK`). ``TD3.from_env`` sets it from the env.
        updates_per_step: gradient steps per env step: ``update(n)`` runs
            ``updates_per_step * n`` steps (the fractional part carries over).
        device: torch device of the networks and the update ("cpu", "cuda", ...).
        num_threads: torch intra-op threads during :meth:`TD3.update` (restored after); None
            leaves torch's setting. Batch-100 matmuls are fastest on 1 thread.
        flush_denormal: flush denormal floats to zero during :meth:`TD3.update` (restored
            after), as TensorFlow does on CPUs. Dead ReLU units leave Adam moments decaying
            through the denormal range, where x86 arithmetic is ~100x slower; flushing changes
            values below 1.2e-38 only.
        engine: what performs the update step (:mod:`reftraj.learners.engine`): ``"fast"``
            (hand-written passes, CPU only), ``"reference"`` (the autograd step written out in
            :mod:`reftraj.learners.td3`, any device) or ``"auto"`` (fast where it supports the
            configuration, the reference otherwise). Both compute the same step to float32
            rounding; a run is bit-reproducible with either, not across them.
    """

    hidden: tuple[int, ...] = (128, 64)
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3
    adam_eps: float = 1e-8
    gamma: float | None = None
    tau: float = 0.005
    batch_size: int = 100
    policy_noise: float = 0.2
    noise_clip: float = 0.5
    policy_delay: int = 2
    exploration_noise: float = 0.2
    start_steps: int = 1000
    buffer_size: int = 100_000
    prioritized: bool = True
    per_alpha: float = 0.6
    per_beta: float = 0.4
    per_eps: float = 1e-6
    self_imitation: bool = True
    bc_weight: float = 1.0
    q_filter: bool = True
    top_k: int = 5
    goal_top_k: int = 2
    goal_min_fill: float = 0.2
    n_goals: int = 1
    updates_per_step: float = 1.0
    device: str = "cpu"
    num_threads: int | None = 1
    flush_denormal: bool = True
    engine: str = "auto"

    def __post_init__(self) -> None:
        try:
            hidden = tuple(int(h) for h in self.hidden)
        except (TypeError, ValueError):
            raise ConfigError(
                f"hidden must be a sequence of layer widths, got {self.hidden!r}", input="hidden"
            ) from None
        if not hidden or any(h < 1 for h in hidden):
            raise ConfigError(f"hidden widths must be >= 1, got {self.hidden!r}", input="hidden")
        object.__setattr__(self, "hidden", hidden)

        def num(name: str, lo: float, hi: float, lo_open: bool, hi_open: bool = False) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"{name} must be a finite number, got {v!r}", input=name)
            bad = (v <= lo if lo_open else v < lo) or (v >= hi if hi_open else v > hi)
            if bad:
                lb, rb = "(" if lo_open else "[", ")" if hi_open else "]"
                raise ConfigError(f"{name} must be in {lb}{lo}, {hi}{rb}, got {v}", input=name)

        inf = math.inf
        for name in ("actor_lr", "critic_lr", "adam_eps"):
            num(name, 0.0, inf, True, True)
        if self.gamma is not None:
            num("gamma", 0.0, 1.0, False)
        num("tau", 0.0, 1.0, True)
        for name in ("policy_noise", "noise_clip", "exploration_noise", "bc_weight"):
            num(name, 0.0, inf, False, True)
        num("per_alpha", 0.0, inf, False, True)
        num("per_beta", 0.0, 1.0, False)
        num("per_eps", 0.0, inf, True, True)
        num("goal_min_fill", 0.0, 1.0, True)
        num("updates_per_step", 0.0, inf, False, True)

        def count(name: str, lo: int) -> None:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigError(f"{name} must be an integer >= {lo}, got {v!r}", input=name)

        for name in ("batch_size", "policy_delay", "buffer_size", "top_k", "goal_top_k"):
            count(name, 1)
        count("n_goals", 1)
        count("start_steps", 0)
        if self.num_threads is not None:
            count("num_threads", 1)
        for name in ("prioritized", "self_imitation", "q_filter", "flush_denormal"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(
                    f"{name} must be True or False, got {getattr(self, name)!r}", input=name
                )
        if self.engine not in ENGINES:
            raise ConfigError(
                f"engine must be one of {ENGINES}, got {self.engine!r}", input="engine"
            )
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError) as exc:
            raise ConfigError(
                f"device must be a torch device string, got {self.device!r}", input="device"
            ) from exc

    @classmethod
    def from_dict(cls, values: Mapping[str, Any]) -> TD3Config:
        """Build from a mapping (e.g. a TOML table); unknown keys are refused by name."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ConfigError(
                f"unknown TD3Config keys {unknown}; valid keys are {sorted(known)}",
                input=unknown[0],
            )
        return cls(**dict(values))

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict (``hidden`` as a list), e.g. for TOML or a checkpoint."""
        d = asdict(self)
        d["hidden"] = list(self.hidden)
        return d
