"""Conservative covers of convex robot shapes (convex hulls, boxes, cylinders) by several balls.

A convex shape ``H`` (the convex hull of points ``P``) is cut by planes into convex pieces, and
each piece is enclosed in a ball. The cover contains ``H`` exactly (never optimistic):

* **Cutting is exact.** The piece of ``conv(P)`` between two parallel planes is the convex hull
  of the points of ``P`` between them and of the points where the segments between every pair
  of points of ``P`` cross the planes (a segment between points of a convex set lies in it, and
  the hull's edges are among the pairs, so every vertex of the piece is among these points).
  Each plane's crossing points are reduced to their convex hull in the plane (a polygon), so
  that the piece's points stay few and a piece can be cut again in another direction.
* **Each ball contains its piece.** A ball is convex, so it contains the convex hull of the
  points it contains; its radius is the largest distance from its centre to the piece's points
  (the centre, near the points' smallest enclosing ball's, only decides how tight it is).
* The pieces' union is ``H``. A cylinder is first replaced by a prism circumscribed about it
  (a regular polygon of :data:`CYLINDER_SIDES` sides outside its circle), which contains it.

**The rule** (greedy, per geometry): start with one ball around ``H``; measure each ball's
*excess*, the largest distance from a point of its sphere to ``H`` (sampled at
:data:`SPHERE_SAMPLES` directions, exact distances by Coal); while the worst excess exceeds
``tolerance`` and fewer than ``max_balls`` balls cover ``H``, cut the worst ball's piece in two
across its longest principal extent (at the middle) and enclose each half. The cover's excess
(the worst ball's) is what the optimizer's constraints give away beyond the shape; it is
reported by :func:`cover_excess`. Covers are cached per shape and settings: in the process,
and on disk (:func:`cache_dir`: ``$REFTRAJ_CACHE_DIR``, else ``$XDG_CACHE_HOME/reftraj``, else
``~/.cache/reftraj``; ``REFTRAJ_CACHE_DIR=off`` turns it off), since the rule is deterministic
and a robot's covers take seconds (5-6 CPU s for the UR5's or the Panda's, ``cover_cache.md``);
a file that cannot be read or does not fit is computed again and replaced, one that cannot be
written is skipped.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import math
import os
from pathlib import Path
from typing import NamedTuple

import coal
import numpy as np
from numpy.typing import NDArray

from reftraj._io import atomic_write_bytes
from reftraj.errors import ConfigError
from reftraj.learners._state import check_float, check_int

__all__ = [
    "COVER_VERSION",
    "CYLINDER_SIDES",
    "DEFAULT_MAX_BALLS",
    "DEFAULT_TOLERANCE",
    "SPHERE_SAMPLES",
    "cache_dir",
    "clip_slab",
    "cover_excess",
    "hull_cover",
    "hull_points",
]

FloatArray = NDArray[np.float64]

#: Default largest excess [m] of a convex shape's cover (the rule stops below it).
DEFAULT_TOLERANCE = 0.006
#: Default most balls per convex shape.
DEFAULT_MAX_BALLS = 16
#: Sides of the prism a cylinder is replaced by (circumscribed: contains the cylinder).
CYLINDER_SIDES = 16
#: Directions at which a ball's sphere is sampled to measure its excess.
SPHERE_SAMPLES = 200

#: A halving is made only if it lowers the cover's mean reach beyond the shape this much [m].
_GAIN = 0.0002

_CACHE: dict[tuple[object, ...], tuple[FloatArray, FloatArray]] = {}
#: Part of the disk cache's key: raise it whenever the rule's result can change.
COVER_VERSION = 1


def cache_dir() -> Path | None:
    """The folder of the covers' disk cache (module notes), None when turned off."""
    env = os.environ.get("REFTRAJ_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "none", "0") else Path(env) / "covers"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "reftraj" / "covers"


def _cache_file(key: tuple[object, ...]) -> Path | None:
    folder = cache_dir()
    if folder is None:
        return None
    digest = hashlib.sha256(repr((COVER_VERSION, key)).encode()).hexdigest()
    return folder / f"{digest}.npz"


def _load(path: Path | None) -> tuple[FloatArray, FloatArray] | None:
    """A cached cover, or None if absent, unreadable or not a cover."""
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            centres = np.asarray(data["centres"], dtype=float)
            radii = np.asarray(data["radii"], dtype=float)
    except (OSError, ValueError, KeyError, EOFError):
        return None
    ok = centres.ndim == 2 and centres.shape[1:] == (3,) and radii.shape == centres.shape[:1]
    if not ok or radii.size == 0 or not (np.all(np.isfinite(centres)) and np.all(radii > 0)):
        return None
    return centres, radii


def _store(path: Path | None, centres: FloatArray, radii: FloatArray) -> None:
    if path is None:
        return
    buf = io.BytesIO()
    np.savez(buf, centres=centres, radii=radii)
    with contextlib.suppress(OSError):  # a read-only or full folder: computed next time
        atomic_write_bytes(path, buf.getvalue())


def hull_points(shape: coal.CollisionGeometry) -> FloatArray:
    """Points (m, 3) whose convex hull contains ``shape``, in its frame [m].

    A box's 8 corners (its hull exactly), a convex mesh's vertices (exactly), a cylinder's
    circumscribed prism (:data:`CYLINDER_SIDES` sides; contains it, at most
    ``r (1 / cos(pi / n) - 1)`` beyond it).
    """
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, dtype=float)
        return np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h
    if isinstance(shape, coal.Cylinder):
        n = CYLINDER_SIDES
        rc = float(shape.radius) / math.cos(math.pi / n)
        a = 2.0 * math.pi * np.arange(n) / n
        ring = np.stack([rc * np.cos(a), rc * np.sin(a)], axis=1)
        half = float(shape.halfLength)
        return np.concatenate(
            [np.c_[ring, np.full(n, -half)], np.c_[ring, np.full(n, half)]], axis=0
        )
    return np.asarray(shape.points(), dtype=float).copy()


def _hull2d(x: FloatArray) -> NDArray[np.intp]:
    """Indices of the vertices of the convex hull of 2-D points ``x`` (m, 2).

    Points strictly inside the polygon of the extreme points in 16 directions are dropped
    (they are no vertices), then Jarvis's march, vectorised: from the leftmost point, the next
    vertex is the point of the smallest counter-clockwise turn from the last edge (the farthest
    one among equal turns).
    """
    keep = np.arange(x.shape[0])
    if x.shape[0] > 64:  # drop the points strictly inside the polygon of 16 extreme points
        a = 2.0 * math.pi * np.arange(16) / 16
        ext = np.unique(np.argmax(x @ np.stack([np.cos(a), np.sin(a)]), axis=0))
        if ext.size >= 3:
            poly = x[ext[np.argsort(np.arctan2(*(x[ext] - x[ext].mean(axis=0)).T[::-1]))]]
            e = np.roll(poly, -1, axis=0) - poly
            rel = x[:, None, :] - poly[None]
            cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]
            keep = np.flatnonzero(~np.all(cross > 1e-12, axis=1))
    return keep[_march(x[keep])]


def _march(x: FloatArray) -> NDArray[np.intp]:
    """Jarvis's march on ``x`` (m, 2): the indices of its convex hull's vertices."""
    m = x.shape[0]
    if m <= 2:
        return np.arange(m, dtype=np.intp)
    start = int(np.lexsort((x[:, 1], x[:, 0]))[0])
    out = [start]
    cur, d = start, np.array([0.0, -1.0])
    for _ in range(m):
        v = x - x[cur]
        dist = np.hypot(v[:, 0], v[:, 1])
        turn = np.mod(np.arctan2(d[0] * v[:, 1] - d[1] * v[:, 0], v @ d), 2.0 * math.pi)
        turn[dist <= 1e-15] = np.inf
        best = float(turn.min())
        if not math.isfinite(best):
            break
        cand = np.flatnonzero(turn <= best + 1e-12)
        nxt = int(cand[np.argmax(dist[cand])])
        if nxt == start or float(np.hypot(*(x[nxt] - x[start]))) <= 1e-15:
            break  # back at the start (or at a copy of it)
        out.append(nxt)
        d, cur = x[nxt] - x[cur], nxt
    return np.asarray(out, dtype=np.intp)


def _plane_points(points: FloatArray, u: FloatArray, level: float) -> FloatArray:
    """The vertices of the section of ``conv(points)`` by the plane ``u . x = level``, (k, 3)."""
    s = points @ u - level
    on = points[np.abs(s) <= 1e-12]
    below, above = np.flatnonzero(s < -1e-12), np.flatnonzero(s > 1e-12)
    if below.size and above.size:
        sb, sa = s[below][:, None], s[above][None, :]
        t = (sb / (sb - sa))[..., None]  # in (0, 1): where the segment below -> above crosses
        cross = points[below][:, None] + t * (points[above][None] - points[below][:, None])
        on = np.concatenate([on, cross.reshape(-1, 3)], axis=0)
    if on.shape[0] <= 3:
        return on
    e1 = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    return on[_hull2d(np.stack([on @ e1, on @ e2], axis=1))]


def clip_slab(points: FloatArray, u: FloatArray, lo: float, hi: float) -> FloatArray:
    """Points whose convex hull is ``conv(points)`` between the planes ``u . x = lo, hi``.

    ``u`` a unit vector (3,), ``lo <= hi`` [m]. The points of ``points`` between the planes and
    the vertices of the two plane sections (module notes: exact, not an approximation).
    """
    s = points @ u
    inside = points[(s >= lo) & (s <= hi)]
    parts = [inside]
    for level in (lo, hi):
        if s.min() < level < s.max():
            parts.append(_plane_points(points, u, level))
    return np.concatenate(parts, axis=0)


def _enclosing_ball(points: FloatArray) -> tuple[FloatArray, float]:
    """A ball (centre, radius [m]) that contains ``points`` (m, 3), near the smallest one.

    The centre comes from Badoiu and Clarkson's iteration (step towards the farthest point);
    the radius is then the largest distance to it, so the ball contains the points whatever
    the centre.
    """
    c = points.mean(axis=0)
    for i in range(1, 150):
        far = points[int(np.argmax(np.sum((points - c) ** 2, axis=1)))]
        c = c + (far - c) / (i + 1)
    r = float(np.sqrt(np.max(np.sum((points - c) ** 2, axis=1))))
    return c, r * (1.0 + 1e-12) + 1e-12


def _directions(n: int) -> FloatArray:
    """``n`` unit vectors spread evenly over the sphere (a Fibonacci lattice), (n, 3)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = math.pi * (3.0 - math.sqrt(5.0)) * k
    rho = np.sqrt(1.0 - z**2)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


class _Support:
    """The shape's support function at many directions: its distances from outside.

    For a point ``x`` outside a convex set ``H``, ``dist(x, H) = max_n (n . x - h(n))`` over
    unit vectors ``n``, ``h(n) = max_{p in H} n . p``; so a ball ``(c, r)`` reaches at most
    ``r + max_n (n . c - h(n))`` beyond ``H``. The maximum is taken over
    :data:`SPHERE_SAMPLES` spread directions and the hull's face normals (exact where the
    farthest point faces a face; a lower bound by a fraction of a millimetre elsewhere).
    """

    def __init__(self, shape: coal.CollisionGeometry, points: FloatArray) -> None:
        dirs = [_DIRS]
        if isinstance(shape, coal.ConvexBase) and int(shape.num_normals_and_offsets) > 0:
            n = np.asarray(shape.normals(), dtype=float).reshape(-1, 3)
            dirs.append(n / np.linalg.norm(n, axis=1, keepdims=True))
        else:
            dirs.append(np.vstack([np.eye(3), -np.eye(3)]))
            if isinstance(shape, coal.Cylinder):  # its circle's outward normals
                a = 2.0 * math.pi * np.arange(64) / 64
                dirs.append(np.stack([np.cos(a), np.sin(a), np.zeros(64)], axis=1))
        self.n = np.concatenate(dirs, axis=0)
        h = np.max(points @ self.n.T, axis=0)
        if isinstance(shape, coal.Cylinder):  # the cylinder's own support, not the prism's
            r, half = float(shape.radius), float(shape.halfLength)
            h = r * np.linalg.norm(self.n[:, :2], axis=1) + half * np.abs(self.n[:, 2])
        self.h = h

    def reach(self, balls: list[Ball]) -> FloatArray:
        """Per direction ``n``, how far the balls reach beyond the shape's support plane [m].

        ``max_b (n . c_b + r_b) - h(n)`` (>= 0): its maximum is the cover's excess.
        """
        c = np.array([b.centre for b in balls]).reshape(-1, 3)
        r = np.array([b.radius for b in balls])
        return np.maximum(np.max(c @ self.n.T + r[:, None], axis=0) - self.h, 0.0)

    def excess(self, centre: FloatArray, radius: float) -> float:
        """How far [m] the ball ``(centre, radius)`` reaches beyond the shape (>= 0)."""
        return max(0.0, radius + float(np.max(self.n @ centre - self.h)))


_DIRS = _directions(SPHERE_SAMPLES)


class Ball(NamedTuple):
    """A covering ball: centre (3,) [m], radius [m], its reach beyond the shape [m]."""

    centre: FloatArray
    radius: float
    excess: float


_STEPS = np.array(
    [[x, y, z] for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if x or y or z], float
)
_STEPS /= np.linalg.norm(_STEPS, axis=1, keepdims=True)


def _ball(points: FloatArray, support: _Support) -> Ball:
    """A ball containing ``points`` (m, 3) that reaches (near) least beyond the shape.

    Minimises ``r(c) + max_n (n . c - h(n))`` (convex; ``r(c)`` is the largest distance from
    ``c`` to the points, so the ball always contains them) over the centre ``c`` by a pattern
    search from the smallest enclosing ball's centre (26 directions, halving the step).
    """
    c, _ = _enclosing_ball(points)

    def reach(x: FloatArray) -> FloatArray:  # (k, 3) centres -> (k,)
        r = np.sqrt(np.max(np.sum((points[None] - x[:, None]) ** 2, axis=2), axis=1))
        return r + np.max(x @ support.n.T - support.h, axis=1)

    f = float(reach(c[None])[0])
    step = 0.25 * float(np.sqrt(np.max(np.sum((points - c) ** 2, axis=1))))
    while step > 1e-4:
        trial = c + step * _STEPS
        ft = reach(trial)
        k = int(np.argmin(ft))
        if ft[k] < f:
            c, f = trial[k], float(ft[k])
        else:
            step *= 0.5
    r = float(np.sqrt(np.max(np.sum((points - c) ** 2, axis=1)))) * (1.0 + 1e-12) + 1e-12
    return Ball(c, r, support.excess(c, r))


def cover_excess(shape: coal.CollisionGeometry, centres: FloatArray, radii: FloatArray) -> float:
    """How far [m] the balls ``(centres (n, 3), radii (n,))`` reach beyond ``shape``, at most.

    The largest distance from a point of a ball to the shape, by its support function at
    :data:`SPHERE_SAMPLES` spread directions and its face normals (see :class:`_Support`).
    """
    sup = _Support(shape, hull_points(shape))
    return max((sup.excess(c, float(r)) for c, r in zip(centres, radii, strict=True)), default=0.0)


def _split(points: FloatArray, support: _Support) -> list[tuple[FloatArray, Ball]]:
    """The best halving of ``conv(points)``: two pieces and their balls.

    Cut at the middle of each of the points' principal extents; the cut whose worse half
    reaches least beyond the shape wins.
    """
    x = points - points.mean(axis=0)
    best: list[tuple[FloatArray, Ball]] = []
    worst = math.inf
    for u in np.linalg.svd(x, full_matrices=False)[2]:
        proj = points @ u
        lo, hi = float(proj.min()), float(proj.max())
        if hi - lo <= 1e-9:
            continue
        mid = 0.5 * (lo + hi)
        halves = [clip_slab(points, u, lo, mid), clip_slab(points, u, mid, hi)]
        pieces = [(h, _ball(h, support)) for h in halves]
        w = max(b.excess for _, b in pieces)
        if w < worst:
            best, worst = pieces, w
    return best


def _size(reach: FloatArray) -> float:
    """The cover's looseness [m]: the 8-norm mean of its reach over the directions.

    Between the mean and the largest reach: it weighs the directions in which the cover is
    loosest, yet every direction counts (so a halving that helps some directions is seen).
    """
    return float(np.mean(reach**8) ** 0.125)


def hull_cover(
    shape: coal.CollisionGeometry,
    tolerance: float = DEFAULT_TOLERANCE,
    max_balls: int = DEFAULT_MAX_BALLS,
) -> tuple[FloatArray, FloatArray]:
    """Balls that contain a convex hull, box or cylinder ``shape`` (module notes: the rule).

    Args:
        shape: a ``coal.ConvexBase``, ``coal.Box`` or ``coal.Cylinder`` (its swept-sphere
            radius is not included: add it to the radii).
        tolerance: stop when every ball reaches at most this far beyond the shape [m], > 0.
        max_balls: most balls, >= 1.

    Returns:
        Centres (n, 3) in the shape's frame [m] and radii (n,) [m]; cached in the process and
        on disk (module notes).

    Raises:
        ConfigError: ``tolerance`` not > 0 or ``max_balls`` not an integer >= 1.
    """
    tolerance = check_float(tolerance, "tolerance")
    if tolerance <= 0.0:
        raise ConfigError(
            f"tolerance must be > 0 [m], got {tolerance!r}", input="tolerance", value=tolerance
        )
    max_balls = check_int(max_balls, "max_balls", 1)
    pts = hull_points(shape)
    key = (type(shape).__name__, pts.tobytes(), float(tolerance), int(max_balls))
    hit = _CACHE.get(key)
    if hit is None:
        hit = _load(_cache_file(key))
        if hit is not None:
            _CACHE[key] = hit
    if hit is not None:
        return hit[0].copy(), hit[1].copy()
    sup = _Support(shape, pts)
    cover = [(pts, _ball(pts, sup))]
    halves: list[list[tuple[FloatArray, Ball]]] = [_split(pts, sup)]
    history = [list(cover)]
    while len(cover) < max_balls:
        reach = sup.reach([b for _, b in cover])
        if reach.max() <= tolerance:
            break
        gains = []
        for i, h in enumerate(halves):
            if not h:
                gains.append(-math.inf)
                continue
            after = sup.reach([b for j, (_, b) in enumerate(cover) if j != i] + [b for _, b in h])
            gains.append(_size(reach) - _size(after))
        w = int(np.argmax(gains))
        if gains[w] == -math.inf:
            break
        cover[w : w + 1] = halves[w]
        halves[w : w + 1] = [_split(piece, sup) for piece, _ in halves[w]]
        history.append(list(cover))
    means = [_size(sup.reach([b for _, b in c])) for c in history]
    pick = next(i for i, m in enumerate(means) if m <= min(means) + _GAIN)
    balls = [b for _, b in history[pick]]
    centres = np.array([b.centre for b in balls], dtype=float).reshape(-1, 3)
    radii = np.array([b.radius for b in balls], dtype=float)
    _CACHE[key] = (centres, radii)
    _store(_cache_file(key), centres, radii)
    return centres.copy(), radii.copy()
