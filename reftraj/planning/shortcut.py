"""Random shortcutting of a joint-space path (the paper's smoothing step, after Hauser &
Ng-Thow-Hing 2010).

The paper: "we randomly pick two vertices, and divide the trajectory that connects the two points
with a fixed distance. Then, for each vertex, we check if it has contact with obstacles or not,
and if none of the vertices collides with obstacles, we short-cut the path, i.e. omit the
vertices between the selected two vertices." :func:`shortcut` does exactly that, with the
vertex variant (not Hauser's variant that picks random points inside segments): a shortcut only
removes vertices, never adds one, which is the paper's aim ("reduce the number of vertices").

Each iteration draws a pair of vertices uniformly among the pairs not tried yet that have at least
one vertex between them, and checks the straight segment between them at the fixed resolution
(the points of :func:`~reftraj.collision.interpolate_segment`, as ``checker.path_free`` checks
them, sent as one batch to the checker). A pair that failed stays failed (the segment between two
surviving vertices never changes), so it is never checked twice; when every pair has been tried
the path is a local optimum and the loop stops before the iteration budget.

The output is collision-free at the resolution: the new segments are checked when made, and the
input segments that survive are checked at the end, as one batch (skipped when the caller
guarantees a free input with ``input_free=True``, as
:func:`~reftraj.planning.reference.plan_reference` does for a planner's output checked at the same
resolution); a surviving input segment that collides is an error. The output is never longer
than the input (triangle inequality; a shortcut is kept only when it does not lengthen the path,
up to 1e-12 rad of rounding) and keeps the input's first and last waypoints exactly.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from reftraj.errors import ConfigError, PlanningError
from reftraj.planning.path import Path
from reftraj.planning.rrt import SegmentChecker, config_from_dict

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker

__all__ = ["ShortcutConfig", "shortcut"]

FloatArray = NDArray[np.float64]

# Collinear vertices give a gain of 0 up to rounding: accept shortcuts that lengthen the path
# by at most this much [rad] (so they can be removed).
_ROUNDING = 1e-12

# Rejection draws of a random untried pair before enumerating the untried pairs explicitly.
_REJECTION_DRAWS = 16


@dataclass(frozen=True)
class ShortcutConfig:
    """Settings of :func:`shortcut`.

    Attributes:
        iterations: budget of shortcut attempts (collision-checked pairs), > 0. Default 200;
            the loop stops earlier when no untried pair is left.
        resolution: collision-checking resolution [rad] (largest Euclidean step between checked
            configurations), > 0; None (default) uses the checker's ``resolution``.
        min_gain: a pair is tried only when its shortcut shortens the path by at least this much
            [rad], >= 0. Default 0.0: every pair is tried, collinear vertices included (removing
            them shortens nothing but leaves fewer vertices).
    """

    iterations: int = 200
    resolution: float | None = None
    min_gain: float = 0.0

    def __post_init__(self) -> None:
        it = self.iterations
        if isinstance(it, bool) or not isinstance(it, (int, np.integer)) or it <= 0:
            raise ConfigError(
                f"iterations must be an integer > 0, got {it!r}", input="iterations", value=it
            )
        res = self.resolution
        if res is not None and (
            isinstance(res, bool) or not isinstance(res, (int, float)) or not (0 < res < math.inf)
        ):
            raise ConfigError(
                f"resolution must be a finite number > 0 [rad] or None, got {res!r}",
                input="resolution",
                value=res,
            )
        g = self.min_gain
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not (0 <= g < math.inf):
            raise ConfigError(
                f"min_gain must be a finite number >= 0 [rad], got {g!r}", input="min_gain", value=g
            )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ShortcutConfig:
        """Build from a mapping (e.g. a TOML ``[shortcut]`` table); unknown keys are an error."""
        return config_from_dict(cls, data, "shortcut")


class _Pairs:
    """Which vertex pairs (by input index) were tried; counts the untried valid pairs."""

    def __init__(self) -> None:
        self.partners: dict[int, set[int]] = {}
        self.alive_tried = 0  # tried pairs whose two vertices are both still in the path

    def tried(self, a: int, b: int) -> bool:
        s = self.partners.get(a)
        return s is not None and b in s

    def mark(self, a: int, b: int) -> None:
        self.partners.setdefault(a, set()).add(b)
        self.partners.setdefault(b, set()).add(a)
        self.alive_tried += 1

    def remove_vertex(self, v: int) -> None:
        for w in self.partners.pop(v, ()):
            self.partners[w].discard(v)
            self.alive_tried -= 1


def shortcut(
    path: Path,
    checker: CollisionChecker,
    rng: np.random.Generator,
    config: ShortcutConfig | None = None,
    *,
    input_free: bool = False,
) -> Path:
    """Shorten ``path`` by random vertex-to-vertex shortcuts.

    Args:
        path: the path to shorten (e.g. an RRT path), shape (N, nq), N >= 2.
        checker: collision checker of the robot in its scene.
        rng: the random generator (the only source of randomness).
        config: settings (default :class:`ShortcutConfig()`).
        input_free: the caller guarantees that ``path`` is collision-free at the resolution
            (e.g. a planner's output checked at the same resolution): the input segments left
            in the output are then not checked again.

    Returns:
        A path whose waypoints are a subset of the input's, in order, first and last included;
        collision-free at the resolution and never longer than the input.

    Raises:
        ConfigError: ``path`` not a Path or with the wrong number of joints; bad ``config`` or
            ``rng`` type.
        PlanningError: a segment of the input that no shortcut removed is in collision.
    """
    cfg = ShortcutConfig() if config is None else config
    if not isinstance(cfg, ShortcutConfig):
        raise ConfigError(
            f"config must be a ShortcutConfig, got {type(cfg).__name__}", input="config"
        )
    if not isinstance(path, Path):
        raise ConfigError(f"path must be a Path, got {type(path).__name__}", input="path")
    if path.nq != checker.robot.nq:
        raise ConfigError(
            f"path has {path.nq} joints, the checker's robot has {checker.robot.nq}",
            input="path",
            value=path.nq,
        )
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__}", input="rng"
        )
    resolution = checker.resolution if cfg.resolution is None else float(cfg.resolution)
    segments = SegmentChecker(checker, resolution)
    wp = path.waypoints
    ids = list(range(len(wp)))  # surviving input vertices, in order
    pairs = _Pairs()
    seg_len = list(path.segment_lengths())  # seg_len[k]: segment ids[k] -> ids[k + 1]

    done = 0
    while done < cfg.iterations:
        n = len(ids)
        n_valid = (n - 1) * (n - 2) // 2  # pairs with at least one vertex between them
        if n_valid - pairs.alive_tried <= 0:
            break
        i, j = _draw_pair(ids, pairs, rng)
        a, b = ids[i], ids[j]
        pairs.mark(a, b)
        d = wp[b] - wp[a]
        direct = math.sqrt(float(d.dot(d)))
        gain = math.fsum(seg_len[i:j]) - direct
        if gain < max(cfg.min_gain, 0.0) - _ROUNDING:
            continue  # not worth (or not able) to shorten: no check, no iteration spent
        done += 1
        if not segments.free(wp[a], wp[b]):
            continue
        for v in ids[i + 1 : j]:
            pairs.remove_vertex(v)
        ids[i + 1 : j] = []
        seg_len[i:j] = [direct]

    if not input_free:
        _verify_kept_input_segments(path, ids, segments, checker)
    return path if len(ids) == len(wp) else Path(wp[ids])


def _draw_pair(ids: list[int], pairs: _Pairs, rng: np.random.Generator) -> tuple[int, int]:
    """Positions (i, j), j >= i + 2, of a pair drawn uniformly among the untried ones."""
    n = len(ids)
    for _ in range(_REJECTION_DRAWS):
        i, j = sorted(int(x) for x in rng.choice(n, size=2, replace=False))
        if j - i >= 2 and not pairs.tried(ids[i], ids[j]):
            return i, j
    untried = [
        (i, j) for i in range(n - 2) for j in range(i + 2, n) if not pairs.tried(ids[i], ids[j])
    ]
    return untried[int(rng.integers(len(untried)))]


def _verify_kept_input_segments(
    path: Path, ids: list[int], segments: SegmentChecker, checker: CollisionChecker
) -> None:
    """Check, as one batch, the input segments (consecutive input indices) left in the output."""
    wp = path.waypoints
    kept = [k for k in range(len(ids) - 1) if ids[k + 1] == ids[k] + 1]
    if not kept:
        return
    pts = [segments.points(wp[ids[k]], wp[ids[k + 1]]) for k in kept]
    hits = checker.in_collision_batch(np.concatenate(pts))
    if not hits.any():
        return
    owner = np.concatenate([np.full(len(p), ids[k]) for p, k in zip(pts, kept, strict=True)])
    bad = int(owner[int(np.argmax(hits))])
    raise PlanningError(
        f"the input path collides on its segment {bad} (waypoints {bad} -> {bad + 1}) at "
        f"resolution {segments.resolution} rad, and no shortcut removed that segment; shortcut "
        "needs a collision-free path",
        input="path",
        value=bad,
    )
