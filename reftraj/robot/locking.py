"""Model surgery shared by loading and the derived robots: locking joints, applying an SRDF."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from reftraj.errors import RobotError
from reftraj.limits import Limits, finite_float, shown
from reftraj.robot.urdf import _read_xml

__all__: list[str] = []


#: Which joints to lock and the configuration holding their values (see :func:`lock_plan`).
LockPlan = tuple[list[int], np.ndarray]


def lock_plan(
    model: pin.Model, locked: Mapping[str, float], where: str, limits: Limits | None = None
) -> LockPlan:
    """The joint ids to lock in ``model`` and a configuration holding their values.

    Args:
        model: the model.
        locked: joint name -> position [rad or m]; each within the joint's range.
        where: the model's source, for messages (``"URDF x.urdf"``).
        limits: the range each locked value must lie in; default the model's position limits.

    Raises:
        RobotError: an unknown joint, a joint with more than one coordinate, a value that is not
            a finite number within the range, or locking every joint.
    """
    if not isinstance(locked, Mapping):
        raise RobotError(
            f"locked joints must map joint names to positions, got {type(locked).__name__}",
            input="locked_joints",
            value=locked,
        )
    q = pin.neutral(model)
    ids = []
    for jname, val in locked.items():
        if not isinstance(jname, str) or not model.existJointName(jname):
            raise RobotError(
                f"locked joint {jname!r} is not in the model; joints are {list(model.names[1:])}",
                input="locked_joints",
                value=jname,
            )
        jid = model.getJointId(jname)
        joint = model.joints[jid]
        if joint.nq != 1 or joint.nv != 1:
            raise RobotError(
                f"locked joint {jname!r} has {joint.nq} position coordinates; only revolute "
                "and prismatic joints can be locked",
                input="locked_joints",
                value=jname,
            )
        k = model.idx_qs[jid]
        if limits is not None and jname in limits.names:
            i = limits.names.index(jname)
            lo, hi = float(limits.lower[i]), float(limits.upper[i])
        else:
            lo, hi = float(model.lowerPositionLimit[k]), float(model.upperPositionLimit[k])
        x = finite_float(val)
        if x is None or not lo <= x <= hi:
            raise RobotError(
                f"locked joint {jname!r} = {shown(val)} must be a finite number within the "
                f"joint's range [{lo:.6g}, {hi:.6g}] [rad or m] ({where})",
                input="locked_joints",
                value=val,
            )
        q[k] = x
        ids.append(jid)
    if len(ids) >= model.njoints - 1:
        raise RobotError(
            f"locked joints {list(locked)} would leave no movable joint ({where})",
            input="locked_joints",
            value=list(locked),
        )
    return ids, q


def lock_joints(
    model: pin.Model, cm: pin.GeometryModel, plan: LockPlan, where: str
) -> tuple[pin.Model, pin.GeometryModel]:
    """The model with the joints of ``plan`` (:func:`lock_plan`) fixed, and its collision model.

    Collision pairs whose two geometries end up on the same joint are removed: their relative
    pose is now fixed, so checking them says nothing (touching, they would collide in every
    configuration). ``model`` and ``cm`` are not changed.

    Raises:
        RobotError: Pinocchio refuses (e.g. a joint that shares its name with a link).
    """
    ids, q = plan
    try:
        reduced, (rcm,) = pin.buildReducedModel(model, [cm], ids, q)
    except (ValueError, RuntimeError) as exc:
        names = [model.names[j] for j in ids]
        raise RobotError(
            f"locked joints {names} could not be locked ({where}): {exc}",
            input="locked_joints",
            value=names,
        ) from exc
    objs = rcm.geometryObjects
    for cp in list(rcm.collisionPairs):
        if objs[cp.first].parentJoint == objs[cp.second].parentJoint:
            rcm.removeCollisionPair(cp)
    return reduced, rcm


def lock_geometry(model: pin.Model, gm: pin.GeometryModel, plan: LockPlan) -> pin.GeometryModel:
    """``gm`` (a geometry model of ``model``) placed on the model with ``plan``'s joints fixed."""
    ids, q = plan
    return pin.buildReducedModel(model, [gm], ids, q)[1][0]


def apply_srdf(
    path: Path, model: pin.Model, cm: pin.GeometryModel, links: list[str]
) -> frozenset[tuple[str, str]]:
    """Remove the SRDF's ``disable_collisions`` pairs from ``cm``.

    Every pair must name two links of the URDF (``links``): a pair naming another link is
    a typo or an SRDF written for another robot, which MoveIt only warns about and skips,
    leaving the pair checked; here it is an error naming the pairs and the valid links.
    """
    root = _read_xml(path, "SRDF")
    pairs = set()
    unknown = []
    valid = set(links)
    for el in root.iter("disable_collisions"):
        a, b = el.get("link1"), el.get("link2")
        if not a or not b:
            raise RobotError(
                f"SRDF {path}: <disable_collisions> needs link1 and link2 attributes, got "
                f"{el.attrib}",
                input=str(path),
            )
        if a not in valid or b not in valid:
            unknown.append((a, b))
        pairs.add((min(a, b), max(a, b)))
    if unknown:
        raise RobotError(
            f"SRDF {path}: <disable_collisions> pairs {unknown} name links the URDF lacks; "
            f"its links are {sorted(valid)}",
            input=str(path),
            value=unknown,
        )
    try:
        pin.removeCollisionPairs(model, cm, str(path), False)
    except (ValueError, RuntimeError) as exc:
        raise RobotError(f"SRDF {path} could not be applied: {exc}", input=str(path)) from exc
    return frozenset(pairs)
