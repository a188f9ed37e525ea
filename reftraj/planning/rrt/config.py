"""The planner's settings and result: :class:`RRTConfig`, :class:`PlanResult`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from reftraj.errors import ConfigError
from reftraj.planning.path import Path

__all__ = ["ALGORITHMS", "ROOTS", "PlanResult", "RRTConfig", "config_from_dict"]


#: The planner names :class:`RRTConfig` accepts.
ALGORITHMS = ("rrt", "rrt_connect")

#: The ends plain RRT can grow its tree from (:attr:`RRTConfig.root`).
ROOTS = ("goal", "start")

# Random samples are drawn in blocks of this many (fewer Generator calls; the stream, hence the
# result, depends only on the seed).
_SAMPLE_BLOCK = 256


def _check_positive(name: str, value: Any, *, integer: bool = False) -> None:
    ok_type = isinstance(value, (int, np.integer)) if integer else isinstance(value, (int, float))
    if isinstance(value, bool) or not ok_type or not (np.isfinite(value) and value > 0):
        kind = "an integer" if integer else "a finite number"
        raise ConfigError(f"{name} must be {kind} > 0, got {value!r}", input=name, value=value)


def config_from_dict(cls: type, data: Mapping[str, Any], what: str) -> Any:
    """Build the frozen dataclass ``cls`` from a mapping (a TOML table), rejecting unknown keys."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{what} must be a table/mapping, got {type(data).__name__}", input=what)
    names = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"unknown {what} keys {unknown}; valid keys are: {', '.join(sorted(names))}",
            input=what,
            value=unknown,
        )
    return cls(**dict(data))


@dataclass(frozen=True)
class RRTConfig:
    """Settings of :func:`plan`.

    The defaults were chosen by measurement on the seven paper tasks (BookShelf 1-6, OpenComputer;
    see ``benchmarks/ompl_compare.py`` and the planning tests).

    Attributes:
        algorithm: ``"rrt_connect"`` (default) or ``"rrt"``.
        step_size: longest extension per step [rad], Euclidean joint-space norm, > 0. Default
            1.0 (smaller steps give more, shorter edges; longer ones longer paths after
            shortcutting: see docs/architecture.md, "Collision checking").
        goal_bias: probability in [0, 1) of sampling the other end instead of a random
            configuration (plain RRT only; RRT-Connect's greedy connect plays that role).
            Default 0.1.
        resolution: piece length [rad] of the certified edge checks of the returned path (see
            ``CollisionChecker``: it sets their cost, not their answer), > 0; None (default)
            uses the checker's ``resolution``.
        lazy_resolution: sampling resolution [rad] the trees grow with (largest Euclidean step
            between sampled configurations), > 0, the path found being certified (see the module
            notes); None certifies every edge. Default 0.04.
        max_iterations: iteration budget, > 0 (one iteration = one random sample). Default 20000.
        max_time: wall-clock budget [s], > 0, checked once per iteration. Default 5.0.
        try_direct: check the straight start -> goal segment first and return it when free.
            Default True.
        root: the end plain RRT grows its tree from, ``"goal"`` (default) or ``"start"``. Over
            8 seeds, grown from the start, plain RRT failed 3-7 of the 8 on BookShelf 3-6 and
            OpenComputer within 2 s; grown from the goal it solved all. RRT-Connect grows both.
    """

    algorithm: str = "rrt_connect"
    step_size: float = 1.0
    goal_bias: float = 0.1
    resolution: float | None = None
    lazy_resolution: float | None = 0.04
    max_iterations: int = 20000
    max_time: float = 5.0
    try_direct: bool = True
    root: str = "goal"

    def __post_init__(self) -> None:
        if self.algorithm not in ALGORITHMS:
            raise ConfigError(
                f"algorithm must be one of {', '.join(ALGORITHMS)}, got {self.algorithm!r}",
                input="algorithm",
                value=self.algorithm,
            )
        if self.root not in ROOTS:
            raise ConfigError(
                f"root must be one of {', '.join(ROOTS)}, got {self.root!r}",
                input="root",
                value=self.root,
            )
        _check_positive("step_size", self.step_size)
        gb = self.goal_bias
        if isinstance(gb, bool) or not isinstance(gb, (int, float)) or not (0.0 <= gb < 1.0):
            raise ConfigError(
                f"goal_bias must be a probability in [0, 1), got {gb!r}",
                input="goal_bias",
                value=gb,
            )
        for name in ("resolution", "lazy_resolution"):
            if getattr(self, name) is not None:
                _check_positive(name, getattr(self, name))
        _check_positive("max_iterations", self.max_iterations, integer=True)
        _check_positive("max_time", self.max_time)
        if not isinstance(self.try_direct, bool):
            raise ConfigError(
                f"try_direct must be a bool, got {self.try_direct!r}",
                input="try_direct",
                value=self.try_direct,
            )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RRTConfig:
        """Build from a mapping (e.g. a TOML ``[rrt]`` table); unknown keys are an error."""
        return config_from_dict(cls, data, "rrt")


@dataclass(frozen=True)
class PlanResult:
    """What :func:`plan` returns.

    Attributes:
        path: collision-free path from the start to the goal (both exact), shape (N, nq).
        iterations: iterations (samples) used; 0 when the straight segment was free.
        planning_time: wall-clock time of the search [s].
        nodes: tree nodes created (both trees, roots included).
    """

    path: Path
    iterations: int
    planning_time: float
    nodes: int
