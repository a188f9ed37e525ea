"""The search driver: :func:`plan` (RRT and RRT-Connect on a :class:`SegmentChecker`)."""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError, PlanningError
from reftraj.limits import as_vector
from reftraj.planning.path import Path
from reftraj.planning.rrt.config import _SAMPLE_BLOCK, PlanResult, RRTConfig
from reftraj.planning.rrt.segments import SegmentChecker, _Tree

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker

__all__ = ["plan"]


FloatArray = NDArray[np.float64]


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
        """The point ``step_size`` from ``q_from`` towards ``target``, and whether it is the target.

        ``target`` itself when it is closer than ``step_size``.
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

        Each verified edge is remembered. On the first edge that collides, the subtree below it is
        pruned and the result is False.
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
