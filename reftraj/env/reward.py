"""The paper's reward r = f + h (Sec. VI-A, Eq. 6-7).

f = w1 d_goal + w2 I_goal + w3 I_collision + w4 I_anglelimit + w5 ||qdd|| + w6
h = w7 d_path + w8 n_progress

and one term of ours, w9 ||qdd / qdd_max||^2 (see below).

* d_goal = ||q_t - q_goal||_2 [rad] (the paper's; ``goal_distance="joint"``), or, with
  ``goal_distance="reference"`` (ours), the distance to go along the reference:
  ||q_t - p'_NNI(q_t)|| plus the reference's arc length from p'_NNI(q_t) to its end [rad]
  (the goal is reached by the joint distance either way);
* I_goal, I_collision, I_anglelimit: the step reached the goal radius, collided, hit a joint
  position limit;
* ||qdd||: norm of the joint acceleration the step implied [rad/s^2];
* d_path: the reference is divided at regular intervals (points p'_j every ``path_step`` rad)
  and so is the agent's step from q_{t-1} to q_t; d_path = max over the step's points of
  D(theta) = min_j ||theta - p'_j|| [rad];
* n_progress = NNI(q_t) - NNI(q_{t-1}), NNI = index of the nearest p'_j;
* ||qdd / qdd_max||^2 = sum_i (qdd_i / qdd_max_i)^2: the squared acceleration relative to each
  joint's acceleration limit [-].

Why w9. Summed over an episode, the paper's ||qdd|| term is (dt^-1 times) the total variation of
the velocity: a jump to full speed in one step costs exactly what a ramp to it over 40 steps
costs, so w5 cannot lower the *peak* acceleration, which is what hurts hardware and what Table I's
comparison measures. A squared term can: a jump to full speed (~40x a joint's acceleration
limit) costs 40^2 = 1600 per joint, the same change spread over 40 steps 40 x 1 = 40. w9 = 0
is the paper's reward.

The paper gives no weights. :class:`RewardWeights` holds ours. The defaults are set from the
scales of the problem: per-step rewards O(0.1-1) for TD3 with gamma = 0.9, a goal bonus that
dominates an episode, and an acceleration weight that makes a velocity jump of a full speed
limit in one step (~2000 rad/s^2) cost about as much as a collision while a smooth motion
(~50 rad/s^2) costs little. w3 and w9 are the curriculum's business (it overrides or scales
the values here while it runs).

On the acceleration plant, where the plant keeps the acceleration limits itself, w5 = 0 was
tried against -1e-3 (300k steps on BookShelf 1, 1M on BookShelf 5 and 6; seed 0 unless noted;
``benchmarks/results/w5_choice/``): BookShelf 1 (seeds 0-4) measured alike, 4/5 verified either
way (0.3045-0.4235 s with -1e-3, 0.308-0.6265 s with 0); BookShelf 5 and 6 were verified at
0.5285 s each with -1e-3 and not at all with 0 (their curricula stalled at 279 and 161 goals).
-1e-3 stays on every plant.

Chosen by experiment on BookShelf task 1 (100k steps, full variant, exploration noise 0.2; greedy
evaluation of the best policy): w5 = -5e-4 reached the goal at 0.245 s with a maximum acceleration
of 1100-2600 rad/s^2; -1e-3 at 0.2415-0.245 s with 660-970 rad/s^2 (seeds 1 and 3); -2e-3 at
0.2555 s with 615; -5e-3 at 0.2975 s with 535 but reached only 95 goals (the curriculum did not
finish). w1 = -1 instead of -0.5 and w8 = 0.1 instead of 0.05 learnt much slower (4 goals in 60k
steps), and w8 = 0.5 did not give a working greedy policy in 60k steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import NDArray

from reftraj import _jit
from reftraj.errors import ConfigError

if TYPE_CHECKING:
    from reftraj.planning.path import Path

__all__ = [
    "GOAL_DISTANCES",
    "PathProgress",
    "RewardTerms",
    "RewardWeights",
    "reward_terms",
    "step_measures",
]

#: What w1 multiplies (:attr:`RewardWeights.goal_distance`).
GOAL_DISTANCES = ("joint", "reference")

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (signs included) and the path subdivision.

    Attributes:
        w1: per rad of distance to the goal (<= 0).
        w2: bonus for reaching the goal (>= 0).
        w3: collision penalty (<= 0); the curriculum overrides it while it runs.
        w4: joint-limit penalty (<= 0).
        w5: per rad/s^2 of acceleration norm (<= 0).
        w6: constant per step (<= 0): rewards reaching the goal in fewer steps.
        w7: per rad of distance to the reference path (<= 0); 0 = no reference.
        w8: per reference point of progress (>= 0); 0 = no reference.
        w9: per unit of sum_i (qdd_i / qdd_max_i)^2, the squared acceleration relative to the
            joint acceleration limits (<= 0; ours, not the paper's: 0 = the paper's reward).
        path_step: subdivision interval of the reference and of the agent's step [rad].
        goal_distance: what w1 multiplies: ``"joint"`` (the paper's): the joint-space
            distance to the goal [rad]; ``"reference"`` (ours): the distance to go along the
            reference [rad], from the configuration to its nearest subdivision point, then the
            reference's arc length from there to its end (the goal). Where the reference bends
            around obstacles, the joint distance rewards leaving it toward the goal, through
            them; the distance along it does not. The goal radius is always measured in joint
            space.
    """

    w1: float = -0.5
    w2: float = 10.0
    w3: float = -10.0
    w4: float = -1.0
    w5: float = -1e-3
    w6: float = -0.1
    w7: float = -2.0
    w8: float = 0.05
    w9: float = 0.0
    path_step: float = 0.02
    goal_distance: str = "joint"

    def __post_init__(self) -> None:
        signs = {
            "w1": -1,
            "w2": 1,
            "w3": -1,
            "w4": -1,
            "w5": -1,
            "w6": -1,
            "w7": -1,
            "w8": 1,
            "w9": -1,
        }
        for name, sign in signs.items():
            v = getattr(self, name)
            if not math.isfinite(v) or v * sign < 0:
                want = ">= 0" if sign > 0 else "<= 0"
                raise ConfigError(
                    f"reward weight {name} must be finite and {want}, got {v}", input=name, value=v
                )
        if not (math.isfinite(self.path_step) and self.path_step > 0):
            raise ConfigError(
                f"path_step must be > 0 [rad], got {self.path_step}", input="path_step"
            )
        if self.goal_distance not in GOAL_DISTANCES:
            from reftraj.errors import UnknownNameError

            raise UnknownNameError(
                "goal_distance", str(self.goal_distance), list(GOAL_DISTANCES),
                input="goal_distance",
            )  # fmt: skip

    @property
    def uses_reference(self) -> bool:
        """Whether the reference-path terms are on (w7 or w8 non-zero)."""
        return self.w7 != 0.0 or self.w8 != 0.0

    @property
    def needs_reference(self) -> bool:
        """Whether a step's reward reads the reference (its terms, or the goal distance)."""
        return self.uses_reference or self.goal_distance == "reference"


class RewardTerms(NamedTuple):
    """The weighted terms of one step's reward (their sum is the reward)."""

    goal_distance: float
    goal: float
    collision: float
    angle_limit: float
    acceleration: float
    step: float
    path_distance: float
    progress: float
    acceleration_squared: float

    @property
    def total(self) -> float:
        """The reward: the sum of the terms (left to right)."""
        return float(sum(self))

    def as_dict(self) -> dict[str, float]:
        """``{"r_goal_distance": ..., "r_goal": ..., ...}`` for logging (the env's info)."""
        return dict(zip(INFO_KEYS, self, strict=True))


#: Keys of the reward terms in the env's ``info``, in :class:`RewardTerms` order.
INFO_KEYS = tuple(f"r_{name}" for name in RewardTerms._fields)


class PathProgress:
    """Distances to and progress along a reference path divided at regular intervals.

    Args:
        reference: the reference path.
        step: subdivision interval [rad] (Euclidean joint space).
        max_step_length: the longest joint-space step the agent can make [rad]; its steps are
            divided into a fixed number of points so that they are at most ``step`` apart.

    The distances are computed by a numba kernel where numba is installed and enabled
    (:mod:`reftraj._jit`), else with numpy; both give the same values (the index of the
    nearest point may differ only where two points are equally near to rounding).
    """

    def __init__(self, reference: Path, step: float, max_step_length: float) -> None:
        self.reference = reference
        self.points = np.ascontiguousarray(reference.resample(step).waypoints)  # p'_j, (N', nq)
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        #: arc length [rad] from p'_j to the reference's end, shape (N',)
        self.remaining = np.concatenate([np.cumsum(seg[::-1])[::-1], [0.0]])
        self._sq = np.einsum("ij,ij->i", self.points, self.points)
        k = max(1, math.ceil(max_step_length / step))
        self.fractions = np.arange(k + 1) / k  # fractions 0..1 along a step, shape (k+1,)
        self._s = self.fractions[:, None]
        n = self.points.shape[1]
        # [pts | 1] @ [-2 p' ; |p'|^2] = |p'|^2 - 2 pts . p' in one matrix product
        self._aug = np.ones((k + 1, n + 1))
        self._buf = self._aug[:, :n]
        self._delta = np.empty(n)
        self._paug = np.ascontiguousarray(np.vstack([-2.0 * self.points.T, self._sq[None, :]]))
        self._d2 = np.empty((k + 1, self.points.shape[0]))
        self.work = np.empty((2, self.points.shape[0]))  # the kernel's scratch
        self._jit = _jit.enabled()

    @property
    def n_points(self) -> int:
        """Number of subdivision points of the reference path."""
        return int(self.points.shape[0])

    def to_go(self, q: FloatArray, nni: int) -> float:
        """The distance [rad] to go along the reference from ``q``, its nearest point ``nni``.

        ||q - p'_nni|| plus the arc length from p'_nni to the reference's end.
        """
        return float(np.linalg.norm(q - self.points[nni])) + float(self.remaining[nni])

    def nearest(self, q: FloatArray) -> int:
        """NNI(q): index of the nearest subdivision point."""
        d2 = self._sq - 2.0 * (self.points @ q)
        return int(np.argmin(d2))

    def step_distance(self, q_prev: FloatArray, q: FloatArray) -> tuple[float, int]:
        """(d_path, NNI(q)) for the agent's step q_prev -> q.

        d_path is the largest, over the step's subdivision points, of the distance to the
        nearest reference point.
        """
        if self._jit:
            return _step_distance_kernel(q_prev, q, self.points, self.fractions, self.work)
        return self._step_distance_numpy(q_prev, q)

    def _step_distance_numpy(self, q_prev: FloatArray, q: FloatArray) -> tuple[float, int]:
        pts, d2, delta = self._buf, self._d2, self._delta
        np.subtract(q, q_prev, out=delta)
        np.multiply(self._s, delta, out=pts)
        pts += q_prev
        np.matmul(self._aug, self._paug, out=d2)  # |p_j|^2 - 2 pts . p_j (+ |pts|^2 below)
        mins = d2.min(axis=1)
        mins += np.einsum("ij,ij->i", pts, pts)
        nni = int(d2[-1].argmin())
        return math.sqrt(max(float(mins.max()), 0.0)), nni


@_jit.njit
def _step_distance_kernel(
    q_prev: FloatArray, q: FloatArray, points: FloatArray, fractions: FloatArray, work: FloatArray
) -> tuple[float, int]:
    """Compiled :meth:`PathProgress.step_distance`.

    For the point q_prev + f (q - q_prev), |point - p_j|^2 = A_j + f B_j + f^2 C with
    A_j = |q_prev - p_j|^2, B_j = 2 (q_prev - p_j) . (q - q_prev), C = |q - q_prev|^2:
    one pass over the points for A and B (kept in ``work``, shape (2, N')), then a cheap pass per
    fraction.
    """
    n = q.shape[0]
    m = points.shape[0]
    c = 0.0
    for i in range(n):
        dl = q[i] - q_prev[i]
        c += dl * dl
    for j in range(m):
        a = 0.0
        b = 0.0
        for i in range(n):
            x = q_prev[i] - points[j, i]
            a += x * x
            b += x * (q[i] - q_prev[i])
        work[0, j] = a
        work[1, j] = 2.0 * b
    worst = 0.0
    nni = 0
    for t in range(fractions.shape[0]):
        f = fractions[t]
        g = f * f * c
        best = np.inf
        nni = 0
        for j in range(m):
            d = work[0, j] + f * work[1, j] + g
            if d < best:
                best = d
                nni = j
        if best > worst:
            worst = best
    return math.sqrt(worst), nni


@_jit.njit
def _step_measures_kernel(
    q_prev: FloatArray,
    q: FloatArray,
    goal: FloatArray,
    acc: FloatArray,
    inv_acc_max: FloatArray,
    points: FloatArray,
    fractions: FloatArray,
    work: FloatArray,
) -> tuple[float, float, float, float, int]:
    """Compiled :func:`step_measures` (``points`` with 0 rows: no reference)."""
    d_goal = 0.0
    acc_norm = 0.0
    acc_sq = 0.0
    for i in range(q.shape[0]):
        x = q[i] - goal[i]
        d_goal += x * x
        acc_norm += acc[i] * acc[i]
        r = acc[i] * inv_acc_max[i]
        acc_sq += r * r
    if points.shape[0] == 0:
        return math.sqrt(d_goal), math.sqrt(acc_norm), acc_sq, 0.0, -1
    d_path, nni = _step_distance_kernel(q_prev, q, points, fractions, work)
    return math.sqrt(d_goal), math.sqrt(acc_norm), acc_sq, d_path, nni


_NO_REFERENCE = (np.zeros((0, 1)), np.zeros(1), np.zeros((2, 0)))


def step_measures(
    progress: PathProgress | None,
    q_prev: FloatArray,
    q: FloatArray,
    goal: FloatArray,
    acc: FloatArray,
    inv_acc_max: FloatArray,
) -> tuple[float, float, float, float, int]:
    """What the reward needs from one step, in one call (the env's hot path).

    Args:
        progress: the reference's subdivision, None when the reference terms are off.
        q_prev: configuration before the step [rad], shape (nq,).
        q: configuration after the step [rad], shape (nq,).
        goal: the goal [rad], shape (nq,).
        acc: the step's joint acceleration [rad/s^2], shape (nq,).
        inv_acc_max: 1 / the joint acceleration limits [s^2/rad], shape (nq,).

    Returns:
        (d_goal [rad], ||qdd|| [rad/s^2], sum_i (qdd_i / qdd_max_i)^2 [-], d_path [rad],
        NNI(q)); d_path = 0 and NNI = -1 without a reference.
    """
    if progress is None:
        if _jit.enabled():
            return _step_measures_kernel(q_prev, q, goal, acc, inv_acc_max, *_NO_REFERENCE)
    elif progress._jit:
        return _step_measures_kernel(
            q_prev, q, goal, acc, inv_acc_max, progress.points, progress.fractions, progress.work
        )
    diff = q - goal
    rel = acc * inv_acc_max
    d_path, nni = (0.0, -1) if progress is None else progress.step_distance(q_prev, q)
    return math.sqrt(diff.dot(diff)), math.sqrt(acc.dot(acc)), float(rel.dot(rel)), d_path, nni


def reward_terms(
    weights: RewardWeights,
    goal_distance: float,
    reached: bool,
    collision: bool,
    limit_hit: bool,
    acceleration_norm: float,
    acceleration_squared: float,
    path_distance: float,
    progress: int,
    collision_weight: float | None = None,
    smoothing_weight: float | None = None,
) -> RewardTerms:
    """Weighted reward terms of one step.

    A pure function: the env computes the inputs and passes them positionally, in this order.

    Args:
        weights: the reward weights w1..w9.
        goal_distance: distance to the goal [rad] (weighted by w1).
        reached: whether the goal was reached this step (bonus w2).
        collision: whether the step collided (penalty w3).
        limit_hit: whether a joint hit its position limit (penalty w4).
        acceleration_norm: ||qdd|| [rad/s^2].
        acceleration_squared: sum_i (qdd_i / qdd_max_i)^2 [-].
        collision_weight: w3 to use instead of ``weights.w3`` (the curriculum's value).
        smoothing_weight: w9 to use instead of ``weights.w9`` (the curriculum's value).
        path_distance: distance to the reference path [rad] (weighted by w7).
        progress: reference points of progress this step (weighted by w8).
    """
    w3 = weights.w3 if collision_weight is None else collision_weight
    w9 = weights.w9 if smoothing_weight is None else smoothing_weight
    return RewardTerms(
        goal_distance=weights.w1 * goal_distance,
        goal=weights.w2 if reached else 0.0,
        collision=w3 if collision else 0.0,
        angle_limit=weights.w4 if limit_hit else 0.0,
        acceleration=weights.w5 * acceleration_norm,
        step=weights.w6,
        path_distance=weights.w7 * path_distance,
        progress=weights.w8 * progress,
        acceleration_squared=w9 * acceleration_squared,
    )
