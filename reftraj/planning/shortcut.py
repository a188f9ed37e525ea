"""Random shortcutting of a joint-space path.

The paper's smoothing step, after Hauser & Ng-Thow-Hing 2010. The paper: "we randomly pick two
vertices, and divide the trajectory that connects the two points with a fixed distance. Then,
for each vertex, we check if it has contact with obstacles or not, and if none of the vertices
collides with obstacles, we short-cut the path, i.e. omit the vertices between the selected two
vertices." :func:`shortcut` does exactly that, with the vertex variant (not Hauser's variant
that picks random points inside segments): a shortcut only removes vertices, never adds one,
which is the paper's aim ("reduce the number of vertices"). Hauser's variant is available as an
optional second stage (``ShortcutConfig.refine``): it shortens the path further at the price of
more vertices and more collision checks (``docs/concepts.md`` has a measurement).

Each iteration draws a pair of vertices uniformly among the pairs not tried yet that have at least
one vertex between them, and certifies the straight segment between them as
``checker.path_free`` does (the whole motion, not samples; ``resolution`` is the piece length of
that check, see :mod:`reftraj.collision`). A pair that failed stays failed (the segment between
two surviving vertices never changes), so it is never checked twice; when every pair has been
tried the path is a local optimum and the loop stops before the iteration budget. (The paper's
"fixed distance" samples are thus replaced by a certificate.)

The output passes ``checker.path_free``: the new segments are certified when made, and the
input segments that survive are certified at the end, as one batch (skipped when the caller
guarantees a free input with ``input_free=True``, as
:func:`~reftraj.planning.reference.plan_reference` does for a planner's output checked the same
way); a surviving input segment that collides is an error. The output is never longer
than the input (triangle inequality; a shortcut is kept only when it does not lengthen the path,
up to 1e-12 rad of rounding when collinear vertices are dropped) and keeps the input's first
and last waypoints exactly. Hauser's stage also checks the two partial segments from the kept
vertices to its random points, because their checked points differ from those of the segments
they are cut from (a certificate of a segment need not be one of its parts at the tolerance).
"""

from __future__ import annotations

import bisect
import itertools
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

# Hauser's variant: shortcuts must gain at least this much [rad] (so the output is never longer
# despite rounding), and a random point closer than _SNAP [rad] to a vertex is that vertex.
_MIN_REFINE_GAIN = 1e-9
_SNAP = 1e-9

# Rejection draws of a random untried pair before enumerating the untried pairs explicitly.
_REJECTION_DRAWS = 16


@dataclass(frozen=True)
class ShortcutConfig:
    """Settings of :func:`shortcut`.

    Attributes:
        iterations: budget of shortcut attempts (collision-checked pairs), > 0. Default 200;
            the loop stops earlier when no untried pair is left.
        resolution: piece length [rad] of the certified segment checks (their cost, not their
            answer), > 0; None (default) uses the checker's ``resolution``.
        min_gain: a pair is tried only when its shortcut shortens the path by at least this much
            [rad], >= 0. Default 0.0: every pair is tried, collinear vertices included (removing
            them shortens nothing but leaves fewer vertices).
        refine: iterations, >= 0, of Hauser's variant run after the vertex shortcuts: two random
            points of the path (uniform in arc length, on different segments) are joined by a
            straight segment when it and the two partial segments to the points are free. It
            shortens the path further but adds vertices. Default 0 (the paper's method alone).
    """

    iterations: int = 200
    resolution: float | None = None
    min_gain: float = 0.0
    refine: int = 0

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
        r = self.refine
        if isinstance(r, bool) or not isinstance(r, (int, np.integer)) or r < 0:
            raise ConfigError(f"refine must be an integer >= 0, got {r!r}", input="refine", value=r)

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
        A path with the input's first and last waypoints, collision-free at the resolution and
        never longer than the input. With ``refine == 0`` (the default) its waypoints are a
        subset of the input's, in order.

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

    if cfg.refine == 0:
        if not input_free:
            origin = [ids[k] if ids[k + 1] == ids[k] + 1 else -1 for k in range(len(ids) - 1)]
            _verify_input_segments([wp[i] for i in ids], origin, segments, checker)
        return path if len(ids) == len(wp) else Path(wp[ids])
    return _refine(path, ids, seg_len, segments, checker, rng, cfg, input_free)


def _refine(
    path: Path,
    ids: list[int],
    seg_len: list[float],
    segments: SegmentChecker,
    checker: CollisionChecker,
    rng: np.random.Generator,
    cfg: ShortcutConfig,
    input_free: bool,
) -> Path:
    """Hauser's variant: ``cfg.refine`` random point-to-point shortcuts."""
    wp = path.waypoints
    verts = [wp[i] for i in ids]
    # origin[k]: input segment index when segment k is an input segment not checked here, else -1
    origin = [ids[k] if ids[k + 1] == ids[k] + 1 else -1 for k in range(len(ids) - 1)]
    min_gain = max(cfg.min_gain, _MIN_REFINE_GAIN)
    for _ in range(cfg.refine):
        if len(seg_len) < 2:
            break
        cum = [0.0, *itertools.accumulate(seg_len)]
        s1, s2 = sorted(float(x) for x in rng.random(2) * cum[-1])
        k1 = min(bisect.bisect_right(cum, s1) - 1, len(seg_len) - 1)
        k2 = min(bisect.bisect_right(cum, s2) - 1, len(seg_len) - 1)
        if k1 == k2:
            continue
        q1, snap1 = _point_on(verts, seg_len, cum, k1, s1, start_side=True)
        q2, snap2 = _point_on(verts, seg_len, cum, k2, s2, start_side=False)
        d = q2 - q1
        direct = math.sqrt(float(d.dot(d)))
        if (s2 - s1) - direct < min_gain:
            continue
        if not segments.free(q1, q2):
            continue
        # q1 and q2 were just checked; the vertices may be unchecked input vertices
        if not snap1 and not segments.free(verts[k1], q1, q1_free=True):
            continue
        if not snap2 and not segments.free(q2, verts[k2 + 1], q0_free=True):
            continue
        new_v: list[FloatArray] = [] if snap1 else [q1]
        new_v += [] if snap2 else [q2]
        new_len = ([] if snap1 else [_dist(verts[k1], q1)]) + [direct]
        new_len += [] if snap2 else [_dist(q2, verts[k2 + 1])]
        verts[k1 + 1 : k2 + 1] = new_v
        seg_len[k1 : k2 + 1] = new_len
        origin[k1 : k2 + 1] = [-1] * len(new_len)
    if not input_free:
        _verify_input_segments(verts, origin, segments, checker)
    return Path(np.stack(verts))


def _dist(a: FloatArray, b: FloatArray) -> float:
    d = b - a
    return math.sqrt(float(d.dot(d)))


def _point_on(
    verts: list[FloatArray],
    seg_len: list[float],
    cum: list[float],
    k: int,
    s: float,
    *,
    start_side: bool,
) -> tuple[FloatArray, bool]:
    """The point at arc length ``s`` on segment ``k``, and whether it was snapped.

    The point is snapped to the end of the segment that the shortcut keeps when closer
    than _SNAP, and that end is then returned exactly.
    """
    a, b = verts[k], verts[k + 1]
    t = (s - cum[k]) / seg_len[k] if seg_len[k] > 0 else 0.0
    end, dist_to_end = (a, t * seg_len[k]) if start_side else (b, (1.0 - t) * seg_len[k])
    if dist_to_end < _SNAP:
        return end, True
    return a + t * (b - a), False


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


def _verify_input_segments(
    verts: list[FloatArray], origin: list[int], segments: SegmentChecker, checker: CollisionChecker
) -> None:
    """Check, as one batch, the input segments left in the output.

    ``origin[k] >= 0`` says that segment k of the output is input segment ``origin[k]``; the
    others were made by shortcuts and are certified already.
    """
    kept = [k for k, o in enumerate(origin) if o >= 0]
    if not kept:
        return
    first = checker.first_colliding_segment(
        np.stack([verts[k] for k in kept]),
        np.stack([verts[k + 1] for k in kept]),
        segments.resolution,
    )
    if first is None:
        return
    bad = origin[kept[first]]
    raise PlanningError(
        f"the input path collides on its segment {bad} (waypoints {bad} -> {bad + 1}) (certified "
        "check), and no shortcut removed that segment; shortcut needs a collision-free path",
        input="path",
        value=bad,
    )
