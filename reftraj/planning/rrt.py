"""RRT and RRT-Connect in joint space: the planners of the paper's reference path.

:func:`plan` grows random trees in the joint-position box of the robot, with the Euclidean
joint-space metric, and returns a collision-free :class:`~reftraj.planning.path.Path` from the
start to the goal (both exact). Two algorithms:

* ``"rrt_connect"`` (Kuffner & LaValle 2000, the default): one tree from the start, one from the
  goal; each iteration extends one tree one step towards a random sample, then the other tree
  greedily connects (repeated steps) towards the new node; the trees swap roles every iteration.
* ``"rrt"`` (LaValle 1998): one tree, grown from the goal by default (``root``; the goals of the
  BookShelf tasks sit in narrow pockets that a tree grown from the start rarely enters); the
  sample is the other end with probability ``goal_bias``; the plan is found when an extension
  reaches the other end. The path is returned start -> goal either way.

Before growing trees both algorithms check the straight segment start -> goal; when it is free,
that segment is the path (it is also what shortcutting would make of any path).

Collision checking. A returned path always passes ``checker.path_free(path, resolution)``: its
edges are certified free (the whole straight motion, not samples of it; see
:mod:`reftraj.collision`) by the very routine ``path_free`` uses
(``checker.segment_collides_unchecked``), in path order (start -> goal). Each new node is
checked on its own first (most blocked extensions end in collision), then the edge is certified.
With ``lazy_resolution`` (the default) the trees grow with edges *sampled* at that coarser
resolution (configurations of :func:`~reftraj.collision.interpolate_segment`, one batch to
``any_in_collision``, coarse to fine, stopping at the first collision: a fast filter, not a
certificate); when the trees meet, the edges of the path found are certified and the subtree
below the first edge that fails is pruned, and the search goes on (lazy collision checking, as
in Bohlin & Kavraki's Lazy PRM). Most tree edges never end up in a path: on BookShelf 4-6 this
cut the planning time by about 40 % (the paths found were the same).

Randomness comes only from the ``rng`` argument: the same seed gives the same path, byte for
byte. The time budget only aborts a search; it never changes a search that finishes within it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError, PlanningError
from reftraj.limits import as_vector
from reftraj.planning.path import Path

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker

__all__ = ["ALGORITHMS", "ROOTS", "PlanResult", "RRTConfig", "SegmentChecker", "plan"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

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


@lru_cache(maxsize=1024)
def _check_order(n_points: int, skip_first: bool, skip_last: bool) -> IntArray:
    """Indices of a segment's ``n_points`` points in checking order.

    Known-free ends left out: the far end, the near end, then the interior coarse to fine (dyadic:
    index i comes at the level of the largest power of two dividing it), so a blocked segment is
    found early.
    """
    interior = np.arange(1, n_points - 1, dtype=np.intp)
    lowbit = interior & -interior
    interior = interior[np.argsort(-lowbit, kind="stable")]
    ends = [n_points - 1] if skip_first else [n_points - 1, 0]
    if skip_last:
        ends = [] if skip_first else [0]
    arr = np.concatenate([np.asarray(ends, dtype=np.intp), interior])
    arr.setflags(write=False)
    return arr


class SegmentChecker:
    """Checks straight joint-space segments, certified or sampled.

    Checks straight joint-space segments: certified, exactly as ``checker.path_free`` would
    (the default), or sampled (the lazy search's filter).

    Certified: the unknown end first on its own, then
    ``checker.segment_collides_unchecked(q0, q1, resolution)``, the routine of ``path_free``.
    Sampled: the points of :func:`~reftraj.collision.interpolate_segment` (``q0`` first, in path
    order), sent as one batch to ``checker.any_in_collision`` in bisection order; ends already
    known to be free are left out.

    Args:
        checker: the collision checker.
        resolution: certified: piece length [rad] of the check; sampled: largest step between
            checked configurations [rad]; > 0.
        certified: certify the whole segment (default) or sample it.
    """

    def __init__(
        self, checker: CollisionChecker, resolution: float, *, certified: bool = True
    ) -> None:
        self.checker = checker
        self.resolution = float(resolution)
        self.certified = certified
        self.checked = 0  # sampled configurations or certified segments (for profiling)

    def free(
        self, q0: FloatArray, q1: FloatArray, *, q0_free: bool = False, q1_free: bool = False
    ) -> bool:
        """Whether the segment q0 -> q1 (path order) is collision-free.

        An end not known to be free is checked first on its own (most blocked RRT extensions end
        in collision), then the remaining points as one batch.

        Args:
            q0: first end [rad], shape (nq,), float64, finite.
            q1: second end [rad], shape (nq,), float64, finite.
            q0_free: ``q0`` is known to be free (not checked again).
            q1_free: ``q1`` is known to be free (not checked again).
        """
        checker = self.checker
        if not q1_free:
            self.checked += 1
            if checker.collides_unchecked(q1):
                return False
        elif not q0_free:
            self.checked += 1
            if checker.collides_unchecked(q0):
                return False
        if self.certified:
            self.checked += 1
            return not checker.segment_collides_unchecked(q0, q1, self.resolution)
        pts = self.points(q0, q1)
        order = _check_order(len(pts), q0_free or q1_free, True)
        if order.size == 0:
            return True
        self.checked += order.size
        return not checker.any_in_collision(pts[order])

    def points(self, q0: FloatArray, q1: FloatArray) -> FloatArray:
        """The configurations :func:`~reftraj.collision.interpolate_segment` checks, bit for bit.

        The configurations :func:`~reftraj.collision.interpolate_segment` checks, bit for bit
        (its ``linspace`` is cached per point count), shape (M, nq).
        """
        d = q1 - q0
        length = math.sqrt(float(d.dot(d)))
        m = max(1, math.ceil(length / self.resolution))
        return q0 + _fractions(m) * d


@lru_cache(maxsize=1024)
def _fractions(m: int) -> FloatArray:
    s = np.linspace(0.0, 1.0, m + 1)[:, None]
    s.setflags(write=False)
    return s


class _Tree:
    """Nodes (shape (capacity, nq), grown by doubling) and parent indices of one search tree.

    ``verified[k]``: the edge from node k to its parent was checked at the fine resolution.
    Pruned nodes stay in the arrays with coordinates set to infinity, so that :meth:`nearest`
    never picks them again.
    """

    def __init__(self, root: FloatArray, capacity: int = 1024) -> None:
        self.q = np.empty((capacity, root.shape[0]))
        self.parent = np.empty(capacity, dtype=np.intp)
        self.verified = np.empty(capacity, dtype=bool)
        self.q[0] = root
        self.parent[0] = -1
        self.verified[0] = True
        self.n = 1

    def add(self, q: FloatArray, parent: int, verified: bool) -> int:
        if self.n == self.q.shape[0]:
            self.q = np.concatenate([self.q, np.empty_like(self.q)])
            self.parent = np.concatenate([self.parent, np.empty_like(self.parent)])
            self.verified = np.concatenate([self.verified, np.empty_like(self.verified)])
        k = self.n
        self.q[k] = q
        self.parent[k] = parent
        self.verified[k] = verified
        self.n += 1
        return k

    def nearest(self, q: FloatArray) -> int:
        d = self.q[: self.n] - q
        return int(np.argmin(np.einsum("ij,ij->i", d, d)))

    def branch(self, k: int) -> list[int]:
        """Node indices from node ``k`` back to the root."""
        idx = []
        while k >= 0:
            idx.append(k)
            k = int(self.parent[k])
        return idx

    def prune(self, k: int) -> None:
        """Remove node ``k`` and its descendants (children always come after their parent)."""
        dead = np.zeros(self.n, dtype=bool)
        dead[k] = True
        parent = self.parent[k + 1 : self.n]
        while True:  # one pass per tree level below k
            before = int(np.count_nonzero(dead))
            dead[k + 1 :] |= dead[parent]
            if int(np.count_nonzero(dead)) == before:
                break
        self.q[: self.n][dead] = np.inf


class _Search:
    """State shared by the two algorithms: trees, sampler, edge checks, lazy verification."""

    def __init__(
        self,
        checker: CollisionChecker,
        start: FloatArray,
        goal: FloatArray,
        rng: np.random.Generator,
        cfg: RRTConfig,
        resolution: float,
    ) -> None:
        self.cfg = cfg
        self.start = start
        self.goal = goal
        self.rng = rng
        self.lower = checker.robot.limits.lower
        self.span = checker.robot.limits.upper - self.lower
        self.fine = SegmentChecker(checker, resolution)
        coarse = cfg.lazy_resolution
        self.lazy = coarse is not None
        self.search = (
            SegmentChecker(checker, coarse, certified=False) if coarse and self.lazy else self.fine
        )
        self.start_tree = _Tree(start)
        self.goal_tree = _Tree(goal)
        line = float(np.linalg.norm(goal - start))
        # closest approach [rad] of the start tree to the goal, the goal tree to the start, and
        # of the two trees (at a failed connect), for the budget-exhausted message
        self.best_to_goal = line
        self.best_to_start = line
        self.best_gap = line
        self.pruned = 0
        self._samples = np.empty((0, start.shape[0]))
        self._coins = np.empty(0)
        self._next = 0

    def sample(self) -> tuple[FloatArray, float]:
        """A uniform configuration in the position limits and a uniform number in [0, 1)."""
        if self._next == self._samples.shape[0]:
            nq = self.lower.shape[0]
            self._samples = self.lower + self.span * self.rng.random((_SAMPLE_BLOCK, nq))
            self._coins = self.rng.random(_SAMPLE_BLOCK)
            self._next = 0
        k = self._next
        self._next += 1
        return self._samples[k], float(self._coins[k])

    def steer(self, q_from: FloatArray, target: FloatArray) -> tuple[FloatArray, bool]:
        """The point ``step_size`` from ``q_from`` towards ``target``.

        The point ``step_size`` from ``q_from`` towards ``target`` (or ``target`` itself when
        closer), and whether it is the target.
        """
        d = target - q_from
        dist = math.sqrt(float(d.dot(d)))
        if dist <= self.cfg.step_size:
            return target.copy(), True
        return q_from + (self.cfg.step_size / dist) * d, False

    def _edge_free(
        self, tree: _Tree, q_parent: FloatArray, q_child: FloatArray, fine: bool
    ) -> bool:
        """Check a new edge in path order.

        Start-tree edges run parent -> child, goal-tree edges child -> parent. The parent is a node
        (free).
        """
        seg = self.fine if fine else self.search
        if tree is self.start_tree:
            return seg.free(q_parent, q_child, q0_free=True)
        return seg.free(q_child, q_parent, q1_free=True)

    def extend(
        self, tree: _Tree, target: FloatArray, near: int, fine_if_reached: bool = False
    ) -> tuple[int, bool]:
        """One step of ``tree`` from node ``near`` towards ``target``.

        Args:
            tree: the tree to extend (start or goal tree).
            target: the configuration to steer towards [rad], shape (nq,).
            near: index in ``tree`` of the node to extend from.
            fine_if_reached: check the edge at the fine resolution when it reaches ``target``
                (plain RRT's goal edge: a lazy goal edge that fails verification would be
                proposed again and again, the goal being a fixed target).

        Returns:
            (index of the new node or -1 when blocked, whether the new node is the target).
        """
        q_near = tree.q[near]
        q_new, reached = self.steer(q_near, target)
        fine = not self.lazy or (reached and fine_if_reached)
        if not self._edge_free(tree, q_near, q_new, fine):
            return -1, False
        k = tree.add(q_new, near, verified=fine)
        if tree is self.start_tree:
            g = q_new - self.goal
            self.best_to_goal = min(self.best_to_goal, math.sqrt(float(g.dot(g))))
        else:
            g = q_new - self.start
            self.best_to_start = min(self.best_to_start, math.sqrt(float(g.dot(g))))
        return k, reached

    def connect(self, tree: _Tree, target: FloatArray) -> int:
        """Greedy steps of ``tree`` towards ``target``; the node equal to ``target`` or -1."""
        near = tree.nearest(target)
        while True:
            k, reached = self.extend(tree, target, near)
            if k < 0:
                gap = float(np.linalg.norm(tree.q[near] - target))
                self.best_gap = min(self.best_gap, gap)
                return -1
            if reached:
                self.best_gap = 0.0
                return k
            near = k

    def verify(self, k_start: int, k_goal: int) -> bool:
        """Lazy mode: certify the unverified edges of the found path.

        Lazy mode: certify the unverified edges of the found path (each
        verified edge is remembered); on the first that collides, prune the subtree below it and
        return False.
        """
        for tree, k_end in ((self.start_tree, k_start), (self.goal_tree, k_goal)):
            for k in tree.branch(k_end)[:-1]:
                if tree.verified[k]:
                    continue
                q_child, q_parent = tree.q[k], tree.q[tree.parent[k]]
                if tree is self.start_tree:
                    ok = self.fine.free(q_parent, q_child, q0_free=True, q1_free=True)
                else:
                    ok = self.fine.free(q_child, q_parent, q0_free=True, q1_free=True)
                if not ok:
                    tree.prune(k)
                    self.pruned += 1
                    return False
                tree.verified[k] = True
        return True

    def path(self, k_start: int, k_goal: int) -> Path:
        """Path root(start tree) -> node k_start == node k_goal -> root(goal tree)."""
        head = self.start_tree.q[self.start_tree.branch(k_start)[::-1]]
        tail = self.goal_tree.q[self.goal_tree.branch(k_goal)]
        return Path(np.concatenate([head, tail[1:]]))

    @property
    def nodes(self) -> int:
        return self.start_tree.n + self.goal_tree.n


def _validate_endpoint(checker: CollisionChecker, q: ArrayLike, name: str) -> FloatArray:
    robot = checker.robot
    qa = as_vector(q, robot.nq, name)  # ConfigError naming the input on a bad shape or NaN
    bad = robot.limits.violations(qa)
    if bad:
        raise PlanningError(
            f"{name} is outside the joint limits: {'; '.join(bad)}",
            input=name,
            value=qa.tolist(),
        )
    if checker.in_collision(qa):
        pairs = checker.colliding_pairs(qa)
        listing = ", ".join(f"{a} <-> {b}" for a, b in pairs[:5]) or "within the margin"
        raise PlanningError(f"{name} is in collision ({listing})", input=name, value=qa.tolist())
    return qa


def plan(
    checker: CollisionChecker,
    start: ArrayLike,
    goal: ArrayLike,
    rng: np.random.Generator,
    config: RRTConfig | None = None,
) -> PlanResult:
    """Plan a collision-free joint-space path from ``start`` to ``goal``.

    Args:
        checker: collision checker of the robot in its scene; sampling uses the robot's
            position limits.
        start: start joint positions [rad], shape (nq,).
        goal: goal joint positions [rad], shape (nq,).
        rng: the random generator (the only source of randomness).
        config: planner settings (default :class:`RRTConfig()`).

    Returns:
        The path (start and goal exact, collision-free at the resolution) and search statistics.

    Raises:
        PlanningError: start or goal outside the joint limits or in collision (the message names
            which and why; ``input`` is ``"start"`` or ``"goal"``), or the budget (iterations or
            time) ran out (the message gives the best distance [rad] a tree reached to the other
            end; ``value`` holds it).
        ConfigError: start or goal of the wrong shape or not finite; ``config`` or ``rng`` of
            the wrong type.
    """
    cfg = RRTConfig() if config is None else config
    if not isinstance(cfg, RRTConfig):
        raise ConfigError(f"config must be an RRTConfig, got {type(cfg).__name__}", input="config")
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__}", input="rng"
        )
    t0 = time.perf_counter()
    q_start = _validate_endpoint(checker, start, "start")
    q_goal = _validate_endpoint(checker, goal, "goal")
    resolution = checker.resolution if cfg.resolution is None else float(cfg.resolution)
    search = _Search(checker, q_start, q_goal, rng, cfg, resolution)

    if cfg.try_direct and search.fine.free(q_start, q_goal, q0_free=True, q1_free=True):
        path = Path(np.stack([q_start, q_goal]))
        return PlanResult(path, 0, time.perf_counter() - t0, 2)

    run = _run_connect if cfg.algorithm == "rrt_connect" else _run_rrt
    found, iterations = run(search, t0)
    elapsed = time.perf_counter() - t0
    if found is None:
        raise _budget_error(search, cfg, iterations, elapsed)
    return PlanResult(search.path(*found), iterations, elapsed, search.nodes)


def _budget_error(s: _Search, cfg: RRTConfig, iterations: int, elapsed: float) -> PlanningError:
    what = (
        f"iteration budget max_iterations={cfg.max_iterations}"
        if iterations >= cfg.max_iterations
        else f"time budget max_time={cfg.max_time} s"
    )
    line = float(np.linalg.norm(s.goal - s.start))
    if cfg.algorithm == "rrt" and cfg.root == "goal":
        best = s.best_to_start
        reach = f"best distance reached: {best:.4f} rad from the goal tree to the start"
    else:
        best = s.best_to_goal
        reach = f"best distance to the goal reached: {best:.4f} rad (start tree)"
    if cfg.algorithm == "rrt_connect":
        reach += f"; closest approach of the two trees {s.best_gap:.4f} rad"
    return PlanningError(
        f"{cfg.algorithm} found no path: {what} exhausted after {iterations} iterations "
        f"({elapsed:.3f} s, {s.nodes} nodes, {s.pruned} subtrees pruned by lazy checking); "
        f"{reach}; the straight line start -> goal is {line:.4f} rad long",
        input="config",
        value=best,
    )


def _out_of_time(t0: float, cfg: RRTConfig) -> bool:
    return time.perf_counter() - t0 > cfg.max_time


def _run_connect(s: _Search, t0: float) -> tuple[tuple[int, int] | None, int]:
    tree_a, tree_b = s.start_tree, s.goal_tree
    for it in range(1, s.cfg.max_iterations + 1):
        q_rand, _ = s.sample()
        k_new, _ = s.extend(tree_a, q_rand, tree_a.nearest(q_rand))
        if k_new >= 0:
            k_other = s.connect(tree_b, tree_a.q[k_new])
            if k_other >= 0:
                pair = (k_new, k_other) if tree_a is s.start_tree else (k_other, k_new)
                if s.verify(*pair):
                    return pair, it
        tree_a, tree_b = tree_b, tree_a
        if _out_of_time(t0, s.cfg):
            return None, it
    return None, s.cfg.max_iterations


def _run_rrt(s: _Search, t0: float) -> tuple[tuple[int, int] | None, int]:
    from_goal = s.cfg.root == "goal"
    tree = s.goal_tree if from_goal else s.start_tree
    other_end = s.start if from_goal else s.goal
    for it in range(1, s.cfg.max_iterations + 1):
        q_rand, coin = s.sample()
        biased = coin < s.cfg.goal_bias
        target = other_end if biased else q_rand
        k_new, reached = s.extend(tree, target, tree.nearest(target), fine_if_reached=biased)
        if k_new >= 0 and reached and biased:
            pair = (0, k_new) if from_goal else (k_new, 0)
            if s.verify(*pair):
                return pair, it
        if _out_of_time(t0, s.cfg):
            return None, it
    return None, s.cfg.max_iterations
