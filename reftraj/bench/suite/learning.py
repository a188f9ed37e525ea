"""The cells that train: learning curves and goal generalization.

``learning`` (Figures 3 and 6): one training run's curve, a row per evaluation, and its final
result; ``generalization`` (Table II): train on N goals of a W x H rectangle, count the train
and test successes.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from reftraj.bench.suite.cells import CellOutput
from reftraj.bench.suite.training import run_training, task_and_reference, train_config, train_on
from reftraj.errors import ConfigError

__all__ = ["generalization_cell", "learning_cell", "parse_case"]


def learning_cell(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """Figures 3 and 6: one training run's curve (a row per evaluation) and its final result."""
    from reftraj.bench.methods import evaluate_policy_method

    task, path = task_and_reference(p["task"], p["seed"])
    plant = str(s["plant"])
    res, resumed = train_on(task, path, s, p["seed"], plant, p["variant"])
    rows: list[dict[str, Any]] = []
    hist = res.history
    k = 0
    for i, ev in enumerate(res.evaluations):
        window = []
        while k < len(hist) and hist[k]["step"] <= ev["step"]:
            window.append(hist[k])
            k += 1
        rows.append(
            {
                "row": "curve",
                "evaluation": i,
                "step": ev["step"],
                "episodes": len(window),
                "return_no_reference": _mean([h.get("return_no_reference") for h in window]),
                "return": _mean([h.get("return") for h in window]),
                **{
                    m: ev.get(m)
                    for m in (
                        "eval_success",
                        "eval_verified",
                        "eval_time_to_goal",
                        "eval_time_to_rest",
                    )
                },
                "goals_reached": window[-1]["goals_reached"] if window else None,
            }
        )
    fin = evaluate_policy_method(res.policy(), task, p["variant"], reference=path, plant=plant)
    rows.append(
        {
            "row": "final",
            "step": res.steps,
            **fin.row(),
            "method": p["variant"],
            "wall_time": res.wall_time,
            "resumed_training": resumed,
        }
    )
    return CellOutput(rows)


def _mean(values: list[Any]) -> float | None:
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return sum(xs) / len(xs) if xs else None


def parse_case(value: Any) -> tuple[float, float, int]:
    """A ``grid.cases`` entry ``[width_mm, height_mm, n_train]`` as numbers."""
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in value)
    ):
        raise ConfigError(
            f"a generalization case is [width_mm, height_mm, n_train], got {value!r}",
            input="grid.cases",
            value=value,
        )
    return float(value[0]), float(value[1]), int(value[2])


def generalization_cell(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """Table II: train on N goals of a W x H rectangle, count train / test successes.

    Test goals farther than the goal radius from the nominal goal (outside its success ball,
    where reaching the nominal goal would count as reaching them) are counted apart.
    """
    from reftraj.bench.methods import evaluate_policy_method
    from reftraj.env import make_goal_env
    from reftraj.metrics import metrics
    from reftraj.rollout import rollout
    from reftraj.tasks import GoalRegion, make_task, sample_goals

    width, height, n_train = parse_case(p["case"])
    seed, plant = int(p["seed"]), str(s["plant"])
    cfg = train_config(s, seed, plant)
    env = make_goal_env(
        str(s["task"]), width, height, n_train, goal_seed=seed, reference_seed=seed,
        config=cfg.env,
    )  # fmt: skip
    from dataclasses import replace

    cfg = replace(cfg, env=env.config)
    res, resumed = run_training(env, cfg)
    policy = res.policy()
    base = make_task(str(s["task"]))
    test = sample_goals(
        base, int(s["n_test"]), np.random.default_rng(10_000 + seed), GoalRegion(width, height)
    )
    radius = base.goal_radius

    def judge(tasks: list[Any]) -> list[tuple[bool, bool, bool]]:
        out = []
        for t in tasks:
            m = metrics(rollout(policy, t, max_steps=300), t, clearance_stride=None)
            ok = plant != "velocity" and evaluate_policy_method(policy, t, "rl").success
            outside = float(np.linalg.norm(t.goal - base.goal)) > radius
            out.append((bool(m.reached_clean), bool(ok), outside))
        return out

    tr = judge([base.with_goal(g) for g in env.goals])
    te = judge(test.tasks())
    far = [x for x in te if x[2]]
    row = {
        "width_mm": width,
        "height_mm": height,
        "n_train": n_train,
        "train_goals": len(tr),
        "train_reached": sum(x[0] for x in tr),
        "train_executable": sum(x[1] for x in tr),
        "test_goals": len(te),
        "test_reached": sum(x[0] for x in te),
        "test_executable": sum(x[1] for x in te),
        "test_unreachable_ik": len(test.unreachable),
        "test_outside_ball": len(far),
        "test_outside_reached": sum(x[0] for x in far),
        "test_outside_executable": sum(x[1] for x in far),
        "goal_radius": radius,
        "train_steps": res.steps,
        "wall_time": res.wall_time,
        "resumed_training": resumed,
    }
    return CellOutput([row])
