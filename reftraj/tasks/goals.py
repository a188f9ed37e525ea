"""Goal perturbation: the paper's goal-generalization experiment (Sec. VII-D, Table II).

Cartesian targets are drawn uniformly in a W x H mm rectangle on a plane inside a cube of the
bookcase and each is turned into a joint goal by inverse kinematics, seeded from the base task's
goal, keeping the goal's tool rotation, inside the joint limits and collision-free with the
task's checker.

By default the rectangle is centred on the base task's goal TCP position and spans the world x
(width) and z (height) directions: for the BookShelf goals the tool axis is -y, so this is the
plane through the goal TCP perpendicular to the tool axis. On BookShelf task 2 the paper uses
(W, H, N) = (100, 100, 10) and (200, 200, 50) mm for training and 50 test goals.

Example::

    task = make_task("bookshelf-2")
    goals = sample_goals(task, 10, np.random.default_rng(0), GoalRegion(100, 100))
    tasks = goals.tasks()            # one Task per reachable goal
    goals.unreachable                # samples IK could not turn into a valid goal
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError
from reftraj.ik import IKSolver
from reftraj.limits import as_vector
from reftraj.tasks.task import Task

__all__ = ["GoalRegion", "GoalSample", "GoalSet", "sample_goals"]

FloatArray = NDArray[np.float64]


def _vec3(value: ArrayLike, name: str) -> FloatArray:
    return as_vector(value, 3, name)


@dataclass(frozen=True)
class GoalRegion:
    """A rectangle of Cartesian targets.

    Attributes:
        width_mm: extent along ``axes[0]`` [mm], >= 0. Default 100 mm.
        height_mm: extent along ``axes[1]`` [mm], >= 0. Default 100 mm.
        center: centre of the rectangle [m] in the world, shape (3,); None (default): the base
            task's goal TCP position.
        axes: directions of width and height in the world (normalized here; they must be
            orthogonal). Default ((1, 0, 0), (0, 1, 0)): the horizontal plane through the goal,
            across the cube (x, 480 mm free inside) and into it (y, 300 mm deep). A vertical
            x-z plane, ((1, 0, 0), (0, 0, 1)), fits only +-70 mm of height: the cube is 180 mm
            high inside and the tool and wrist need ~50 mm above and below.

    Raises:
        ConfigError: negative or non-finite size, a malformed centre, zero or non-orthogonal axes.
    """

    width_mm: float = 100.0
    height_mm: float = 100.0
    center: tuple[float, float, float] | FloatArray | None = None
    axes: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (1.0, 0.0, 0.0),
        (0.0, 1.0, 0.0),
    )
    _axes: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("width_mm", "height_mm"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
                raise ConfigError(f"{name} must be a number [mm], got {v!r}", input=name, value=v)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(
                    f"{name} must be finite and >= 0 [mm], got {v}", input=name, value=v
                )
        if self.center is not None:
            c = _vec3(self.center, "center")
            object.__setattr__(self, "center", tuple(float(x) for x in c))
        try:
            n_axes = len(self.axes)
        except TypeError:
            n_axes = -1
        if n_axes != 2:
            raise ConfigError(
                f"axes must be two 3-vectors (width and height directions), got {self.axes!r}",
                input="axes",
                value=self.axes,
            )
        a = np.stack([_vec3(ax, f"axes[{i}]") for i, ax in enumerate(self.axes)])
        norms = np.linalg.norm(a, axis=1)
        if np.any(norms < 1e-12):
            raise ConfigError(f"axes must be non-zero, got {self.axes!r}", input="axes")
        a = a / norms[:, None]
        object.__setattr__(self, "axes", tuple(tuple(float(x) for x in ax) for ax in self.axes))
        if abs(float(a[0] @ a[1])) > 1e-6:
            raise ConfigError(
                f"axes must be orthogonal, got {self.axes!r} (cosine {float(a[0] @ a[1]):.3g})",
                input="axes",
                value=self.axes,
            )
        a.setflags(write=False)
        object.__setattr__(self, "_axes", a)

    @property
    def unit_axes(self) -> FloatArray:
        """The normalized width and height directions, shape (2, 3)."""
        return self._axes

    def resolve_center(self, task: Task, frame: str | None = None) -> FloatArray:
        """The centre [m], shape (3,).

        ``center``, or the position of ``frame`` (default: the tcp frame) at the goal of ``task``.
        """
        if self.center is not None:
            return np.array(self.center, dtype=float)
        return task.robot.frame_position(task.goal, frame)

    def points(self, center: ArrayLike, uv: ArrayLike) -> FloatArray:
        """Targets [m], shape (K, 3), at rectangle coordinates ``uv`` in [-1/2, 1/2]^2, (K, 2)."""
        c = np.asarray(center, dtype=float)
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        size = np.array([self.width_mm, self.height_mm]) * 1e-3
        return c + (uv * size) @ self._axes

    def contains(self, center: ArrayLike, point: ArrayLike, tol: float = 1e-9) -> bool:
        """Whether ``point`` [m] lies in the rectangle (on its plane within ``tol`` [m])."""
        d = np.asarray(point, dtype=float) - np.asarray(center, dtype=float)
        uv = self._axes @ d
        off_plane = float(np.linalg.norm(d - uv @ self._axes))
        half = np.array([self.width_mm, self.height_mm]) * 0.5e-3
        return bool(np.all(np.abs(uv) <= half + tol) and off_plane <= tol)


@dataclass(frozen=True, eq=False)
class GoalSample:
    """One sampled target and its IK outcome.

    Attributes:
        target: Cartesian target [m] of the tcp frame, shape (3,).
        q: joint goal [rad], shape (nq,), or None when IK failed.
        success: IK reached the target within tolerance, in limits and collision-free.
        message: the IK message (why it failed, when it did).
        position_error: TCP distance to the target [m] of the best IK attempt.
        orientation_error: rotation error [rad] of the best IK attempt.
    """

    target: FloatArray
    q: FloatArray | None
    success: bool
    message: str
    position_error: float = math.nan
    orientation_error: float = math.nan


@dataclass
class GoalSet:
    """The samples of :func:`sample_goals`, reachable and unreachable.

    Attributes:
        base_task: the task whose goal was perturbed.
        samples: one entry per drawn target, in draw order.
    """

    base_task: Task
    samples: list[GoalSample]

    @property
    def goals(self) -> FloatArray:
        """Joint goals [rad] of the successful samples, shape (K, nq), in sample order."""
        qs = [s.q for s in self.samples if s.success and s.q is not None]
        if not qs:
            return np.zeros((0, self.base_task.robot.nq))
        return np.stack(qs)

    @property
    def targets(self) -> FloatArray:
        """All drawn targets [m], shape (N, 3)."""
        if not self.samples:
            return np.zeros((0, 3))
        return np.stack([s.target for s in self.samples])

    @property
    def unreachable(self) -> list[GoalSample]:
        """The samples IK could not turn into a valid goal."""
        return [s for s in self.samples if not s.success]

    @property
    def success_rate(self) -> float:
        """Fraction of samples that became goals (nan for an empty set)."""
        return (
            sum(s.success for s in self.samples) / len(self.samples) if self.samples else math.nan
        )

    def tasks(self) -> list[Task]:
        """One task per successful sample.

        ``base_task.with_goal(q)``, named ``f"{base_task.name}/goal-{k}"`` where k is the sample's
        index in ``samples`` (so a name keeps pointing at its target when other samples fail).
        """
        base = self.base_task
        return [
            base.with_goal(s.q, name=f"{base.name}/goal-{k}")
            for k, s in enumerate(self.samples)
            if s.success and s.q is not None
        ]

    def __len__(self) -> int:
        return len(self.samples)


def sample_goals(
    task: Task,
    n: int,
    rng: np.random.Generator,
    region: GoalRegion | None = None,
    solver: IKSolver | None = None,
) -> GoalSet:
    """Draw ``n`` targets uniformly in ``region`` and solve IK for each.

    The targets are drawn first (2n uniform numbers from ``rng``), then IK runs target by target
    seeded from ``task.goal`` with the goal's tcp rotation as target rotation; its restarts draw
    from the same ``rng``. Same rng state, same goals.

    Args:
        task: the base task (its goal is the seed and gives the default centre and rotation).
        n: number of targets, >= 0.
        rng: the only source of randomness.
        region: the rectangle; default ``GoalRegion()`` (100 x 100 mm around the goal TCP).
        solver: IK solver of ``task.robot``; default ``IKSolver(task.robot,
            checker=task.checker)`` (tcp frame, collision-free goals). A solver without a
            checker gives goals that are not checked for collision.

    Returns:
        A :class:`GoalSet` with all ``n`` samples; unreachable ones have ``success`` False.

    Raises:
        ConfigError: ``n`` negative or not an integer, ``rng`` not a Generator, or a solver of
            another robot.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 0:
        raise ConfigError(f"n must be an integer >= 0, got {n!r}", input="n", value=n)
    if not isinstance(rng, np.random.Generator):
        raise ConfigError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__}", input="rng"
        )
    region = region if region is not None else GoalRegion()
    if solver is None:
        solver = IKSolver(task.robot, checker=task.checker)
    elif solver.robot is not task.robot:
        raise ConfigError(
            f"solver is for robot {solver.robot.name!r}, not the task's robot {task.robot.name!r}",
            input="solver",
        )
    center = region.resolve_center(task, solver.frame)
    rotation = task.robot.frame_pose(task.goal, solver.frame).rotation.copy()
    targets = region.points(center, rng.uniform(-0.5, 0.5, size=(int(n), 2)))
    samples = []
    for target in targets:
        res = solver.solve(target, rotation, task.goal, rng)
        samples.append(
            GoalSample(
                target=target,
                q=res.q if res.success else None,
                success=res.success,
                message=res.message,
                position_error=res.position_error,
                orientation_error=res.orientation_error,
            )
        )
    return GoalSet(task, samples)
