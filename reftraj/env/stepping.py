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

from reftraj.env.reward import RewardTerms, reward_terms, step_measures

if TYPE_CHECKING:
    from reftraj.env.reach import ReachEnv
    from reftraj.sim import StepInfo

__all__ = ["run_action"]


def run_action(env: ReachEnv, first: StepInfo, repeat: int) -> tuple[float, bool, dict[str, Any]]:
    """Measure the plant step ``first`` already made, and make and measure up to ``repeat - 1``.

    Each plant step holds ``env``'s current command; the episode record (``env._traj``), the
    nearest reference index and the collision flag of the episode are kept up to date. Stops
    after the first plant step that reaches the goal.

    Returns:
        The reward (the sum over the plant steps), whether the last plant step reached the goal,
        and the info: the reward terms (``r_*``, summed), ``collision`` and ``limit_hit`` (at
        any plant step), ``goal_distance`` [rad] (the last), ``path_distance`` (the largest),
        ``progress`` (summed) and ``reached``.
    """
    terms, d_goal, d_path, progress, reached, collision, limit_hit = _plant_step(env, first)
    if repeat == 1 or reached:  # one plant step (the paper's env): its terms as they are
        return (
            terms.total,
            reached,
            _info(terms, collision, limit_hit, d_goal, d_path, progress, reached),
        )
    sums = list(terms)
    reward = terms.total
    for _ in range(repeat - 1):
        t, d_goal, dp, pr, reached, c, hit = _plant_step(env, env.sim.step(env._cmd))
        sums = [a + b for a, b in zip(sums, t, strict=True)]
        reward += t.total
        d_path = max(d_path, dp)
        progress += pr
        collision |= c
        limit_hit |= hit
        if reached:
            break
    return reward, reached, _info(sums, collision, limit_hit, d_goal, d_path, progress, reached)


def _info(
    terms: RewardTerms | list[float],
    collision: bool,
    limit_hit: bool,
    d_goal: float,
    d_path: float,
    progress: int,
    reached: bool,
) -> dict[str, Any]:
    """The step's info; the reward keys in :data:`~reftraj.env.reward.INFO_KEYS` order."""
    return {
        "r_goal_distance": terms[0],
        "r_goal": terms[1],
        "r_collision": terms[2],
        "r_angle_limit": terms[3],
        "r_acceleration": terms[4],
        "r_step": terms[5],
        "r_path_distance": terms[6],
        "r_progress": terms[7],
        "r_acceleration_squared": terms[8],
        "collision": collision,
        "limit_hit": limit_hit,
        "goal_distance": d_goal,
        "path_distance": d_path,
        "progress": progress,
        "reached": reached,
    }


def _plant_step(
    env: ReachEnv, info_sim: StepInfo
) -> tuple[RewardTerms, float, float, int, bool, bool, bool]:
    """Measure one plant step: (terms, d_goal, d_path, progress, reached, collision, limit_hit)."""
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
        env._prog.to_go(q, nni) if env._along else d_goal,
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
    return terms, d_goal, d_path, progress, reached, collision, info_sim.limit_hit
