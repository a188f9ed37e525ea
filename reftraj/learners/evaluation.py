"""Greedy evaluation of a learner's policy and the choice of the best evaluated policy."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.learners.protocol import Learner
from reftraj.tasks.task import Task

if TYPE_CHECKING:
    from reftraj.env.residual import ResidualSpec

__all__ = ["competes", "evaluate_policy"]


def evaluate_policy(
    learner: Learner,
    tasks: list[Task],
    max_steps: int,
    plant: str | None = None,
    action_repeat: int = 1,
    residual: ResidualSpec | None = None,
) -> dict[str, float]:
    """Greedy rollouts of the learner's policy on each task.

    Greedy rollouts (no exploration) of the learner's policy on each task, final goal
    radius, on ``plant`` (default: the policy's own, i.e. the training env's).

    Two yardsticks. The paper's: success rate (goal radius reached without collision), mean time
    to goal [s] of the successes, mean max acceleration. The executable one: the policy handed
    over to the finisher (:func:`~reftraj.control.finisher.finish`, Ruckig to rest at the goal)
    and the whole motion checked by the independent verifier: ``eval_verified`` (fraction of
    tasks whose motion passed) and ``eval_time_to_rest`` [s] (mean over the verified ones).
    On the velocity plant (the paper's, which does not limit acceleration) only the paper's
    yardstick is computed (``eval_verified`` is NaN). ``action_repeat``: the control periods
    the policy holds each command for (the training env's ``EnvConfig.action_repeat``);
    ``residual``: the follower its actions are added to (the training env's
    :meth:`~reftraj.env.ReachEnv.residual_spec`), None for none.
    """
    from reftraj.control.finisher import finish
    from reftraj.env.residual import as_trained
    from reftraj.errors import PlanningError
    from reftraj.metrics import metrics
    from reftraj.rollout import rollout

    pol = as_trained(learner.policy(), action_repeat, residual)
    plant = plant or str(getattr(pol, "plant", "acceleration"))
    ok, reached, verified = 0, 0, 0
    times: list[float] = []
    accs: list[float] = []
    rest: list[float] = []
    for t in tasks:
        r = rollout(pol, t, max_steps=max_steps, plant=plant)
        m = metrics(r, t, clearance_stride=None, verify=False)
        reached += int(m.reached)
        if m.reached_clean and m.time_to_goal is not None:
            ok += 1
            times.append(m.time_to_goal)
            accs.append(m.max_acceleration)
            if plant == "velocity":
                continue
            try:
                fin = finish(pol, t, plant=plant, max_steps=max_steps)
            except PlanningError:
                continue
            r2 = rollout(
                fin.controller,
                t,
                max_steps=max_steps + 2000,
                plant=plant,
                stop_on_goal=False,
                stop_at_rest=True,
            )
            m2 = metrics(r2, t, clearance_stride=None)
            if m2.success and m2.time_to_rest is not None:
                verified += 1
                rest.append(m2.time_to_rest)
    return {
        "eval_success": ok / len(tasks),
        "eval_reached": reached / len(tasks),
        "eval_time_to_goal": float(np.mean(times)) if times else math.nan,
        "eval_max_acceleration": float(np.mean(accs)) if accs else math.nan,
        "eval_verified": math.nan if plant == "velocity" else verified / len(tasks),
        "eval_time_to_rest": float(np.mean(rest)) if rest else math.nan,
    }


def competes(ev: dict[str, Any]) -> bool:
    """Whether evaluation ``ev`` may become the kept policy's.

    On the velocity plant (``eval_verified`` NaN) only once the curriculum finished (the
    collision penalty fully applied); on an executable plant also before, when it verified a
    motion (rest to rest at the true goal within the limits, collision-free): such a motion is
    executable whatever the curriculum's state.
    """
    verified = ev.get("eval_verified", math.nan)
    return bool(ev.get("curriculum_finished")) or (math.isfinite(verified) and verified > 0)


def _better(ev: dict[str, Any], best: dict[str, Any] | None) -> bool:
    """Whether evaluation ``ev`` beats ``best``.

    On an executable plant: more verified motions (rest to rest within the limits, collision-free),
    then a shorter time to rest, then the paper's success rate and time to goal. On the velocity
    plant (``eval_verified`` NaN): higher success rate, then shorter time to goal, then lower
    maximum acceleration.
    """
    if best is None:
        return True

    def fin(x: float) -> float:
        return x if math.isfinite(x) else math.inf

    def key(e: dict[str, Any]) -> tuple[float, ...]:
        v = e.get("eval_verified", math.nan)
        executable = (-v, fin(e.get("eval_time_to_rest", math.nan))) if math.isfinite(v) else ()
        return (
            *executable,
            -e["eval_success"],
            fin(e["eval_time_to_goal"]),
            fin(e["eval_max_acceleration"]),
        )

    return key(ev) < key(best)
