"""Reach bounds: how far each joint can move each robot geometry (the certificate's step 1)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import coal
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

if TYPE_CHECKING:
    from reftraj.robot import Robot

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

_REVOLUTE_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
_PRISMATIC_AXES = {"JointModelPX": 0, "JointModelPY": 1, "JointModelPZ": 2}


def hull_points(obj: pin.GeometryObject) -> tuple[FloatArray, float]:
    """Points and a radius [m] whose grown convex hull contains the geometry.

    Points (in the parent joint's frame, shape (P, 3)) and a radius [m] such that the
    geometry lies in their convex hull grown by the radius: capsule ends, sphere centre, or
    the corners of the shape's local bounding box.
    """
    shape = obj.geometry
    swept = float(shape.getSweptSphereRadius())
    if isinstance(shape, coal.Capsule):
        h = float(shape.halfLength)
        local = np.array([[0.0, 0.0, -h], [0.0, 0.0, h]])
        radius = float(shape.radius) + swept
    elif isinstance(shape, coal.Sphere):
        local = np.zeros((1, 3))
        radius = float(shape.radius) + swept
    else:
        shape.computeLocalAABB()
        lo = np.asarray(shape.aabb_local.min_, dtype=float)
        hi = np.asarray(shape.aabb_local.max_, dtype=float)
        local = np.array([[(lo, hi)[(c >> i) & 1][i] for i in range(3)] for c in range(8)])
        radius = swept
    rot = np.asarray(obj.placement.rotation)
    return local @ rot.T + np.asarray(obj.placement.translation), radius


def chain_mask(model: pin.Model, joint: int) -> BoolArray:
    """Mask over the configuration indices, shape (nq,): ``joint`` and its ancestors."""
    mask = np.zeros(model.nq, dtype=bool)
    while joint > 0:
        jm = model.joints[joint]
        mask[jm.idx_q : jm.idx_q + jm.nq] = True
        joint = model.parents[joint]
    return mask


def joint_reach(
    robot: Robot, gm: pin.GeometryModel, n_robot: int
) -> tuple[FloatArray | None, str | None]:
    """``R[j, g]`` [m] (step 1 in :mod:`reftraj.collision.certify`), shape (nq, n_robot).

    For the first ``n_robot`` geometries of ``gm`` (the robot's); None and the reason when a
    joint is not a one-dof revolute or prismatic one (or a prismatic joint has an infinite
    limit).
    """
    model = robot.model
    lower = np.asarray(robot.limits.lower, dtype=float)
    upper = np.asarray(robot.limits.upper, dtype=float)
    axis: dict[int, FloatArray] = {}
    prismatic: dict[int, float] = {}  # joint -> largest |q| [m]
    for j in range(1, model.njoints):
        jm = model.joints[j]
        name = jm.shortname()
        if jm.nq == 1 and jm.nv == 1 and name in _REVOLUTE_AXES:
            axis[j] = np.eye(3)[_REVOLUTE_AXES[name]]
        elif jm.nq == 1 and jm.nv == 1 and name == "JointModelRevoluteUnaligned":
            a = np.asarray(jm.extract().axis, dtype=float)
            axis[j] = a / np.linalg.norm(a)
        elif (
            jm.nq == 1
            and jm.nv == 1
            and (name in _PRISMATIC_AXES or name == "JointModelPrismaticUnaligned")
        ):
            reach = max(abs(lower[jm.idx_q]), abs(upper[jm.idx_q]))
            if not np.isfinite(reach):
                return None, f"prismatic joint {model.names[j]!r} has an infinite position limit"
            prismatic[j] = float(reach)
        else:
            return None, (
                f"joint {model.names[j]!r} is a {name} (nq={jm.nq}); the continuous collision "
                "checks support one-dof revolute and prismatic joints only"
            )
    reach = np.zeros((model.nq, n_robot))
    for g in range(n_robot):
        obj = gm.geometryObjects[g]
        i = int(obj.parentJoint)
        if i == 0:
            continue  # fixed: never moves
        pts, radius = hull_points(obj)
        dist = float(np.linalg.norm(pts, axis=1).max()) + radius  # >= |p - o_i| for p in g
        if i in axis:
            a = axis[i]
            perp = pts - np.outer(pts @ a, a)
            reach[model.joints[i].idx_q, g] = float(np.linalg.norm(perp, axis=1).max()) + radius
        else:
            reach[model.joints[i].idx_q, g] = 1.0
        child, j = i, int(model.parents[i])
        while j > 0:
            t = np.asarray(model.jointPlacements[child].translation, dtype=float)
            slide = prismatic.get(child, 0.0)
            if j in axis:
                a = axis[j]
                perp_t = float(np.linalg.norm(t - (t @ a) * a))
                reach[model.joints[j].idx_q, g] = perp_t + slide + dist
            else:
                reach[model.joints[j].idx_q, g] = 1.0
            dist += float(np.linalg.norm(t)) + slide  # now >= |p - o_j|
            child, j = j, int(model.parents[j])
    reach.setflags(write=False)
    return reach, None


def pair_reach(
    model: pin.Model,
    gm: pin.GeometryModel,
    reach: FloatArray,
    pairs: list[tuple[int, int]],
    n_robot: int,
) -> FloatArray:
    """``P[j, p]`` [m]: per pair, how much joint ``j`` can move the pair's geometries apart.

    Robot-vs-obstacle pair ``(a, b)`` (``b >= n_robot``): ``R[:, a]``; self pair: ``R[:, a] +
    R[:, b]`` over the joints below the two geometries' deepest common ancestor (the joints
    above move both rigidly). Shape (nq, n_pairs).
    """
    out = np.zeros((model.nq, len(pairs)))
    chains = [chain_mask(model, gm.geometryObjects[g].parentJoint) for g in range(n_robot)]
    for p, (a, b) in enumerate(pairs):
        if b >= n_robot:  # robot vs obstacle
            out[:, p] = reach[:, a]
            continue
        below_common = ~(chains[a] & chains[b])  # joints moving the two apart
        out[:, p] = (reach[:, a] + reach[:, b]) * below_common
    return out
