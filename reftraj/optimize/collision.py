"""Smooth distance constraints between the robot's covering balls and the scene's primitives.

Every pair the task's :class:`~reftraj.collision.CollisionChecker` checks becomes ball pairs
(its model's collision pairs: the task's ``allowed_collisions`` are not among them, so an
allowed pair, a table under the base or a link resting on it, is never constrained):
a self pair of two robot geometries gives every pair of their balls
(``|c_a - c_b| - r_a - r_b``), a robot-obstacle pair gives each ball of the geometry against the
obstacle (``sdf(c) - r``). The obstacles' signed distances are exact or lower bounds:

* box (half sides ``h``, ``u = |x_local| - h``): ``|max(u, 0)| + min(max_i u_i, 0)``, the exact
  signed distance, C1 wherever it is positive (the feasible side of every constraint);
* sphere: ``|x - p| - r``; capsule: the distance to its segment minus ``r``; cylinder: the box
  formula in (radial, axial) coordinates.

Norms are smoothed as ``sqrt(|x|^2 + e^2) - e`` (at most ``e`` below the norm: conservative)
so that their derivatives exist at zero. Meshes and other shapes cannot be expressed:
:func:`scene_primitives` raises a :class:`~reftraj.errors.CollisionModelError` naming them.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from reftraj.errors import CollisionModelError
from reftraj.optimize.kinematics import RobotSpheres

__all__ = [
    "BallPairs",
    "Primitive",
    "ball_pairs",
    "pair_distances",
    "scene_primitives",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

_EPS = 1e-5  # [m] smoothing of the norms (conservative: at most this much below the norm)


@dataclass(frozen=True)
class Primitive:
    """One obstacle in a form the optimizer can express.

    Attributes:
        name: the obstacle's name (as the checker names it, ``scene/<name>``).
        kind: ``"box"``, ``"sphere"``, ``"capsule"`` or ``"cylinder"``.
        rotation: world rotation of the obstacle frame, shape (3, 3).
        position: world position of its centre [m], shape (3,).
        size: box: half sides (3,); sphere: (radius,); capsule, cylinder: (radius, half length).
    """

    name: str
    kind: str
    rotation: FloatArray
    position: FloatArray
    size: FloatArray

    def sdf(self, c: ca.SX) -> ca.SX:
        """Signed distances (or lower bounds) [m] of points ``c`` (3, m) to the obstacle, (1, m)."""
        x = ca.mtimes(ca.DM(self.rotation.T), c - ca.repmat(ca.DM(self.position), 1, c.shape[1]))
        return _local_sdf(self.family, x, self.sizes)

    @property
    def family(self) -> str:
        """The formula: ``"box"``, ``"capsule"`` or ``"cylinder"``.

        A sphere is a capsule of length 0.
        """
        return "capsule" if self.kind == "sphere" else self.kind

    @property
    def sizes(self) -> FloatArray:
        """The sizes as three numbers: box half sides; capsule/cylinder radius, half length, 0."""
        size = np.zeros(3)
        size[: self.size.shape[0]] = self.size
        return size


def _norms(x: ca.SX) -> ca.SX:
    """Smoothed norms of the columns of ``x`` (k, m): ``sqrt(|x|^2 + e^2) - e``, (1, m)."""
    return ca.sqrt(ca.sum1(x**2) + _EPS**2) - _EPS


def _local_sdf(family: str, x: ca.SX, size: FloatArray) -> ca.SX:
    """Signed distances of points ``x`` (3, m) in the obstacle's frame, (1, m).

    ``size`` as :attr:`Primitive.sizes`.
    """
    if family == "capsule":
        z = ca.fmin(ca.fmax(x[2, :], -size[1]), size[1])
        return _norms(ca.vertcat(x[0, :], x[1, :], x[2, :] - z)) - size[0]
    if family == "cylinder":
        radial = _norms(x[:2, :])
        u = ca.vertcat(radial - size[0], ca.fabs(x[2, :]) - size[1])
        inside = ca.fmax(u[0, :], u[1, :])
    else:
        u = ca.fabs(x) - ca.repmat(ca.DM(size), 1, x.shape[1])
        inside = ca.fmax(ca.fmax(u[0, :], u[1, :]), u[2, :])
    return _norms(ca.fmax(u, 0)) + ca.fmin(inside, 0)


def scene_primitives(geom_model: pin.GeometryModel, n_robot: int) -> list[Primitive]:
    """The obstacles of ``geom_model`` (the objects after the first ``n_robot``) as primitives.

    Raises:
        CollisionModelError: an obstacle is a mesh, convex hull or another shape the optimizer
            cannot express (names it and its type).
    """
    out = []
    for i in range(n_robot, geom_model.ngeoms):
        obj = geom_model.geometryObjects[i]
        g = obj.geometry
        rot = np.asarray(obj.placement.rotation, dtype=float).copy()
        pos = np.asarray(obj.placement.translation, dtype=float).copy()
        swept = float(g.getSweptSphereRadius())
        if isinstance(g, coal.Box) and swept == 0.0:
            out.append(Primitive(obj.name, "box", rot, pos, np.asarray(g.halfSide, dtype=float)))
        elif isinstance(g, coal.Sphere):
            out.append(Primitive(obj.name, "sphere", rot, pos, np.array([g.radius + swept])))
        elif isinstance(g, coal.Capsule):
            size = np.array([g.radius + swept, g.halfLength])
            out.append(Primitive(obj.name, "capsule", rot, pos, size))
        elif isinstance(g, coal.Cylinder) and swept == 0.0:
            out.append(
                Primitive(obj.name, "cylinder", rot, pos, np.array([g.radius, g.halfLength]))
            )
        else:
            raise CollisionModelError(
                f"obstacle {obj.name!r} is a {type(g).__name__}; the optimizer expresses "
                "boxes, spheres, capsules and cylinders only (replace it by primitives)",
                input=obj.name,
                value=type(g).__name__,
            )
    return out


_INDEX_FIELDS = ("self_a", "self_b", "scene_ball", "scene_obstacle")


@dataclass(frozen=True)
class BallPairs:
    """The ball pairs the optimizer keeps apart, in two groups.

    Attributes:
        self_a, self_b: ball indices of the self pairs, shape (Ps,).
        scene_ball, scene_obstacle: ball index and primitive index of the scene pairs (Po,).
        margin, self_margin: the checker's margins [m] of the two groups.
    """

    self_a: IntArray
    self_b: IntArray
    scene_ball: IntArray
    scene_obstacle: IntArray
    margin: float
    self_margin: float

    def __len__(self) -> int:
        return int(self.self_a.shape[0] + self.scene_ball.shape[0])

    def offset(self, k: int) -> BallPairs:
        """The same pairs with every ball index moved by ``k`` (balls of stacked configurations)."""
        return BallPairs(
            self.self_a + k, self.self_b + k, self.scene_ball + k, self.scene_obstacle,
            self.margin, self.self_margin,
        )  # fmt: skip

    @staticmethod
    def join(parts: list[BallPairs]) -> BallPairs:
        """All the pairs of ``parts`` (same margins), in order."""
        a, b, c, d = (np.concatenate([getattr(x, f) for x in parts]) for f in _INDEX_FIELDS)
        return BallPairs(a, b, c, d, parts[0].margin, parts[0].self_margin)


def ball_pairs(
    geom_model: pin.GeometryModel,
    n_robot: int,
    spheres: RobotSpheres,
    margin: float,
    self_margin: float,
) -> BallPairs:
    """Expand the checker's geometry pairs into ball pairs (see the module notes)."""
    sa: list[int] = []
    sb: list[int] = []
    ob: list[int] = []
    oo: list[int] = []
    for cp in geom_model.collisionPairs:
        a, b = int(cp.first), int(cp.second)
        if b < n_robot:
            for i in spheres.of(a):
                for j in spheres.of(b):
                    sa.append(int(i))
                    sb.append(int(j))
        else:
            for i in spheres.of(a):
                ob.append(int(i))
                oo.append(b - n_robot)
    a_, b_, c_, d_ = (np.asarray(x, dtype=np.intp) for x in (sa, sb, ob, oo))
    return BallPairs(a_, b_, c_, d_, float(margin), float(self_margin))


def pair_distances(
    centres: ca.SX, radii: FloatArray, prims: list[Primitive], pairs: BallPairs
) -> ca.SX:
    """Clearances [m] of ball pairs minus their margins, self pairs then scene pairs.

    The pairs' ball indices are columns of ``centres`` (3, C), whose radii are ``radii`` (C,):
    the balls of one configuration (``C = S``) or of several stacked side by side. ``>= 0``
    means apart by the margin. Built column-wise (one expression per obstacle, not per pair).
    """
    out = []
    if pairs.self_a.size:
        d = _norms(centres[:, pairs.self_a.tolist()] - centres[:, pairs.self_b.tolist()])
        rr = radii[pairs.self_a] + radii[pairs.self_b] + pairs.self_margin
        out.append(d.T - ca.DM(rr))
    order: list[IntArray] = []
    for o in np.unique(pairs.scene_obstacle):
        k = np.flatnonzero(pairs.scene_obstacle == o)
        balls = pairs.scene_ball[k]
        sdf = prims[int(o)].sdf(centres[:, balls.tolist()]).T
        out.append(sdf - ca.DM(radii[balls] + pairs.margin))
        order.append(k)
    if not out:
        return ca.SX(0, 1)
    ns = pairs.self_a.size
    perm = np.arange(ns)
    if order:  # back to the order of the pairs
        perm = np.concatenate([perm, ns + np.argsort(np.concatenate(order))])
    return ca.vertcat(*out)[perm.tolist()]
