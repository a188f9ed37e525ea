"""What a training checkpoint holds beside the learner: the task identity and checked fields.

The task identity (:func:`task_identity`) a checkpoint stores and a resume compares, the checks
of a checkpoint's fields and of its configuration, the search for non-finite numbers that stops
a diverged run, and the log files written with each checkpoint.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
from pathlib import Path as FsPath
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from reftraj._diff import added_at_default, describe_differences, differences
from reftraj._io import atomic_write_text, json_dumps
from reftraj.env.reach import ReachEnv
from reftraj.errors import CheckpointError, ConfigError
from reftraj.learners._state import check_state
from reftraj.learners.train_config import RESUME_FREE_KEYS, TrainConfig

__all__ = ["CHECKPOINT_KIND", "task_identity"]

CHECKPOINT_KIND = "train"
#: The files train() writes in its out_dir (their orphan temporaries are removed on a start).
_OUT_FILES = ("checkpoint.pt", "log.jsonl", "log.csv", "eval.jsonl")


def _reach_env(env: Any) -> ReachEnv:
    """The ReachEnv inside ``env`` (itself or a wrapper of one), or a ConfigError."""
    base = getattr(env, "unwrapped", None)
    if not isinstance(base, ReachEnv):
        raise ConfigError(
            f"train needs a ReachEnv or a Gymnasium wrapper of one, got {type(env).__name__}"
            + (f" around {type(base).__name__}" if base is not None and base is not env else ""),
            input="env",
        )
    space = env.observation_space
    if not isinstance(space, gym.spaces.Box) or space.shape != base.observation_space.shape:
        raise ConfigError(
            f"train needs the ReachEnv's flat observations (a Box of shape "
            f"{base.observation_space.shape}), got {space}",
            input="env",
        )
    return base


def task_identity(env: gym.Env[Any, Any]) -> dict[str, Any]:
    """What makes a training env's task.

    The robot (name, joints, limits), the scene (every obstacle's shape and pose, by name), the
    start, the goals, goal radius and collision margin, the plant, and the SHA-256 of each goal's
    reference (as the env holds it now: call this before training changes them). A checkpoint stores
    it; a resume against an env whose identity differs is refused, naming the differing keys.

    Args:
        env: a ReachEnv or a wrapper of one.

    Returns:
        A nested dict of plain values (lists, floats, strings).
    """
    env = _reach_env(env)
    task = env.task
    robot = task.robot
    scene = task.scene.to_dict(base_dir="/")  # mesh paths absolute: independent of the cwd
    obstacles = {str(o.pop("name")): o for o in scene["obstacle"]}
    refs = [
        hashlib.sha256(
            np.ascontiguousarray(env.reference(k).waypoints, dtype=np.float64).tobytes()
        ).hexdigest()
        for k in range(len(env.goals))
    ]
    return {
        "robot": {
            "name": robot.name,
            "joints": list(robot.joint_names),
            "limits": robot.limits.to_dict(),
        },
        "scene": {"name": scene["name"], "obstacles": obstacles},
        "start": np.asarray(task.start, dtype=float).tolist(),
        "goals": [np.asarray(g, dtype=float).tolist() for g in env.goals],
        "goal_radius": float(task.goal_radius),
        "margin": float(task.margin),
        "plant": env.config.plant,
        "references_sha256": refs,
    }


_W = "train"  # the owner named in checkpoint messages


def _rows(state: Any, key: str) -> list[dict[str, Any]]:
    """``state[key]``: a list of dicts (the history, the evaluations)."""
    value = state[key]
    if not isinstance(value, list):
        got = type(value).__name__
    else:
        wrong = [i for i, r in enumerate(value) if not isinstance(r, dict)]
        if not wrong:
            return list(value)
        got = f"a {type(value[wrong[0]]).__name__} at index {wrong[0]}"
    raise CheckpointError(
        f"train checkpoint key {key!r} must be a list of dicts (one per row), got {got}",
        input=key,
    )


def _optional_dict(state: Any, key: str) -> dict[str, Any] | None:
    value = state[key]
    if value is not None and not isinstance(value, dict):
        raise CheckpointError(
            f"train checkpoint key {key!r} must be a dict or None, got {type(value).__name__}",
            input=key,
        )
    return value


def _check_fields(state: Any) -> None:
    """Check that the checkpoint's fields have the types and shapes train() writes.

    The checkpoint's fields have the types and shapes train() writes (the learner's state,
    the config, the task, the rows and the schedule are checked by their own readers).
    """
    template = {
        "config": None,
        "task": None,
        "learner": None,
        "schedule": None,
        "steps": 0,
        "episodes": 0,
        "history": None,
        "evaluations": None,
        "elapsed": 0.0,
        "best_evaluation": None,
        "best_policy": None,
    }
    opaque = tuple(k for k, v in template.items() if v is None)
    check_state(state, template, _W, opaque=opaque)


def _check_same_run(
    path: FsPath, state: Any, config: dict[str, Any], identity: dict[str, Any]
) -> None:
    """Refuse a checkpoint of another configuration or of another task.

    The configuration may differ only in :data:`RESUME_FREE_KEYS`; the error names the differing
    keys with their old -> new values.
    """
    for key, new, ignore, what in (
        ("config", config, RESUME_FREE_KEYS, "configuration"),
        ("task", identity, (), "task"),
    ):
        old = state.get(key)
        if not isinstance(old, dict):
            raise CheckpointError(
                f"train checkpoint key {key!r} must be a dict, got {type(old).__name__}",
                input=key,
            )
        diff = differences(old, new, ignore)
        if key == "config":
            default = TrainConfig().to_dict()
            diff = [d for d in diff if not added_at_default(old, new, d, default)]
        if diff:
            raise CheckpointError(
                f"checkpoint {path} was written by a run with another {what}; it differs in "
                f"{', '.join(diff)} ({describe_differences(old, new, diff)}, checkpoint -> now)",
                input=key,
                value=diff,
            )


def _first_non_finite(obj: Any, prefix: str) -> str | None:
    """The dotted key of the first non-finite float (number, tensor, array) inside ``obj``."""
    if isinstance(obj, torch.Tensor):
        ok = not obj.dtype.is_floating_point or bool(torch.isfinite(obj).all())
        return None if ok else prefix
    if isinstance(obj, np.ndarray):
        ok = obj.dtype.kind not in "fc" or bool(np.isfinite(obj).all())
        return None if ok else prefix
    if isinstance(obj, float):
        return None if math.isfinite(obj) else prefix
    if isinstance(obj, dict):
        items: Any = obj.items()
    elif isinstance(obj, list | tuple):
        items = enumerate(obj)
    else:
        return None
    for k, v in items:
        bad = _first_non_finite(v, f"{prefix}.{k}")
        if bad is not None:
            return bad
    return None


def _write_logs(
    out: FsPath, history: list[dict[str, Any]], evaluations: list[dict[str, Any]]
) -> None:
    atomic_write_text(out / "log.jsonl", "".join(json_dumps(r) + "\n" for r in history))
    atomic_write_text(out / "eval.jsonl", "".join(json_dumps(r) + "\n" for r in evaluations))
    if history:
        keys = sorted({k for r in history for k in r})
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys)
        w.writeheader()
        w.writerows(history)
        atomic_write_text(out / "log.csv", buf.getvalue())
