"""The robot's collision shapes as covering spheres, and their centres as CasADi expressions.

The optimizer needs distances that are smooth in the joint positions. A capsule (a segment
swept by a ball of radius ``r``) is covered by ``n`` balls centred on its segment, spaced ``s``
apart, each of radius ``sqrt(r^2 + s^2 / 4)``: every point of the capsule lies within ``r`` of a
segment point, and that point lies within ``s / 2`` of a centre along the axis, so it is within
``sqrt(r^2 + s^2/4)`` of that centre (in the caps, within ``r`` of an end centre). The cover is
conservative (it contains the capsule); ``n`` is the smallest count whose radius exceeds ``r`` by
at most ``inflation``. A sphere is its own cover. A convex hull (the UR5's and Panda's links), a
box or a cylinder is covered by several balls, each around an exact convex piece of it
(:func:`reftraj.optimize.cover.hull_cover`: conservative, and chosen by a documented rule to
reach little beyond the shape). Other robot shapes (triangle meshes) are not
expressed: :func:`fit_spheres` raises a :class:`~reftraj.errors.CollisionModelError` that names
them.

Sphere centres are affine in the pose of their parent joint, whose forward kinematics come from
:func:`reftraj.ik.frame_pose_function` (the pip wheel has no ``pinocchio.casadi``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from reftraj.errors import CollisionModelError, ConfigError
from reftraj.ik import frame_pose_function
from reftraj.optimize.cover import DEFAULT_MAX_BALLS, DEFAULT_TOLERANCE, hull_cover

__all__ = [
    "DEFAULT_INFLATION",
    "RobotSpheres",
    "fit_spheres",
    "sphere_centres_function",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

#: Default largest excess [m] of a covering ball's radius over its capsule's radius.
DEFAULT_INFLATION = 0.003


@dataclass(frozen=True)
class RobotSpheres:
    """Balls covering the robot's collision geometries.

    Attributes:
        geometry: index of the covered geometry in the robot's collision model, shape (S,).
        geometry_names: the names of the robot's collision geometries (indexed by ``geometry``).
        joint: parent joint of each ball (0: the fixed base), shape (S,).
        centres: centres in the parent joint's frame [m], shape (S, 3).
        radii: radii [m], shape (S,).
        enclosed: per robot geometry, whether it is a convex hull, box or cylinder (covered by
            balls around its pieces, :func:`~reftraj.optimize.cover.hull_cover`: looser than a
            capsule's or sphere's cover).
    """

    geometry: IntArray
    geometry_names: tuple[str, ...]
    joint: IntArray
    centres: FloatArray
    radii: FloatArray
    enclosed: tuple[bool, ...] = ()

    def __len__(self) -> int:
        return int(self.radii.shape[0])

    def of(self, geometry: int) -> IntArray:
        """Indices of the balls that cover robot geometry ``geometry``."""
        return np.flatnonzero(self.geometry == geometry)


def _capsule_count(radius: float, length: float, inflation: float) -> int:
    """Fewest balls covering a segment of ``length`` [m] within ``inflation``.

    The balls sit on the segment; their covering radius exceeds the capsule's ``radius`` by at
    most ``inflation`` [m] (module notes).
    """
    if length <= 0.0:
        return 1
    spacing = 2.0 * math.sqrt((radius + inflation) ** 2 - radius**2)
    return max(2, math.ceil(length / spacing - 1e-12) + 1)


def _segment_balls(
    a: FloatArray, b: FloatArray, radius: float, inflation: float
) -> tuple[FloatArray, FloatArray]:
    """Centres (n, 3) and radii (n,) of the balls covering the capsule ``a``-``b``, ``radius``."""
    length = float(np.linalg.norm(b - a))
    n = _capsule_count(radius, length, inflation)
    if n == 1:
        return (0.5 * (a + b))[None], np.array([radius + 0.5 * length])
    spacing = length / (n - 1)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return a + t * (b - a), np.full(n, math.sqrt(radius**2 + spacing**2 / 4.0))


def fit_spheres(
    geom_model: pin.GeometryModel,
    n_robot: int,
    inflation: float,
    *,
    tolerance: float = DEFAULT_TOLERANCE,
    max_balls: int = DEFAULT_MAX_BALLS,
) -> RobotSpheres:
    """Cover the first ``n_robot`` geometries of ``geom_model`` (the robot's) with balls.

    Args:
        geom_model: a collision model whose first ``n_robot`` objects are the robot's (as in
            :attr:`reftraj.collision.CollisionChecker.geom_model`).
        n_robot: number of robot geometries.
        inflation: largest excess [m] of a ball's radius over its capsule's radius, > 0.
        tolerance: a convex hull's, box's or cylinder's cover stops refining once no ball
            reaches farther than this [m] beyond it (:func:`~reftraj.optimize.cover.hull_cover`).
        max_balls: most balls per convex hull, box or cylinder.

    Raises:
        ConfigError: ``inflation`` not > 0.
        CollisionModelError: a robot geometry is neither a capsule nor a sphere (names it).
    """
    if not (math.isfinite(inflation) and inflation > 0.0):
        raise ConfigError(
            f"inflation must be > 0 [m], got {inflation}", input="inflation", value=inflation
        )
    geo: list[int] = []
    joints: list[int] = []
    centres: list[FloatArray] = []
    radii: list[float] = []
    names = tuple(geom_model.geometryObjects[i].name for i in range(n_robot))
    enclosed = [False] * n_robot
    for i in range(n_robot):
        obj = geom_model.geometryObjects[i]
        shape = obj.geometry
        swept = float(shape.getSweptSphereRadius())
        rot = np.asarray(obj.placement.rotation, dtype=float)
        pos = np.asarray(obj.placement.translation, dtype=float)
        if isinstance(shape, coal.Capsule):
            r, half = float(shape.radius) + swept, float(shape.halfLength)
            ends = np.array([[0.0, 0.0, -half], [0.0, 0.0, half]])
            local, rad = _segment_balls(ends[0], ends[1], r, inflation)
        elif isinstance(shape, coal.Sphere):
            local = np.zeros((1, 3))
            rad = np.array([float(shape.radius) + swept])
        elif isinstance(shape, coal.ConvexBase | coal.Box | coal.Cylinder):
            enclosed[i] = True
            local, rad = hull_cover(shape, tolerance, max_balls)
            rad = rad + swept
        else:
            raise CollisionModelError(
                f"robot collision geometry {obj.name!r} is a {type(shape).__name__}; the "
                "optimizer covers capsules, spheres, boxes, cylinders and convex hulls only "
                "(model the link with capsules)",
                input=obj.name,
                value=type(shape).__name__,
            )
        for c, rr in zip(local @ rot.T + pos, rad, strict=True):
            geo.append(i)
            joints.append(int(obj.parentJoint))
            centres.append(c)
            radii.append(rr)
    return RobotSpheres(
        np.asarray(geo, dtype=np.intp),
        names,
        np.asarray(joints, dtype=np.intp),
        np.asarray(centres, dtype=float).reshape(-1, 3),
        np.asarray(radii, dtype=float),
        tuple(enclosed),
    )


def _joint_frame(model: pin.Model, joint: int) -> int:
    for fid, f in enumerate(model.frames):
        if f.type == pin.FrameType.JOINT and int(f.parentJoint) == joint:
            return fid
    raise CollisionModelError(  # pragma: no cover - Pinocchio adds a frame per joint
        f"joint {model.names[joint]!r} has no joint frame", input=model.names[joint]
    )


def sphere_centres_function(model: pin.Model, spheres: RobotSpheres) -> ca.Function:
    """Symbolic ``centres(q) -> C``: the balls' centres in the world frame [m].

    ``C`` of shape (3, S) for joint positions ``q`` [rad] of shape (nq, 1); built once per
    robot.
    """
    q = ca.SX.sym("q", model.nq)
    poses: dict[int, tuple[ca.SX, ca.SX]] = {}
    cols = []
    for s in range(len(spheres)):
        j = int(spheres.joint[s])
        c = ca.DM(spheres.centres[s])
        if j == 0:
            cols.append(ca.SX(c))
            continue
        if j not in poses:
            p, r = frame_pose_function(model, _joint_frame(model, j))(q)
            poses[j] = (p, r)
        p, r = poses[j]
        cols.append(p + ca.mtimes(r, c))
    return ca.Function("centres", [q], [ca.horzcat(*cols)], ["q"], ["C"])
