"""The ``[goal]`` section of a task file: joint angles, or a Cartesian pose solved by IK.

:func:`read_goal` reads the goal (``deg``/``rad``, or ``xyz`` with an optional rotation of
``frame``, solved by collision-free inverse kinematics with the ``[goal.ik]`` settings: the same
file always gives the same goal), its ``radius`` and the ``[goal.region]`` of goal-conditioned
training.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.errors import CollisionModelError, ConfigError, ReftrajError
from reftraj.tasks.goals import GoalRegion
from reftraj.tasks.task import DEFAULT_GOAL_RADIUS
from reftraj.tasks.taskfile_reader import POSE_KEYS, ROTATION_KEYS, TaskFileReader

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.robot import Robot
    from reftraj.scene import Scene

__all__ = ["GOAL_KEYS", "IK_KEYS", "REGION_KEYS", "GoalSettings", "read_goal"]

#: The keys of ``[goal]``, ``[goal.ik]`` and ``[goal.region]``.
GOAL_KEYS = ("deg", "rad", "frame", *POSE_KEYS, "radius", "ik", "region")
IK_KEYS = ("seed_deg", "seed_rad", "restarts", "rng_seed")
REGION_KEYS = ("width_mm", "height_mm", "center", "axes", "count", "seed")


@dataclass(frozen=True, eq=False)
class GoalSettings:
    """What ``[goal]`` gives.

    Attributes:
        q: the joint goal [rad], shape (nq,).
        radius: the goal radius [rad], > 0.
        region: the ``[goal.region]`` of goal-conditioned training, or None.
        count: how many goals are drawn in ``region``.
        seed: the seed of those draws.
    """

    q: np.ndarray
    radius: float
    region: GoalRegion | None = None
    count: int = 0
    seed: int = 0


def read_goal(
    r: TaskFileReader,
    raw: Any,
    robot: Robot,
    scene: Scene,
    start: np.ndarray,
    margin: float,
    pairs: Sequence[tuple[str, str]],
) -> GoalSettings:
    """The ``[goal]`` table ``raw`` of a task on ``robot`` in ``scene`` that starts at ``start``.

    A Cartesian goal is solved collision-free at ``margin`` [m] with the allowed ``pairs``
    (checked first: a bad pair is refused under ``allowed_collisions``, not ``goal``).
    """
    g = r.table(raw, "goal", GOAL_KEYS)
    radius = r.real(
        g.get("radius", DEFAULT_GOAL_RADIUS), "goal.radius", positive=True, unit=" [rad]"
    )
    if "deg" in g or "rad" in g:
        cartesian = [k for k in ("frame", *POSE_KEYS, "ik") if k in g]
        if cartesian:
            raise r.error(
                f"goal.{cartesian[0]}",
                "belongs to a Cartesian goal; give joint angles (deg/rad) or a pose, not both",
            )
        q = r.angles(g, "goal", robot.nq, ("deg", "rad"))
    else:
        q = _solve_goal(r, g, robot, _checker(r, robot, scene, margin, pairs), start)
    if "region" not in g:
        return GoalSettings(q, radius)
    rt = r.table(g["region"], "goal.region", REGION_KEYS)
    count = r.integer(rt.get("count", 10), "goal.region.count", 0)
    seed = r.integer(rt.get("seed", 0), "goal.region.seed", 0)
    try:
        region = GoalRegion(**{k: v for k, v in rt.items() if k not in ("count", "seed")})
    except ConfigError as exc:
        raise r.error(f"goal.region.{exc.input}", str(exc), exc.value) from None
    return GoalSettings(q, radius, region, count, seed)


def _checker(
    r: TaskFileReader,
    robot: Robot,
    scene: Scene,
    margin: float,
    pairs: Sequence[tuple[str, str]],
) -> CollisionChecker:
    """The checker IK solves against; its refusals named by the key that caused them."""
    from reftraj.collision import CollisionChecker

    try:
        return CollisionChecker(robot, scene, margin=margin, allowed=pairs)
    except ReftrajError as exc:
        key = "allowed_collisions" if exc.input == "allowed" else "scene"
        raise r.error(key, str(exc), exc.value) from None


def _solve_goal(
    r: TaskFileReader,
    g: Mapping[str, Any],
    robot: Robot,
    checker: CollisionChecker,
    start: np.ndarray,
) -> np.ndarray:
    """The joint goal [rad] of a Cartesian ``[goal]``: collision-free IK with restarts."""
    from reftraj.ik import IKConfig, IKSolver

    if "xyz" not in g:
        raise r.error(
            "goal",
            "give joint angles (deg = [...] or rad = [...]) or a Cartesian pose (xyz = [...] [m], "
            "with frame and a rotation rpy, rpy_deg or quat_xyzw)",
        )
    pose = r.pose(g, "goal")
    frame = r.text(g["frame"], "goal.frame") if "frame" in g else robot.tcp_frame
    if not robot.model.existFrame(frame):
        names = sorted({f.name for f in robot.model.frames})
        raise r.error(
            "goal.frame",
            f"{frame!r} is not a frame of robot {robot.name!r}; frames are {', '.join(names)}",
            frame,
        )
    ik = r.table(g.get("ik", {}), "goal.ik", IK_KEYS)
    seed = start
    if "seed_deg" in ik or "seed_rad" in ik:
        seed = r.angles(ik, "goal.ik", robot.nq, ("seed_deg", "seed_rad"))
    restarts = r.integer(ik.get("restarts", 10), "goal.ik.restarts", 0)
    rng_seed = r.integer(ik.get("rng_seed", 0), "goal.ik.rng_seed", 0)
    try:
        solver = IKSolver(robot, frame, IKConfig(restarts=restarts), checker=checker)
        rotation = pose.rotation if any(k in g for k in ROTATION_KEYS) else None
        res = solver.solve(pose.position, rotation, seed, np.random.default_rng(rng_seed))
    except ReftrajError as exc:
        where = "scene" if isinstance(exc, CollisionModelError) else "goal"  # e.g. base in contact
        key = f"goal.{exc.input}" if exc.input in g else where
        raise r.error(key, str(exc), exc.value) from None
    if not res.success:
        raise r.error(
            "goal",
            f"no collision-free joint goal puts frame {frame!r} at xyz = "
            f"{np.round(pose.position, 6).tolist()}: {res.message}",
            pose.position.tolist(),
        )
    return np.asarray(res.q, dtype=float)
