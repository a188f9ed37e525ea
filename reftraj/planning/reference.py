"""The reference path of a task: RRT, then random shortcutting.

The paper's Algorithm 1, lines 4-5: "compute a reference trajectory tau using RRT; smooth out
tau by short-cutting".

The learning environment follows this path, and the PID and Ruckig baselines track or
time-parameterize it.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.errors import ConfigError
from reftraj.planning.path import Path
from reftraj.planning.rrt import RRTConfig, plan
from reftraj.planning.shortcut import ShortcutConfig, shortcut

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = ["Reference", "ReferenceConfig", "plan_reference"]


@dataclass(frozen=True)
class ReferenceConfig:
    """Settings of :func:`plan_reference`: one config per stage.

    Attributes:
        rrt: the planner's settings (default :class:`RRTConfig()`).
        shortcut: the shortcutting settings (default :class:`ShortcutConfig()`).
    """

    rrt: RRTConfig = field(default_factory=RRTConfig)
    shortcut: ShortcutConfig = field(default_factory=ShortcutConfig)

    def __post_init__(self) -> None:
        if not isinstance(self.rrt, RRTConfig):
            raise ConfigError(
                f"rrt must be an RRTConfig, got {type(self.rrt).__name__}", input="rrt"
            )
        if not isinstance(self.shortcut, ShortcutConfig):
            raise ConfigError(
                f"shortcut must be a ShortcutConfig, got {type(self.shortcut).__name__}",
                input="shortcut",
            )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ReferenceConfig:
        """Build from a mapping with optional ``rrt`` and ``shortcut`` tables (e.g. TOML)."""
        if not isinstance(data, Mapping):
            raise ConfigError(
                f"reference must be a table/mapping, got {type(data).__name__}", input="reference"
            )
        unknown = sorted(set(data) - {"rrt", "shortcut"})
        if unknown:
            raise ConfigError(
                f"unknown reference keys {unknown}; valid keys are: rrt, shortcut",
                input="reference",
                value=unknown,
            )
        return cls(
            rrt=RRTConfig.from_dict(data.get("rrt", {})),
            shortcut=ShortcutConfig.from_dict(data.get("shortcut", {})),
        )


@dataclass(frozen=True)
class Reference:
    """A task's reference path and how it was made.

    Attributes:
        path: the shortcut path, start and goal exact, collision-free at the resolution.
        raw_path: the planner's path before shortcutting.
        planning_time: wall-clock time of the planner [s].
        shortcut_time: wall-clock time of shortcutting [s].
    """

    path: Path
    raw_path: Path
    planning_time: float
    shortcut_time: float

    @property
    def total_time(self) -> float:
        """planning_time + shortcut_time [s]."""
        return self.planning_time + self.shortcut_time


def plan_reference(
    task: Task, rng: np.random.Generator, config: ReferenceConfig | None = None
) -> Reference:
    """Plan the task's reference path: RRT, then random shortcutting.

    From ``task.start`` to ``task.goal`` with the task's checker; both stages draw from
    ``rng`` (same seed, same path).

    Args:
        task: the task (start, goal and checker).
        rng: the random generator (the only source of randomness).
        config: settings (default :class:`ReferenceConfig()`).

    Returns:
        The reference.

    Raises:
        PlanningError: the planner failed (see :func:`~reftraj.planning.rrt.plan`).
        ConfigError: bad ``config`` type.
    """
    cfg = ReferenceConfig() if config is None else config
    if not isinstance(cfg, ReferenceConfig):
        raise ConfigError(
            f"config must be a ReferenceConfig, got {type(cfg).__name__}", input="config"
        )
    checker = task.checker
    result = plan(checker, task.start, task.goal, rng, cfg.rrt)
    t0 = time.perf_counter()
    # The planner checked its edges exactly as the shortcut would at the same resolution.
    same_resolution = (cfg.rrt.resolution or checker.resolution) == (
        cfg.shortcut.resolution or checker.resolution
    )
    path = shortcut(result.path, checker, rng, cfg.shortcut, input_free=same_resolution)
    return Reference(path, result.path, result.planning_time, time.perf_counter() - t0)
