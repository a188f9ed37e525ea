"""One step of :class:`~reftraj.env.ReachEnv`: the plant steps of one action and their reward.

With ``EnvConfig.action_repeat`` = k an action (a velocity command) is held for k plant steps
of ``dt``; every plant step is measured as an action of the paper's env is (goal distance,
path distance and progress, collision, joint-limit hit, acceleration), its reward terms are
added up, and the step ends early at the first plant step that reaches the goal, so no
collision or arrival passes unseen between two decisions. k = 1 is the paper's env, number for
number.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.env.reward import INFO_KEYS, RewardTerms, reward_terms, step_measures

if TYPE_CHECKING:
    from reftraj.env.reach import ReachEnv
    from reftraj.sim import StepInfo

__all__ = ["ActionOutcome", "run_action"]


class ActionOutcome:
    """What the plant steps of one action gave: the summed reward terms and the flags."""

    __slots__ = (
        "collision",
        "d_goal",
        "d_path",
        "limit_hit",
        "plant_steps",
        "progress",
        "reached",
        "reward",
        "terms",
    )

    def __init__(self) -> None:
        self.terms: RewardTerms | list[float] | None = None
        self.reward = 0.0
        self.reached = self.collision = self.limit_hit = False
        self.d_goal = self.d_path = 0.0
        self.progress = 0
        self.plant_steps = 0

    def info(self) -> dict[str, Any]:
        """The reward terms (``r_*``, summed over the plant steps) and the step's measures."""
        assert self.terms is not None
        return {
            **dict(zip(INFO_KEYS, self.terms, strict=True)),
            "collision": self.collision,
            "limit_hit": self.limit_hit,
            "goal_distance": self.d_goal,
            "path_distance": self.d_path,
            "progress": self.progress,
            "reached": self.reached,
        }


def run_action(env: ReachEnv, first: StepInfo, repeat: int) -> ActionOutcome:
    """Measure the plant step ``first`` already made, and make and measure up to ``repeat - 1``.

    Each plant step holds ``env``'s current command; the episode record (``env._traj``), the
    nearest reference index and the collision flag of the episode are kept up to date. Stops
    after the first plant step that reaches the goal.
    """
    out = ActionOutcome()
    info_sim = first
    for i in range(repeat):
        if i:
            info_sim = env.sim.step(env._cmd)
        _plant_step(env, info_sim, out)
        if out.reached:
            break
    return out


def _plant_step(env: ReachEnv, info_sim: StepInfo, out: ActionOutcome) -> None:
    q = env.sim.q
    # the previous configuration is the last row of the episode record
    d_goal, acc_norm, acc_sq, d_path, nni = step_measures(
        env._prog if env._uses_reference else None,
        env._traj[env._plant_steps],
        q,
        env._goal,
        info_sim.acceleration,
        env._inv_amax,
    )
    reached = d_goal <= env._radius
    if reached and env._arrival is not None:
        reached = float(np.max(np.abs(env.sim.qd) * env._inv_vmax)) <= env._arrival
    if nni < 0:
        nni = env._nni
    progress = nni - env._nni
    env._nni = nni
    collision = info_sim.collision
    env._episode_collision |= collision
    terms = reward_terms(
        env._weights,
        d_goal,
        reached,
        collision,
        info_sim.limit_hit,
        acc_norm,
        acc_sq,
        d_path,
        progress,
        env._w3,
        env._w9,
    )
    env._plant_steps += 1
    env._traj[env._plant_steps] = q
    if out.terms is None:  # the first plant step: its terms as they are (the paper's env)
        out.terms, out.reward, out.d_path = terms, terms.total, d_path
    else:
        out.terms = [a + b for a, b in zip(out.terms, terms, strict=True)]
        out.reward += terms.total
        out.d_path = max(out.d_path, d_path)
    out.reached = reached
    out.collision |= collision
    out.limit_hit |= info_sim.limit_hit
    out.d_goal = d_goal
    out.progress += progress
    out.plant_steps += 1
