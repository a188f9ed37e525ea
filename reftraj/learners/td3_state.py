"""TD3 as plain data and back: the learner's checkpoint and the greedy actor's policy state.

The persistence half of :class:`~reftraj.learners.td3.TD3`, kept out of ``td3.py`` so that it
reads as the algorithm. :meth:`TD3.state_dict <reftraj.learners.td3.TD3.state_dict>` and
:meth:`TD3.load_state_dict <reftraj.learners.td3.TD3.load_state_dict>` are
:func:`learner_state` and :func:`restore_learner` (which read the learner's generators and
counters, its private attributes); :meth:`TD3.policy_state
<reftraj.learners.td3.TD3.policy_state>` and :meth:`TD3.policy_from_state
<reftraj.learners.td3.TD3.policy_from_state>` are :func:`policy_state` and
:func:`policy_from_state` (what policy files hold).
"""

from __future__ import annotations

import itertools
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from reftraj._diff import describe_differences, differences
from reftraj.errors import CheckpointError
from reftraj.learners._state import F32, check_state, torch_generator_state
from reftraj.learners.networks import numpy_actor
from reftraj.learners.protocol import Policy
from reftraj.learners.td3_buffers import new_replay, new_top_k

if TYPE_CHECKING:
    from collections.abc import Callable

    from reftraj.learners.td3 import TD3

__all__ = [
    "STATE_VERSION",
    "learner_state",
    "make_policy",
    "policy_from_state",
    "policy_state",
    "restore_learner",
]

#: Version of :func:`learner_state`'s layout; a checkpoint of another version is refused.
STATE_VERSION = 1


# ------------------------------------------------------------------------------ policies
def make_policy(act: Callable[[F32], F32], goal_conditioned: bool, plant: str) -> Policy:
    """The :class:`Policy` named ``"td3"`` around the NumPy actor ``act``.

    On the ``"jerk"`` plant the policy observes the accelerations too.
    """
    return Policy(
        act,
        goal_conditioned=goal_conditioned,
        name="td3",
        observe_acceleration=plant == "jerk",
        plant=plant,
    )


def policy_state(learner: TD3) -> dict[str, Any]:
    """The learner's greedy actor: float32 weights (a copy), layer sizes, goal flag, plant."""
    return {
        "actor": learner.actor.flat.detach().cpu().numpy().copy(),
        "sizes": [int(s) for s in learner.actor.layout.sizes],
        "goal_conditioned": bool(learner.goal_conditioned),
        "plant": learner.plant,
    }


def policy_from_state(state: dict[str, Any]) -> Policy:
    """The policy of :func:`policy_state` output.

    Files written before plants existed have no ``"plant"`` and get the paper's
    ``"velocity"``.

    Raises:
        CheckpointError: missing keys, or weights that do not fit the layer sizes.
    """
    try:
        sizes = tuple(int(s) for s in state["sizes"])
        flat = np.ascontiguousarray(state["actor"], dtype=np.float32)
        goal_conditioned = bool(state["goal_conditioned"])
        plant = str(state.get("plant", "velocity"))
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f"policy state is malformed: {exc!r}", input="policy") from exc
    n = sum(i * o + o for i, o in itertools.pairwise(sizes))
    if len(sizes) < 2 or flat.shape != (n,):
        raise CheckpointError(
            f"policy weights have shape {flat.shape}, layer sizes {sizes} need ({n},)",
            input="policy",
        )
    return make_policy(numpy_actor(flat, sizes), goal_conditioned, plant)


# ------------------------------------------------------------------------------ checkpoints
def learner_state(learner: TD3) -> dict[str, Any]:
    """The checkpoint of ``learner`` (the body of :meth:`TD3.state_dict`); tensors are copies."""
    return {
        "version": STATE_VERSION,
        "obs_dim": learner.obs_dim,
        "act_dim": learner.act_dim,
        "config": learner.config.to_dict(),
        "actor": learner.actor.flat.detach().cpu().clone(),
        "critic": learner.critic.flat.detach().cpu().clone(),
        "actor_target": learner.actor_target.cpu().clone(),
        "critic_target": learner.critic_target.cpu().clone(),
        "actor_opt": learner.actor_opt.state_dict(),
        "critic_opt": learner.critic_opt.state_dict(),
        "replay": learner.replay.state_dict(),
        "top_k": None if learner.top_k is None else learner.top_k.state_dict(),
        "rng": {
            "numpy": learner._rng.bit_generator.state,
            "replay": learner._replay_rng.bit_generator.state,
            "top_k": learner._topk_rng.bit_generator.state,
            "torch": learner._gen.get_state(),
        },
        "counters": {
            "env_steps": learner.env_steps,
            "grad_steps": learner.grad_steps,
            "update_credit": learner._update_credit,
        },
    }


#: TD3Config fields that may differ on resume: where and how fast the update runs, not what
#: it computes (the engines agree to float32 rounding only, so ``engine`` is compared).
_CONFIG_FREE = ("device", "num_threads")


def restore_learner(learner: TD3, state: dict[str, Any]) -> None:
    """Load ``state`` into ``learner`` (the body of :meth:`TD3.load_state_dict`).

    Validates first, against the learner's own :func:`learner_state` and, for the buffers, by
    loading them into fresh buffers (their own validation); then swaps everything in.

    Raises:
        CheckpointError: the first key that is missing, unexpected or malformed, by name; the
            learner is left as it was.
    """
    check_state(
        state,
        learner_state(learner),
        "TD3",
        equal=("version", "obs_dim", "act_dim"),
        opaque=("config", "replay", "top_k"),
    )
    saved = state["config"] if isinstance(state["config"], dict) else {}
    diff = differences(saved, learner.config.to_dict(), ignore=_CONFIG_FREE)
    if diff:
        raise CheckpointError(
            "TD3 checkpoint of another configuration: "
            f"{describe_differences(saved, learner.config.to_dict(), diff)} (the checkpoint's "
            "first; a run made when gamma defaulted to 0.9 on every plant resumes with "
            "--set td3.gamma=0.9, or [training.td3] gamma = 0.9)",
            input="config." + diff[0],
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
    c, o, a = learner.config, learner.obs_dim, learner.act_dim
    replay, top_k = new_replay(c, o, a, gens["replay"]), new_top_k(c, o, a, gens["top_k"])
    for key, buf in (("replay", replay), ("top_k", top_k)):
        sub = state[key]
        if buf is None or sub is None:
            if (buf is None) != (sub is None):
                raise CheckpointError(
                    f"TD3 checkpoint key {key!r} is {'empty' if sub is None else 'a buffer'}"
                    f", but this learner has self_imitation={c.self_imitation}",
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
        learner.actor.flat.copy_(state["actor"])
        learner.critic.flat.copy_(state["critic"])
        learner.actor_target.copy_(state["actor_target"])
        learner.critic_target.copy_(state["critic_target"])
    learner.actor_opt.load_state_dict(state["actor_opt"])
    learner.critic_opt.load_state_dict(state["critic_opt"])
    learner._rng.bit_generator.state = state["rng"]["numpy"]
    learner._replay_rng, learner._topk_rng = gens["replay"], gens["top_k"]
    learner.replay, learner.top_k = replay, top_k
    learner._gen.set_state(state["rng"]["torch"])
    learner.env_steps = int(state["counters"]["env_steps"])
    learner.grad_steps = int(state["counters"]["grad_steps"])
    learner._update_credit = float(credit)
    learner._sync_numpy_actor()
