"""Symbolic forward kinematics of one frame (CasADi, from the Pinocchio model); its reach."""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from reftraj.errors import IKError

if TYPE_CHECKING:
    pass

FloatArray = NDArray[np.float64]

_REVOLUTE_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
_PRISMATIC_AXES = {"JointModelPX": 0, "JointModelPY": 1, "JointModelPZ": 2}
_REVOLUTE_UNALIGNED = "JointModelRevoluteUnaligned"
_PRISMATIC_UNALIGNED = "JointModelPrismaticUnaligned"


def _axis_rotation(axis: int, c: ca.SX, s: ca.SX) -> ca.SX:
    """Rotation about coordinate ``axis`` (0, 1, 2) with cosine ``c`` and sine ``s``."""
    r = ca.SX.eye(3)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _joint_transform(model: pin.Model, jid: int, qj: ca.SX) -> tuple[ca.SX | None, ca.SX | None]:
    """Rotation and translation of joint ``jid`` at coordinate ``qj`` (None: identity/zero)."""
    jm = model.joints[jid]
    kind = jm.shortname()
    if kind in _REVOLUTE_AXES:
        return _axis_rotation(_REVOLUTE_AXES[kind], ca.cos(qj), ca.sin(qj)), None
    if kind == _REVOLUTE_UNALIGNED:
        a = np.asarray(jm.extract().axis, dtype=float)
        if abs(float(np.linalg.norm(a)) - 1.0) > 1e-9:
            raise IKError(
                f"joint {model.names[jid]!r}: revolute axis {a.tolist()} is not a unit vector",
                input=model.names[jid],
                value=a.tolist(),
            )
        k = ca.DM(pin.skew(a))
        return ca.DM.eye(3) + ca.sin(qj) * k + (1 - ca.cos(qj)) * ca.mtimes(k, k), None
    if kind in _PRISMATIC_AXES:
        t = ca.SX.zeros(3, 1)
        t[_PRISMATIC_AXES[kind]] = qj
        return None, t
    if kind == _PRISMATIC_UNALIGNED:
        # as Pinocchio does: translation = axis * q, the axis taken as given
        return None, ca.DM(np.asarray(jm.extract().axis, dtype=float)) * qj
    raise IKError(
        f"joint {model.names[jid]!r} is a {kind}; inverse kinematics supports revolute "
        "(RX, RY, RZ, RevoluteUnaligned) and prismatic (PX, PY, PZ, PrismaticUnaligned) joints",
        input=model.names[jid],
        value=kind,
    )


def frame_pose_function(model: pin.Model, frame: str | int) -> ca.Function:
    """Symbolic forward kinematics of one frame, as a CasADi function.

    Built from ``model.jointPlacements``, ``model.parents``, the joint axes and the frame's
    ``parentJoint``/``placement`` (``pinocchio.casadi`` is not in the pip wheel). Only the joints
    that support the frame enter the expression.

    Args:
        model: a Pinocchio model with revolute and prismatic joints only.
        frame: frame name or index.

    Returns:
        ``casadi.Function`` ``fk(q) -> (p, R)``: q of shape (nq, 1), frame position p [m] of
        shape (3, 1) and rotation R of shape (3, 3), both in the world frame.

    Raises:
        IKError: unknown frame, or a joint type other than revolute/prismatic.
    """
    if isinstance(frame, str):
        if not model.existFrame(frame):
            raise IKError(
                f"frame {frame!r} is not in the model; frames are {[f.name for f in model.frames]}",
                input="frame",
                value=frame,
            )
        fid = int(model.getFrameId(frame))
    else:
        fid = int(frame)
        if not 0 <= fid < model.nframes:
            raise IKError(
                f"frame index {fid} out of range [0, {model.nframes})", input="frame", value=fid
            )
    q = ca.SX.sym("q", model.nq)
    f = model.frames[fid]
    rot: ca.SX = ca.SX.eye(3)
    pos: ca.SX = ca.SX.zeros(3, 1)
    for jid in list(model.supports[f.parentJoint])[1:]:  # universe first, skipped
        placement = model.jointPlacements[jid]
        jr, jt = _joint_transform(model, jid, q[model.idx_qs[jid]])
        pos = pos + ca.mtimes(rot, ca.DM(placement.translation))
        rot = ca.mtimes(rot, ca.DM(placement.rotation))
        if jt is not None:
            pos = pos + ca.mtimes(rot, jt)
        if jr is not None:
            rot = ca.mtimes(rot, jr)
    pos = pos + ca.mtimes(rot, ca.DM(f.placement.translation))
    rot = ca.mtimes(rot, ca.DM(f.placement.rotation))
    return ca.Function("fk", [q], [pos, rot], ["q"], ["p", "R"])


def reach_bound(
    model: pin.Model, fid: int, upper: FloatArray, lower: FloatArray
) -> tuple[FloatArray, float]:
    """(centre (3,), radius [m]): frame ``fid`` can never be farther than radius from centre.

    ``upper`` and ``lower`` are the joint position limits, shape (nq,) (the prismatic travels).

    The centre is the first supporting joint's origin when that joint is revolute (it never
    moves), else the world origin; the radius sums the lengths of the later offsets and the
    prismatic travels.
    """
    chain = list(model.supports[model.frames[fid].parentJoint])[1:]
    centre = np.zeros(3)
    radius = float(np.linalg.norm(model.frames[fid].placement.translation))
    for k, jid in enumerate(chain):
        t = np.asarray(model.jointPlacements[jid].translation, dtype=float)
        kind = model.joints[jid].shortname()
        prismatic = kind in _PRISMATIC_AXES or kind == _PRISMATIC_UNALIGNED
        if k == 0 and not prismatic:
            centre = t.copy()
        else:
            radius += float(np.linalg.norm(t))
        if prismatic:
            i = model.idx_qs[jid]
            length = 1.0
            if kind == _PRISMATIC_UNALIGNED:
                length = float(np.linalg.norm(model.joints[jid].extract().axis))
            radius += length * max(abs(float(lower[i])), abs(float(upper[i])))
    return centre, radius
