"""The checker's geometry model: the robot's geometries, the obstacles and the checked pairs.

:func:`build_pair_model` merges the robot's collision model and a scene into one Pinocchio
``GeometryModel`` (robot geometries first, then the obstacles as ``scene/<name>``) holding the
pairs every query checks: the robot's self pairs left after its SRDF and every moving robot
geometry against every obstacle, less the allowed pairs (:mod:`reftraj.collision.allowed`).
Geometries attached to the fixed base never move, so their obstacle pairs are checked here,
once (:func:`check_fixed_base`), and left out.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from reftraj.collision.allowed import AllowedPairs, resolve_allowed
from reftraj.errors import CollisionModelError

if TYPE_CHECKING:
    from reftraj.robot import Robot
    from reftraj.scene import Scene

__all__ = ["PairModel", "build_pair_model", "check_fixed_base", "new_geom_data"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class PairModel:
    """The merged geometry model and its checked pairs.

    Attributes:
        geom_model: robot geometries (indices ``0 .. n_robot - 1``), then the obstacles in
            scene order, with exactly the checked pairs as its collision pairs.
        n_robot: number of robot geometries.
        pairs: the checked pairs as geometry indices, robot geometry first.
        pair_names: per pair, the two geometry names (obstacles by their scene name).
        pair_kinds: per pair, ``"self"`` (robot-robot) or ``"scene"`` (robot-obstacle).
        allowed: the allowed pairs, by name and by index.
    """

    geom_model: pin.GeometryModel
    n_robot: int
    pairs: tuple[tuple[int, int], ...]
    pair_names: tuple[tuple[str, str], ...]
    pair_kinds: tuple[str, ...]
    allowed: AllowedPairs


def build_pair_model(
    robot: Robot, scene: Scene | None, allowed: Sequence[tuple[str, str]]
) -> PairModel:
    """Merge the robot and the scene, resolve the allowed pairs, check the fixed base.

    Raises:
        ConfigError: an invalid allowed pair (:func:`~reftraj.collision.allowed.resolve_allowed`).
        CollisionModelError: a fixed-base geometry collides with an obstacle, the pair not
            allowed.
    """
    model = robot.model
    gm = robot.collision_model.copy()
    n_robot = gm.ngeoms
    self_pairs = [(int(p.first), int(p.second)) for p in gm.collisionPairs]
    # read everything from the robot's geometries before adding obstacles: the objects the
    # bindings hand out refer into the vector that adding reallocates
    robot_geoms = gm.geometryObjects
    names = [str(g.name) for g in robot_geoms]
    links = [str(model.frames[g.parentFrame].name) for g in robot_geoms]
    moving = [i for i, g in enumerate(robot_geoms) if g.parentJoint != 0]
    fixed = [i for i, g in enumerate(robot_geoms) if g.parentJoint == 0]
    gm.removeAllCollisionPairs()
    obstacle_names: list[str] = []
    for obs in scene if scene is not None else ():
        obj = pin.GeometryObject(f"scene/{obs.name}", 0, 0, obs.pose.to_se3(), obs.shape.to_coal())
        gm.addGeometryObject(obj)
        obstacle_names.append(obs.name)
    names += obstacle_names
    ok = resolve_allowed(allowed, links, names[:n_robot], obstacle_names)
    obstacles = range(n_robot, n_robot + len(obstacle_names))
    check_fixed_base(gm, fixed, obstacles, names, links, ok)
    pairs = [(a, b) for a, b in self_pairs if not ok.allows(a, b)]
    pairs += [(i, j) for i in moving for j in obstacles if not ok.allows(i, j)]
    for a, b in pairs:
        gm.addCollisionPair(pin.CollisionPair(a, b))
    return PairModel(
        gm,
        n_robot,
        tuple(pairs),
        tuple((names[a], names[b]) for a, b in pairs),
        tuple("self" if b < n_robot else "scene" for _, b in pairs),
        ok,
    )


def check_fixed_base(
    gm: pin.GeometryModel,
    fixed: Sequence[int],
    obstacles: Sequence[int],
    names: Sequence[str],
    links: Sequence[str],
    allowed: AllowedPairs,
) -> None:
    """Raise CollisionModelError when a fixed-base geometry touches an obstacle (not allowed)."""
    for i in fixed:
        gi = gm.geometryObjects[i]
        for j in obstacles:
            if allowed.allows(i, j):
                continue
            gj = gm.geometryObjects[j]
            req, res = coal.CollisionRequest(), coal.CollisionResult()
            if coal.collide(gi.geometry, gi.placement, gj.geometry, gj.placement, req, res):
                raise CollisionModelError(
                    f"the robot's fixed base geometry {names[i]!r} (link {links[i]!r}) collides "
                    f"with obstacle {names[j]!r}; move the obstacle or the robot, or allow the "
                    f"pair: allowed=[({links[i]!r}, {names[j]!r})]",
                    input=names[j],
                )


def new_geom_data(robot: Robot, gm: pin.GeometryModel, margins: FloatArray) -> pin.GeometryData:
    """Geometry data with the pair margins [m] set and placements computed.

    Geometry data of ``gm`` with the pair margins (shape (n_pairs,)) set and placements
    computed (at the middle of the joint ranges): a broad phase built on uninitialised
    placements can fail.
    """
    gd = pin.GeometryData(gm)
    for req, m in zip(gd.collisionRequests, margins, strict=True):
        req.security_margin = float(m)
        # Coal 3.0's GJK-only path (Pinocchio's default enable_contact=False) misses some
        # deep capsule-box penetrations (tests/test_collision.py); GJK+EPA does not.
        req.enable_contact = True
    lim = robot.limits
    q_mid = 0.5 * (lim.lower + lim.upper)
    pin.updateGeometryPlacements(robot.model, robot.model.createData(), gm, gd, q_mid)
    return gd
