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

Beyond these, :func:`sampled_bound_motions` draws more (seeded): every joint but the slowest on
its own fastest profile stretched to a random length between its own shortest and the bound's,
at a random offset; the slowest joint is on its fastest profile. All attain the bound.

Measured on the 13 built-in tasks (``docs/optimum.md``): one of the four verifies on BookShelf 1
and 2, OpenComputer and ur5-bookshelf-2, which the NLP solved in 1-50 s before, and on
OpenComputer it is faster than the NLP's optimum was (0.3745 s against 0.378 s); a sampled one
on panda-bookshelf-3 within the first 64 samples.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np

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
    k_bound = round(rest_time_bound(s, g, v, a, dt) / dt) + 1
    full = _fastest(v, a, dt, k_bound)
    sync = full * (d / (full.sum(axis=0) * dt))
    own = [_steps(abs(x), vi, ai, dt, k_bound) for x, vi, ai in zip(d, v, a, strict=True)]
    early = np.zeros_like(full)
    late = np.zeros_like(full)
    for i, k in enumerate(own):
        if d[i] == 0.0:
            continue
        p = _fastest(v[i : i + 1], a[i : i + 1], dt, k)[:, 0]
        p *= d[i] / (p.sum() * dt)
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


def sampled_bound_motions(
    task: Task, n: int, dt: float = 0.0035, seed: int = 0
) -> Iterator[tuple[str, Trajectory]]:
    """``n`` more motions at the bound, drawn with ``numpy.random.default_rng(seed)``.

    Yields ``("sampled k", trajectory)`` for k = 0..n-1 (module notes): every moving joint but
    the slowest (which keeps its fastest profile of the bound's length) on its own fastest
    profile of a random length between its shortest and the bound's, starting at a random
    step, scaled to its distance. Each takes the bound to rest, within the velocity and
    acceleration limits; obstacles are ignored. None for a task whose start is its goal.
    """
    lim = task.robot.limits
    v = np.asarray(lim.velocity, dtype=float) * _KEEP
    a = np.asarray(lim.acceleration, dtype=float) * _KEEP
    s, g = np.asarray(task.start, dtype=float), np.asarray(task.goal, dtype=float)
    d = g - s
    if n <= 0 or not np.any(d):
        return
    k_bound = round(rest_time_bound(s, g, v, a, dt) / dt) + 1
    own = [_steps(abs(x), vi, ai, dt, k_bound) for x, vi, ai in zip(d, v, a, strict=True)]
    slowest = int(np.argmax(own))
    rng = np.random.default_rng(seed)
    for k in range(n):
        qd = np.zeros((k_bound, d.size))
        for i, k_own in enumerate(own):
            if d[i] == 0.0:
                continue
            steps = k_bound if i == slowest else int(rng.integers(k_own, k_bound + 1))
            first = int(rng.integers(0, k_bound - steps + 1))
            p = _fastest(v[i : i + 1], a[i : i + 1], dt, steps)[:, 0]
            qd[first : first + steps, i] = p * (d[i] / (p.sum() * dt))
        yield f"sampled {k}", Trajectory.from_velocities(s, qd, dt)
