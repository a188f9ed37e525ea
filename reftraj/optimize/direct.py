"""Motions that attain the obstacle-free lower bound on the time to rest.

On the acceleration plant no motion reaches rest at the goal sooner than
:func:`~reftraj.tasks.task.rest_time_bound` (each joint alone, at its velocity and acceleration
limits, in the plant's discrete model: the velocity ``qd_k`` held during step k,
``|qd_k - qd_(k-1)| <= a dt``). A motion that attains that bound and passes
:func:`~reftraj.verify.verify` is therefore the optimum of the task, whatever the obstacles:
the optimizer (:func:`~reftraj.optimize.optimal_motion`) tries these motions first and, when
one of them verifies, runs no NLP at all.

Many motions attain the bound: only the joint that needs the longest time is fixed, the others
may move in any way that covers their distance within their limits in that time. Four of them
are built here, each in closed form (milliseconds):

* ``"line"``: the straight line in joint space, one profile scaled per joint (the shared
  1-D limits ``min_i v_i / |d_i|`` and ``min_i a_i / |d_i|``; it attains the bound only when
  the same joint limits the velocity and the acceleration phases, else it is slower);
* ``"sync"``: every joint on its own fastest profile of the bound's length, scaled down to its
  distance (all joints start and stop together; not a straight line);
* ``"early"``: every joint on its own fastest profile from the first step, then still;
* ``"late"``: every joint still, then on its own fastest profile, arriving at the bound.

Beyond these, :func:`sampled_bound_motions` draws more (seeded): the slowest joint on its
fastest profile, every other joint straight or through a random waypoint (it may overshoot its
goal or first move away from it, as the NLP's motions at the bound do on the Panda tasks), each
leg its own fastest profile stretched to a random length at a random step. All attain the bound.

Measured on the 13 built-in tasks (``docs/optimum.md``): one of the four verifies on BookShelf 1
and 2, OpenComputer and ur5-bookshelf-2, which the NLP solved in 1-50 s before, and on
OpenComputer it is faster than the NLP's optimum was (0.3745 s against 0.378 s); a sampled one
on BookShelf 3, the three Panda tasks and ur5-bookshelf-1 and -3 (within 0.01-1.3 CPU s; on the
two UR5 tasks the NLP's motions were 27 % and 15 % slower: 1.1235 s against 0.882 s, 0.889 s
against 0.770 s). BookShelf 4-6 have none within the budget.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from reftraj.tasks.task import rest_time_bound
from reftraj.timing.trajectory import Trajectory

if TYPE_CHECKING:
    from reftraj.tasks.task import Task

__all__ = [
    "BOUND_MOTIONS",
    "BOUND_PLANTS",
    "bound_motions",
    "rest_bound",
    "sampled_bound_motions",
]

FloatArray = NDArray[np.float64]

#: Plants on which :func:`rest_bound` is a lower bound of every motion the verifier accepts.
BOUND_PLANTS = ("acceleration",)
#: The motions :func:`bound_motions` builds, in the order they are tried.
BOUND_MOTIONS = ("line", "sync", "early", "late")
#: Fraction of the limits the motions use (as Ruckig's ``_SHRINK``: the plant's acceleration
#: window is met with a rounding margin).
_KEEP = 1.0 - 1e-9


def rest_bound(task: Task, plant: str, dt: float) -> float | None:
    """The obstacle-free lower bound [s] on the time to rest of ``task`` on ``plant``.

    :func:`~reftraj.tasks.task.rest_time_bound` with the robot's limits on the plants of
    :data:`BOUND_PLANTS`; None on the others (the velocity plant allows any acceleration, the
    jerk plant's bound would need its jerk limits: no bound is claimed there).
    """
    if plant not in BOUND_PLANTS:
        return None
    lim = task.robot.limits
    return rest_time_bound(task.start, task.goal, lim.velocity, lim.acceleration, dt)


def _fastest(v: np.ndarray, a: np.ndarray, dt: float, k: int) -> np.ndarray:
    """Velocities [rad/s] of the fastest rest-to-rest profile of ``k`` steps, shape (k, n).

    ``qd_j = min(v, j a dt, (k - j) a dt)`` for j = 1..k (the last is 0: at rest at sample k).
    """
    j = np.arange(1, k + 1, dtype=float)[:, None]
    return np.minimum(np.minimum(v, j * a * dt), (k - j) * a * dt)


def _steps(distance: float, v: float, a: float, dt: float, k_max: int) -> int:
    """The fewest steps k <= ``k_max`` whose fastest profile covers ``distance`` [rad].

    By bisection: the distance a profile of k steps covers grows with k.
    """
    va, aa = np.array([v]), np.array([a])
    lo, hi = 1, k_max
    while lo < hi:
        mid = (lo + hi) // 2
        if _fastest(va, aa, dt, mid).sum() * dt >= distance - 1e-12:
            hi = mid
        else:
            lo = mid + 1
    return lo


def bound_motions(task: Task, dt: float = 0.0035) -> tuple[tuple[str, Trajectory], ...]:
    """The motions of the module notes, ``(name, trajectory)`` in :data:`BOUND_MOTIONS` order.

    Each goes from ``task.start`` to ``task.goal`` from rest to rest within the robot's
    velocity and acceleration limits, sampled every ``dt`` [s]; obstacles are ignored (the
    caller verifies them). ``"sync"``, ``"early"`` and ``"late"`` take the bound
    (:func:`rest_bound` on the acceleration plant) to rest; ``"line"`` as long as the straight
    line needs. A task whose start is its goal gives no motions.
    """
    lim = task.robot.limits
    v = np.asarray(lim.velocity, dtype=float) * _KEEP
    a = np.asarray(lim.acceleration, dtype=float) * _KEEP
    s, g = np.asarray(task.start, dtype=float), np.asarray(task.goal, dtype=float)
    d = g - s
    if not np.any(d):
        return ()
    # K steps: moving in steps 1..K-1, at rest from sample K - 1 on (time to rest (K - 1) dt)
    k_bound, joints = _bound_joints(task, v, a, dt)
    full = _fastest(v, a, dt, k_bound)
    sync = full * (d / (full.sum(axis=0) * dt))
    early = np.zeros_like(full)
    late = np.zeros_like(full)
    for i, joint in enumerate(joints):
        k = joint.steps(abs(float(d[i])))
        if k == 0:
            continue
        p = joint.leg(float(d[i]), k)
        early[:k, i] = p
        late[k_bound - k :, i] = p  # its last step (velocity 0) is the motion's last
    moving = np.abs(d) > 0
    v_line = float(np.min(v[moving] / np.abs(d[moving])))
    a_line = float(np.min(a[moving] / np.abs(d[moving])))
    k_line = _steps(1.0, v_line, a_line, dt, 100 * k_bound)
    u = _fastest(np.array([v_line]), np.array([a_line]), dt, k_line)[:, 0]
    line = np.outer(u / (u.sum() * dt), d)
    return tuple(
        (name, Trajectory.from_velocities(s, qd, dt))
        for name, qd in (("line", line), ("sync", sync), ("early", early), ("late", late))
    )


class _Joint:
    """One joint's fastest profiles within ``k_max`` steps, tabulated once for the sampler.

    ``reach[k]``: the distance [rad] the fastest rest-to-rest profile of k steps covers
    (``reach[0] = 0``); profiles are built on demand and kept.
    """

    def __init__(self, v: float, a: float, dt: float, k_max: int, lower: float, upper: float):
        self.v, self.a, self.dt, self.lower, self.upper = v, a, dt, lower, upper
        k = np.arange(1, k_max + 1, dtype=float)[:, None]
        j = np.arange(1, k_max + 1, dtype=float)[None, :]
        table = np.minimum(np.minimum(v, j * a * dt), np.maximum(k - j, 0.0) * a * dt)
        self.reach = np.concatenate([[0.0], table.sum(axis=1) * dt])
        self._profiles: dict[int, FloatArray] = {}

    def steps(self, distance: float) -> int:
        """The fewest steps whose fastest profile covers ``distance`` [rad] (0 for none)."""
        if distance <= 1e-12:
            return 0
        return int(np.searchsorted(self.reach, distance - 1e-12))

    def leg(self, distance: float, k: int) -> FloatArray:
        """The fastest ``k``-step profile (velocities [rad/s], (k,)) scaled to ``distance``."""
        p = self._profiles.get(k)
        if p is None:
            p = self._profiles[k] = (
                _fastest(np.array([self.v]), np.array([self.a]), self.dt, k)[:, 0] / (self.reach[k])
            )
        return p * distance

    def profile(self, rng: np.random.Generator, start: float, goal: float, k: int) -> FloatArray:
        """Velocities (k,) from ``start`` to ``goal`` [rad] within ``k`` steps.

        Half the draws go straight (the fastest profile stretched to a random length, at a
        random step); the others through a random waypoint (two legs, at rest in between),
        within the position limits and within half the distance the joint covers in ``k``
        steps of its start; a waypoint that does not fit gives a straight draw.
        """
        out = np.zeros(k)
        dist = [goal - start]
        if rng.random() < 0.5:
            w = start + rng.uniform(-1, 1) * rng.uniform(0, 0.5 * self.reach[k])
            w = min(max(w, self.lower), self.upper)
            two = [w - start, goal - w]
            if sum(self.steps(abs(x)) for x in two) <= k:
                dist = two
        need = [self.steps(abs(x)) for x in dist]
        slack = k - sum(need)
        steps = []
        for n in need:
            extra = int(rng.integers(0, slack + 1)) if n else 0
            steps.append(n + extra)
            slack -= extra
        t = int(rng.integers(0, slack + 1))
        for x, n in zip(dist, steps, strict=True):
            if n:
                out[t : t + n] = self.leg(x, n)
                t += n
        return out


def _bound_joints(task: Task, v: FloatArray, a: FloatArray, dt: float) -> tuple[int, list[_Joint]]:
    """The bound's steps K and each joint's :class:`_Joint` tabulated up to K steps.

    Within the velocities ``v`` and accelerations ``a``; the time to rest at the bound is
    (K - 1) ``dt``.
    """
    lim = task.robot.limits
    k_bound = round(rest_time_bound(task.start, task.goal, v, a, dt) / dt) + 1
    lower, upper = np.asarray(lim.lower, dtype=float), np.asarray(lim.upper, dtype=float)
    joints = [
        _Joint(float(v[i]), float(a[i]), dt, k_bound, float(lower[i]), float(upper[i]))
        for i in range(v.size)
    ]
    return k_bound, joints


def sampled_bound_motions(
    task: Task, n: int, dt: float = 0.0035, seed: int = 0
) -> Iterator[tuple[str, Trajectory]]:
    """``n`` more motions at the bound, drawn with ``numpy.random.default_rng(seed)``.

    Yields ``("sampled k", trajectory)`` for k = 0..n-1 (module notes): the slowest joint on its
    fastest profile of the bound's length, every other moving joint straight or through a
    random waypoint, each leg its own fastest profile stretched to a random length, at a random
    step, scaled to its distance. Each takes the bound to rest, within the position, velocity
    and acceleration limits; obstacles are ignored. None for a task whose start is its goal.
    """
    lim = task.robot.limits
    v = np.asarray(lim.velocity, dtype=float) * _KEEP
    a = np.asarray(lim.acceleration, dtype=float) * _KEEP
    s, g = np.asarray(task.start, dtype=float), np.asarray(task.goal, dtype=float)
    d = g - s
    if n <= 0 or not np.any(d):
        return
    k_bound, joints = _bound_joints(task, v, a, dt)
    slowest = int(np.argmax([j.steps(abs(float(x))) for j, x in zip(joints, d, strict=True)]))
    rng = np.random.default_rng(seed)
    for k in range(n):
        qd = np.zeros((k_bound, d.size))
        for i, joint in enumerate(joints):
            if i == slowest:
                qd[:, i] = joint.leg(float(d[i]), k_bound)
            elif d[i] != 0.0:
                qd[:, i] = joint.profile(rng, float(s[i]), float(g[i]), k_bound)
        yield f"sampled {k}", Trajectory.from_velocities(s, qd, dt)
