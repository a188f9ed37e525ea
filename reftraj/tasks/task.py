"""Task: a robot, a scene, a start and a goal configuration, validated on creation."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj._validate import real_vector
from reftraj.collision import CollisionChecker
from reftraj.errors import ConfigError, TaskError
from reftraj.limits import as_real

if TYPE_CHECKING:
    from reftraj.limits import Limits
    from reftraj.robot import Robot
    from reftraj.scene import Scene

__all__ = [
    "DEFAULT_GOAL_RADIUS",
    "Task",
    "reach_time_bound",
    "rest_time_bound",
    "velocity_time_bound",
]

FloatArray = NDArray[np.float64]

#: The paper's final goal radius [rad], on the Euclidean joint-space distance to the goal.
DEFAULT_GOAL_RADIUS = 0.26


def velocity_time_bound(q0: ArrayLike, q1: ArrayLike, velocity: ArrayLike) -> float:
    """Shortest time [s] to move from q0 to q1 with joint speeds bounded by ``velocity``.

    Accelerations are ignored: ``max_i |q1_i - q0_i| / v_i``.
    """
    a, b, v = (np.asarray(x, dtype=float) for x in (q0, q1, velocity))
    return float(np.max(np.abs(b - a) / v))


def reach_time_bound(
    start: ArrayLike,
    goal: ArrayLike,
    radius: float,
    velocity: ArrayLike,
    dt: float,
    acceleration: ArrayLike | None = None,
) -> float:
    """Shortest time [s] for any controller to reach ``goal`` within ``radius``.

    Starting from rest at ``start``, in the simulator's model (velocity commands held for
    ``dt``, |qd_i| <= v_i and, if given, |qd_i(k) - qd_i(k-1)| <= a_i dt), obstacles ignored.

    Each joint moves independently: after k steps joint i can be anywhere within
    D_i(k) = dt * sum_{j=1..k} min(v_i, j a_i dt) of its start, so the reachable set is a box and
    the bound is the first k * dt at which the box comes within ``radius`` of the goal.
    A method whose time to goal equals this bound cannot be beaten on that task; one whose
    maximum acceleration is A cannot be beaten in time by a controller staying below A unless
    the bound with ``acceleration = A`` is shorter.

    Args:
        start: start configuration [rad], shape (nq,).
        goal: goal configuration [rad], shape (nq,).
        radius: goal radius [rad], >= 0.
        velocity: joint speed limits [rad/s], shape (nq,), > 0.
        dt: control period [s], > 0.
        acceleration: joint acceleration limits [rad/s^2], shape (nq,), > 0; None: unbounded
            (full speed from the first step).
    """
    s, g, v = (np.asarray(x, dtype=float) for x in (start, goal, velocity))
    if not (radius >= 0 and dt > 0):
        raise ConfigError(
            f"radius must be >= 0 and dt > 0, got radius={radius}, dt={dt}", input="radius"
        )
    d = np.abs(g - s)
    if np.linalg.norm(d) <= radius:
        return 0.0
    a = np.full_like(v, np.inf) if acceleration is None else np.asarray(acceleration, float)
    ramp = np.where(np.isfinite(a), np.ceil(v / (a * dt)), 0.0)  # steps to full speed
    k_max = int(np.max(np.ceil(d / (v * dt)) + ramp)) + 2
    k = np.arange(1, k_max + 1)[:, None]
    reach = np.cumsum(np.minimum(v, k * a * dt) * dt, axis=0)  # D_i(k), shape (k_max, nq)
    gap = np.linalg.norm(np.maximum(d - reach, 0.0), axis=1)
    # 1e-9 rad of slack for the rounding of the sums: a bound must never be too long
    return float((int(np.argmax(gap <= radius + 1e-9)) + 1) * dt)


def rest_time_bound(
    start: ArrayLike, goal: ArrayLike, velocity: ArrayLike, acceleration: ArrayLike, dt: float
) -> float:
    """Shortest time [s] for any motion from rest at ``start`` to rest at ``goal``.

    Rest exactly at ``goal``, within the velocity and acceleration limits, obstacles ignored,
    in the discrete model every plant and the verifier use (the velocity ``qd_k`` held during
    step k, ``|qd_k| <= v``, ``|qd_k - qd_{k-1}| <= a dt``, ``qd_0 = 0``, and held still after
    the arrival, so the last moving step's velocity is at most ``a dt``).

    Each joint is independent: arriving at sample K - 1 and holding still at sample K, joint i
    covers at most ``D_i(K) = dt * sum_{k=1..K} min(v_i, k a_i dt, (K - k) a_i dt)`` (and any
    shorter distance, by scaling), so the bound is ``(K - 1) dt`` for the first K with
    ``D_i(K) >= |goal_i - start_i|`` for every joint: the time-to-rest yardstick of an
    executable motion on the acceleration plant (time to rest = the arrival at the goal, as the
    verifier counts it).

    Args:
        start: start configuration [rad], shape (nq,).
        goal: goal configuration [rad], shape (nq,).
        velocity: joint speed limits [rad/s], shape (nq,), > 0.
        acceleration: joint acceleration limits [rad/s^2], shape (nq,), > 0.
        dt: control period [s], > 0.
    """
    s, g, v, a = (np.asarray(x, dtype=float) for x in (start, goal, velocity, acceleration))
    if not dt > 0:
        raise ConfigError(f"dt must be > 0 [s], got {dt}", input="dt", value=dt)
    d = np.abs(g - s)
    if not d.any():
        return 0.0
    # enough steps: ramp up, cruise, ramp down, one rest step
    k_max = int(np.max(np.ceil(d / (v * dt)) + 2 * np.ceil(v / (a * dt)))) + 3
    for k in range(1, k_max + 1):
        j = np.arange(1, k + 1)[:, None]
        reach = dt * np.minimum(np.minimum(v, j * a * dt), (k - j) * a * dt).sum(axis=0)
        if np.all(reach >= d - 1e-12):
            return (k - 1) * dt
    return (k_max - 1) * dt  # pragma: no cover - k_max always suffices


@dataclass(eq=False)
class Task:
    """A reaching task.

    Angles are radians inside (task definitions in degrees use :meth:`from_degrees`).

    Args:
        name: task name.
        robot: the robot.
        scene: the obstacles.
        start: start joint positions [rad], shape (nq,).
        goal: goal joint positions [rad], shape (nq,).
        goal_radius: reached when ||q - goal||_2 <= goal_radius [rad], > 0.
        margin: collision margin [m] of the task's checker, >= 0.
        description: one line for listings.
        allowed_collisions: allowed-collision pairs, never checked by the task's checker (nor by
            anything built on it: simulator, planners, verifier, optimizer): ``(robot link,
            obstacle name)`` or ``(robot link, robot link)``, e.g. ``[("base_link", "table")]``
            for a mounting table touching the base (:mod:`reftraj.collision.allowed`). Kept
            normalised (link first, two links in alphabetical order, sorted).

    Raises:
        TaskError: start or goal of the wrong shape, non-finite, outside the position limits or in
            collision; an allowed pair with an unknown name (the valid names are listed); the
            message says which and why.
        CollisionModelError: the robot's fixed base collides with an obstacle and the pair is
            not allowed.
    """

    name: str
    robot: Robot
    scene: Scene
    start: FloatArray
    goal: FloatArray
    goal_radius: float = DEFAULT_GOAL_RADIUS
    margin: float = 0.0
    description: str = ""
    allowed_collisions: Sequence[tuple[str, str]] = ()
    _checker: CollisionChecker | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        from reftraj.robot import Robot
        from reftraj.scene import Scene

        if not isinstance(self.name, str):
            raise TaskError(
                f"task name must be a string, got {type(self.name).__name__} {self.name!r}",
                input="name",
                value=self.name,
            )
        for attr, kind in (("robot", Robot), ("scene", Scene)):
            if not isinstance(getattr(self, attr), kind):
                raise TaskError(
                    f"task {self.name!r}: {attr} must be a {kind.__name__}, got "
                    f"{type(getattr(self, attr)).__name__}",
                    input=attr,
                )
        n = self.robot.nq
        for attr in ("start", "goal"):
            try:
                arr = real_vector(getattr(self, attr), n, attr, ConfigError)
            except ConfigError as exc:
                raise TaskError(f"task {self.name!r}: {exc}", input=attr, value=exc.value) from None
            arr.setflags(write=False)
            setattr(self, attr, arr)
        if not isinstance(self.description, str):
            raise TaskError(
                f"task {self.name!r}: description must be a string, got "
                f"{type(self.description).__name__}",
                input="description",
            )
        for attr, rule, ok in (
            ("goal_radius", "> 0 [rad]", lambda x: x > 0.0),
            ("margin", ">= 0 [m]", lambda x: x >= 0.0),
        ):
            value = getattr(self, attr)
            try:
                x = as_real(value, attr)
            except ConfigError:
                x = math.nan
            if not ok(x):
                raise TaskError(
                    f"task {self.name!r}: {attr} must be {rule}, a real finite number; got "
                    f"{type(value).__name__} {value!r}",
                    input=attr,
                    value=value,
                )
            setattr(self, attr, x)
        checker = self.checker
        self.allowed_collisions = checker.allowed
        for attr in ("start", "goal"):
            q = getattr(self, attr)
            bad = self.robot.limits.violations(q)
            if bad:
                raise TaskError(
                    f"task {self.name!r}: {attr} is outside the joint limits: {'; '.join(bad)}",
                    input=attr,
                    value=np.degrees(q).round(3).tolist(),
                )
            pairs = checker.colliding_pairs(q)
            if pairs:
                listing = ", ".join(f"{a} <-> {b}" for a, b in pairs[:5])
                raise TaskError(
                    f"task {self.name!r}: {attr} is in collision ({listing})",
                    input=attr,
                    value=np.degrees(q).round(3).tolist(),
                )

    @classmethod
    def from_degrees(
        cls,
        name: str,
        robot: Robot,
        scene: Scene,
        start_deg: ArrayLike,
        goal_deg: ArrayLike,
        **kwargs: Any,
    ) -> Task:
        """Build a task from start and goal angles typed in degrees."""
        try:
            start = np.radians(real_vector(start_deg, robot.nq, "start_deg", ConfigError))
            goal = np.radians(real_vector(goal_deg, robot.nq, "goal_deg", ConfigError))
        except ConfigError as exc:
            raise TaskError(f"task {name!r}: {exc}", input=exc.input, value=exc.value) from None
        return cls(name, robot, scene, start, goal, **kwargs)

    @property
    def checker(self) -> CollisionChecker:
        """The collision checker of this task (built once, with its margin and allowed pairs).

        Rebuilt when the scene changed (``checker.stale``).

        Raises:
            TaskError: an allowed pair names something the robot or the scene lacks.
        """
        if self._checker is None or self._checker.stale:
            try:
                self._checker = CollisionChecker(
                    self.robot, self.scene, margin=self.margin, allowed=self.allowed_collisions
                )
            except ConfigError as exc:
                if exc.input != "allowed":
                    raise
                raise TaskError(
                    f"task {self.name!r}: allowed_collisions: {exc}",
                    input="allowed_collisions",
                    value=exc.value,
                ) from None
        return self._checker

    def with_goal(self, goal: ArrayLike, name: str | None = None) -> Task:
        """The same task with another goal [rad] (validated); shares robot and scene.

        Raises:
            TaskError: the goal is not nq real finite numbers, is outside the limits or in
                collision (the message says which).
        """
        t = Task(
            name or self.name,
            self.robot,
            self.scene,
            self.start,
            cast("FloatArray", goal),  # any array-like: __post_init__ checks and converts it
            self.goal_radius,
            self.margin,
            self.description,
            self.allowed_collisions,
        )
        return t

    def with_limits(self, limits: Limits, name: str | None = None) -> Task:
        """The same task for the robot with other joint limits.

        :meth:`Robot.with_limits`, e.g.
        ``task.with_limits(task.robot.limits.scaled(acceleration=0.5))``; shares the scene and
        the allowed pairs, builds its own checker. Start and goal are validated against the new
        limits.

        Raises:
            RobotError: ``limits`` is not a Limits for this robot's joints.
            TaskError: start or goal is outside the new limits.
        """
        return Task(
            name or self.name,
            self.robot.with_limits(limits),
            self.scene,
            self.start,
            self.goal,
            self.goal_radius,
            self.margin,
            self.description,
            self.allowed_collisions,
        )

    def reached(self, q: ArrayLike) -> bool:
        """Whether ``q`` [rad] is within the goal radius of the goal."""
        return bool(np.linalg.norm(np.asarray(q, dtype=float) - self.goal) <= self.goal_radius)

    def time_bound(self) -> float:
        """Velocity-only lower bound [s] on the time from start to goal (straight line)."""
        return velocity_time_bound(self.start, self.goal, self.robot.limits.velocity)

    def reach_time_bound(self, dt: float, acceleration_limited: bool = False) -> float:
        """Lower bound [s] on the time to the goal radius for any controller.

        :func:`reach_time_bound`, with or without the robot's acceleration limits.
        """
        lim = self.robot.limits
        return reach_time_bound(
            self.start,
            self.goal,
            self.goal_radius,
            lim.velocity,
            dt,
            lim.acceleration if acceleration_limited else None,
        )

    def rest_time_bound(self, dt: float) -> float:
        """Lower bound [s] on the time from rest at the start to rest exactly at the goal.

        Within the robot's velocity and acceleration limits, obstacles ignored
        (:func:`rest_time_bound`).
        """
        lim = self.robot.limits
        return rest_time_bound(self.start, self.goal, lim.velocity, lim.acceleration, dt)

    def summary(self) -> dict[str, Any]:
        """Validity and clearances of start and goal, and the velocity-only time bound [s].

        Keys: ``name``, ``robot``, ``obstacles`` (count), ``allowed_collisions``; per ``start``
        and ``goal``: ``<end>_valid``, ``<end>_clearance`` [m] (robot-obstacle: the smallest
        signed distance over the robot-obstacle pairs, inf without obstacles) with
        ``<end>_closest`` (its pair, robot geometry first), ``<end>_self_clearance`` [m] (over
        the robot's self pairs) with ``<end>_self_closest``; ``line_free`` (the straight
        joint-space line start -> goal is collision-free) and ``time_bound`` [s]. Allowed pairs
        count in neither clearance.
        """
        c = self.checker
        out: dict[str, Any] = {
            "name": self.name,
            "robot": self.robot.name,
            "obstacles": len(self.scene),
            "allowed_collisions": [list(p) for p in self.allowed_collisions],
        }
        for attr in ("start", "goal"):
            q = getattr(self, attr)
            out[f"{attr}_valid"] = c.is_valid(q)
            for key, kind in (("", "scene"), ("_self", "self")):
                d = c.distance(q, kind=kind)
                out[f"{attr}{key}_clearance"] = d.distance
                out[f"{attr}{key}_closest"] = d.pair
        out["line_free"] = c.segment_free(self.start, self.goal)
        out["time_bound"] = self.time_bound()
        return out

    def __repr__(self) -> str:
        return f"Task({self.name!r}, robot={self.robot.name!r}, obstacles={len(self.scene)})"
