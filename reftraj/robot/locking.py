"""Model surgery shared by loading and the derived robots: locking joints, applying an SRDF."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import pinocchio as pin

from reftraj.errors import RobotError
from reftraj.limits import Limits, finite_float, shown
from reftraj.robot.urdf import _read_xml

__all__: list[str] = []


def lock_joints(
    model: pin.Model,
    cm: pin.GeometryModel,
    vm: pin.GeometryModel,
    locked: Mapping[str, float],
    where: str,
    limits: Limits | None = None,
) -> tuple[pin.Model, pin.GeometryModel, pin.GeometryModel]:
    """The model with ``locked`` joints fixed at their values [rad or m], and its geometry.

    Args:
        model: the model (not changed).
        cm: its collision geometry (not changed).
        vm: its visual geometry (not changed).
        locked: joint name -> position; each within the joint's range.
        where: the model's source, for messages (``"URDF x.urdf"``).
        limits: the range each locked value must lie in; default the model's position limits.

    Returns:
        The reduced model and geometry models. Collision pairs whose two geometries end up on
        the same joint are removed: their relative pose is now fixed, so checking them says
        nothing (touching, they would collide in every configuration).

    Raises:
        RobotError: an unknown joint, a joint with more than one coordinate, a value that is not
            a finite number within the range.
    """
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
    reduced, (rcm, rvm) = pin.buildReducedModel(model, [cm, vm], ids, q)
    objs = rcm.geometryObjects
    for cp in list(rcm.collisionPairs):
        if objs[cp.first].parentJoint == objs[cp.second].parentJoint:
            rcm.removeCollisionPair(cp)
    return reduced, rcm, rvm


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
