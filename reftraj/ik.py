"""Inverse kinematics for Cartesian goals: CasADi/IPOPT with a damped-least-squares polish.

:class:`IKSolver` finds joint positions that put a frame of a robot (default: its tcp frame) at
a target position, optionally with a target rotation, inside the joint position limits and,
given a :class:`~reftraj.collision.CollisionChecker`, out of collision.

How a solve proceeds:

1. **IPOPT** (through CasADi's ``nlpsol``) minimises, over q inside
   ``[lower + joint_margin, upper - joint_margin]``::

       ||p(q) - p*||^2  +  w_o^2 * (3 - trace(R*^T R(q)))  +  regularization * ||q - q_ref||^2

   where ``3 - trace(R*^T R) = 2 (1 - cos theta) ~ theta^2`` for the rotation error angle theta,
   ``w_o = orientation_weight`` when a target rotation is given and 0 otherwise, and ``q_ref``
   is the attempt's seed. The problem is built once per solver (symbolic forward kinematics
   from the Pinocchio model, see :func:`frame_pose_function`), with the target, the seed and
   ``w_o`` as parameters, so a solve only calls the compiled NLP.
2. **Damped least squares** (Levenberg-Marquardt on Pinocchio's ``computeFrameJacobian`` in
   ``LOCAL_WORLD_ALIGNED``, steps clipped to the same box) always follows, without the
   regularization term: it removes the small bias the regularization leaves in IPOPT's answer
   (final polish), and it is the fallback that carries the solve when IPOPT stops without
   success (iteration limit, restoration failure) or returns a non-finite point, in which case
   it starts from the better of IPOPT's point and the seed.
3. The result is accepted when the position error is at most ``position_tolerance``, the
   rotation error (if a rotation was given) at most ``orientation_tolerance``, and, with a
   checker and ``collision_free``, the configuration is collision-free. Otherwise up to
   ``restarts`` more attempts run from random seeds (see :meth:`IKSolver.solve`).

Targets the arm cannot reach give ``IKResult.success == False`` with a message; only invalid
input (wrong shapes, NaN, a seed outside the limits, a non-rotation matrix) raises
:class:`~reftraj.errors.IKError`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError, IKError

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.robot import Robot

__all__ = ["IKConfig", "IKResult", "IKSolver", "frame_pose_function"]

FloatArray = NDArray[np.float64]

_REVOLUTE_AXES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
_PRISMATIC_AXES = {"JointModelPX": 0, "JointModelPY": 1, "JointModelPZ": 2}
_REVOLUTE_UNALIGNED = "JointModelRevoluteUnaligned"
_PRISMATIC_UNALIGNED = "JointModelPrismaticUnaligned"

#: Error reduction at which the damped-least-squares polish stops: it aims this factor below
#: the acceptance tolerances.
_POLISH_FACTOR = 1e-2
#: Maximum number of damped-least-squares iterations after IPOPT (polish / fallback).
_POLISH_ITERATIONS = 50


# ---------------------------------------------------------------------------------- config
@dataclass(frozen=True)
class IKConfig:
    """Settings of :class:`IKSolver`.

    Attributes:
        position_tolerance: a solution is accepted when ``||p(q) - p*|| <= position_tolerance``
            [m], > 0. Default 1e-4 m (0.1 mm).
        orientation_weight: weight [m/rad] of the rotation error angle against the position
            error in the objective, when a target rotation is given (0.1: 1 rad of rotation
            error costs as much as 0.1 m of position error), > 0.
        orientation_tolerance: largest accepted rotation error angle [rad] when a target rotation
            is given, > 0. Default 1e-3 rad.
        joint_margin: solutions stay this far inside the position limits [rad or m], >= 0 and
            less than half of every joint's range. Default 1e-3.
        regularization: weight [m^2/rad^2] of ``||q - q_seed||^2`` in IPOPT's objective, >= 0;
            it selects the solution nearest the seed among equally good ones. Its small bias is
            removed by the damped-least-squares polish. Default 1e-3.
        max_iterations: IPOPT iteration limit per attempt, >= 1. Default 100.
        collision_free: reject solutions in collision. Only effective when the solver has a
            checker. Default True.
        restarts: additional attempts from random seeds (drawn from the ``rng`` given to
            :meth:`IKSolver.solve`) when the seed's attempt fails or collides, >= 0. Default 5.

    Raises:
        ConfigError: a value out of range; the message names it.
    """

    position_tolerance: float = 1e-4
    orientation_weight: float = 0.1
    orientation_tolerance: float = 1e-3
    joint_margin: float = 1e-3
    regularization: float = 1e-3
    max_iterations: int = 100
    collision_free: bool = True
    restarts: int = 5

    def __post_init__(self) -> None:
        positive = ("position_tolerance", "orientation_tolerance", "orientation_weight")
        nonneg = ("joint_margin", "regularization")
        for name in positive + nonneg:
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int | float):
                raise ConfigError(
                    f"IKConfig.{name} must be a number, got {val!r}", input=name, value=val
                )
            ok = math.isfinite(val) and (val > 0 if name in positive else val >= 0)
            if not ok:
                bound = "> 0" if name in positive else ">= 0"
                raise ConfigError(
                    f"IKConfig.{name} must be finite and {bound}, got {val}", input=name, value=val
                )
        for name, lo in (("max_iterations", 1), ("restarts", 0)):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, int | np.integer) or val < lo:
                raise ConfigError(
                    f"IKConfig.{name} must be an integer >= {lo}, got {val!r}",
                    input=name,
                    value=val,
                )
        if not isinstance(self.collision_free, bool | np.bool_):
            raise ConfigError(
                f"IKConfig.collision_free must be a bool, got {self.collision_free!r}",
                input="collision_free",
                value=self.collision_free,
            )


@dataclass(frozen=True, eq=False)
class IKResult:
    """Outcome of one inverse-kinematics solve.

    Attributes:
        q: joint positions [rad or m], shape (nq,): the accepted solution, or the best attempt
            (smallest error, collision-free ones first) when ``success`` is False (the seed when
            the target lies beyond the arm's reach and no attempt was made). Always inside the
            position limits shrunk by ``joint_margin``.
        success: the target was reached within the tolerances (and, with a checker and
            ``collision_free``, q is collision-free).
        position_error: ``||p(q) - p*||`` [m].
        orientation_error: rotation error angle [rad] between R(q) and the target rotation;
            0.0 when no target rotation was given.
        iterations: IPOPT plus damped-least-squares iterations, summed over all attempts.
        message: what happened, in words (why it failed, when it did).
    """

    q: FloatArray
    success: bool
    position_error: float
    orientation_error: float
    iterations: int
    message: str


# ------------------------------------------------------------------- symbolic kinematics
def _axis_rotation(axis: int, c: ca.SX, s: ca.SX) -> ca.SX:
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


def _reach_bound(
    model: pin.Model, fid: int, upper: FloatArray, lower: FloatArray
) -> tuple[FloatArray, float]:
    """(centre (3,), radius [m]): the frame can never be farther than radius from centre.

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


# ---------------------------------------------------------------------------- validation
def _as_array(value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise IKError(f"{name} must be numeric, got {value!r}", input=name, value=value) from exc
    if arr.shape != shape:
        raise IKError(
            f"{name} must have shape {shape}, got shape {arr.shape}", input=name, value=value
        )
    if not np.all(np.isfinite(arr)):
        raise IKError(f"{name} must be finite, got {arr.tolist()}", input=name, value=value)
    return arr


def _as_rotation(value: ArrayLike, name: str) -> FloatArray:
    r = _as_array(value, (3, 3), name)
    err = float(np.max(np.abs(r.T @ r - np.eye(3))))
    det = float(np.linalg.det(r))
    if err > 1e-6 or det <= 0:
        raise IKError(
            f"{name} must be a rotation matrix (R^T R = I within 1e-6, det = +1); got "
            f"max |R^T R - I| = {err:.3g}, det = {det:.6g}",
            input=name,
            value=r.tolist(),
        )
    # re-orthonormalize so tiny input errors do not bias the solve
    u, _, vt = np.linalg.svd(r)
    return u @ vt


# -------------------------------------------------------------------------------- solver
class IKSolver:
    """Inverse kinematics of one frame of a robot (see the module docstring for the method).

    Args:
        robot: the robot (revolute and prismatic joints).
        frame: frame to place; default: ``robot.tcp_frame``.
        config: solver settings; default ``IKConfig()``.
        checker: collision checker of the same robot; with ``config.collision_free`` solutions
            in collision are rejected. Without a checker, collisions are not checked.

    Raises:
        IKError: unknown frame, unsupported joint type, or a checker for another robot.
        ConfigError: ``joint_margin`` leaves no room inside some joint's limits.
    """

    def __init__(
        self,
        robot: Robot,
        frame: str | None = None,
        config: IKConfig | None = None,
        checker: CollisionChecker | None = None,
    ) -> None:
        self.robot = robot
        self.config = config if config is not None else IKConfig()
        if not isinstance(self.config, IKConfig):
            raise ConfigError(
                f"config must be an IKConfig, got {type(self.config).__name__}", input="config"
            )
        self.frame = frame if frame is not None else robot.tcp_frame
        model = robot.model
        if not isinstance(self.frame, str) or not model.existFrame(self.frame):
            raise IKError(
                f"frame {self.frame!r} is not in robot {robot.name!r}; frames are "
                f"{[f.name for f in model.frames]}",
                input="frame",
                value=self.frame,
            )
        if checker is not None and checker.robot.nq != robot.nq:
            raise IKError(
                f"checker is for robot {checker.robot.name!r} with nq={checker.robot.nq}, the "
                f"solver's robot {robot.name!r} has nq={robot.nq}",
                input="checker",
            )
        self.checker = checker
        self._fid = int(model.getFrameId(self.frame))
        nq = robot.nq
        self._nq = nq
        margin = self.config.joint_margin
        lim = robot.limits
        if np.any(lim.upper - lim.lower <= 2 * margin):
            i = int(np.argmin(lim.upper - lim.lower))
            raise ConfigError(
                f"joint_margin {margin} leaves no room inside the limits of joint "
                f"{lim.names[i]!r} [{lim.lower[i]}, {lim.upper[i]}]",
                input="joint_margin",
                value=margin,
            )
        self._lo = np.array(lim.lower + margin)
        self._hi = np.array(lim.upper - margin)
        self._range = np.array(lim.upper - lim.lower)
        self._data = model.createData()
        self._reach_centre, self._reach_radius = _reach_bound(
            model, self._fid, lim.upper, lim.lower
        )

        self.fk = frame_pose_function(model, self._fid)
        q = ca.SX.sym("q", nq)
        p_t = ca.SX.sym("p_target", 3)
        r_t = ca.SX.sym("R_target", 3, 3)
        q_ref = ca.SX.sym("q_ref", nq)
        w_o = ca.SX.sym("w_o")
        pos, rot = self.fk(q)
        cost = ca.sumsqr(pos - p_t)
        cost += w_o**2 * (3.0 - ca.trace(ca.mtimes(r_t.T, rot)))
        cost += self.config.regularization * ca.sumsqr(q - q_ref)
        params = ca.vertcat(p_t, ca.reshape(r_t, 9, 1), q_ref, w_o)
        opts: dict[str, Any] = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": int(self.config.max_iterations),
            "ipopt.tol": 1e-10,
            "ipopt.acceptable_tol": 1e-8,
            "error_on_fail": False,
        }
        self._nlp = ca.nlpsol("ik", "ipopt", {"x": q, "p": params, "f": cost}, opts)
        self._params = np.zeros(3 + 9 + nq + 1)

    # ------------------------------------------------------------------ numeric helpers
    def _pose(self, q: FloatArray) -> pin.SE3:
        pin.forwardKinematics(self.robot.model, self._data, q)
        return pin.updateFramePlacement(self.robot.model, self._data, self._fid)

    def _errors(
        self, q: FloatArray, p_t: FloatArray, r_t: FloatArray | None
    ) -> tuple[float, float]:
        m = self._pose(q)
        ep = float(np.linalg.norm(m.translation - p_t))
        eo = 0.0 if r_t is None else float(np.linalg.norm(pin.log3(r_t.T @ m.rotation)))
        return ep, eo

    def _cost(self, ep: float, eo: float, weighted: bool) -> float:
        w = self.config.orientation_weight if weighted else 0.0
        return ep * ep + (w * eo) ** 2

    def _polish(
        self, q0: FloatArray, p_t: FloatArray, r_t: FloatArray | None
    ) -> tuple[FloatArray, int]:
        """Levenberg-Marquardt on the task error, steps clipped to the box; no regularization.

        Returns the polished q and the number of iterations used.
        """
        model, data, fid = self.robot.model, self._data, self._fid
        cfg = self.config
        w = cfg.orientation_weight if r_t is not None else 0.0
        use_rot = r_t is not None and w > 0
        q = q0.copy()
        ep, eo = self._errors(q, p_t, r_t)
        cost = self._cost(ep, eo, r_t is not None)
        lam = 1e-6
        n_iter = 0
        while n_iter < _POLISH_ITERATIONS:
            if ep <= cfg.position_tolerance * _POLISH_FACTOR and (
                r_t is None or eo <= cfg.orientation_tolerance * _POLISH_FACTOR
            ):
                break
            n_iter += 1
            pin.computeJointJacobians(model, data, q)
            m = pin.updateFramePlacement(model, data, fid)
            jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
            e_p = p_t - m.translation
            if use_rot:
                assert r_t is not None
                e_o = pin.log3(r_t @ m.rotation.T)  # world-frame rotation vector R -> R*
                a = np.vstack((jac[:3], w * jac[3:]))
                e = np.concatenate((e_p, w * e_o))
            else:
                a, e = jac[:3], e_p
            improved = False
            for _ in range(8):
                aat = a @ a.T
                aat[np.diag_indices_from(aat)] += lam
                dq = a.T @ np.linalg.solve(aat, e)
                q_new = np.clip(q + dq, self._lo, self._hi)
                ep_n, eo_n = self._errors(q_new, p_t, r_t)
                cost_n = self._cost(ep_n, eo_n, r_t is not None)
                if cost_n < cost:
                    q, ep, eo, cost = q_new, ep_n, eo_n, cost_n
                    lam = max(lam * 0.1, 1e-12)
                    improved = True
                    break
                lam *= 10.0
            if not improved:
                break
        return q, n_iter

    def _ipopt(
        self, init: FloatArray, p_t: FloatArray, r_t: FloatArray | None
    ) -> tuple[FloatArray, int, bool, str]:
        par = self._params
        par[:3] = p_t
        par[3:12] = (r_t if r_t is not None else np.eye(3)).reshape(-1, order="F")
        par[12 : 12 + self._nq] = init
        par[-1] = self.config.orientation_weight if r_t is not None else 0.0
        sol = self._nlp(x0=init, p=par, lbx=self._lo, ubx=self._hi)
        stats = self._nlp.stats()
        q = np.asarray(sol["x"], dtype=float).reshape(-1)
        return q, int(stats.get("iter_count", 0)), bool(stats["success"]), stats["return_status"]

    def _attempt(
        self, init: FloatArray, p_t: FloatArray, r_t: FloatArray | None
    ) -> tuple[FloatArray, int, str]:
        """One IPOPT solve from ``init`` followed by the polish. Returns q, iterations, how."""
        q, n_ip, ok, status = self._ipopt(init, p_t, r_t)
        how = "ipopt + dls polish"
        if not np.all(np.isfinite(q)):
            q, how = init.copy(), f"dls fallback (ipopt returned a non-finite point, {status})"
        else:
            q = np.clip(q, self._lo, self._hi)
            if not ok:
                e_ip = self._cost(*self._errors(q, p_t, r_t), r_t is not None)
                e_in = self._cost(*self._errors(init, p_t, r_t), r_t is not None)
                if e_in < e_ip:
                    q = init.copy()
                how = f"dls fallback (ipopt: {status})"
        q, n_dls = self._polish(q, p_t, r_t)
        return q, n_ip + n_dls, how

    def _restart_seed(self, k: int, seed: FloatArray, rng: np.random.Generator) -> FloatArray:
        n = self.config.restarts
        if k == n:  # last restart: anywhere inside the limits
            return rng.uniform(self._lo, self._hi)
        sigma = 0.05 * k * self._range
        return np.clip(seed + sigma * rng.standard_normal(self._nq), self._lo, self._hi)

    # ------------------------------------------------------------------------- public API
    def solve(
        self,
        target_position: ArrayLike,
        target_rotation: ArrayLike | None = None,
        q_seed: ArrayLike | None = None,
        rng: np.random.Generator | None = None,
    ) -> IKResult:
        """Joint positions that put the frame at ``target_position`` (and ``target_rotation``).

        Attempt 0 starts from ``q_seed`` (moved inside the margin-shrunk limits). If it fails or
        collides, restart k = 1 .. ``restarts - 1`` starts from ``q_seed`` plus Gaussian noise of
        standard deviation ``0.05 k (upper - lower)`` per joint, and the last restart from a
        uniform draw inside the limits; each attempt regularizes towards its own start. The
        first accepted attempt is returned.

        Args:
            target_position: target position [m] of the frame in the world, shape (3,).
            target_rotation: target rotation of the frame in the world, shape (3, 3), or None
                for a position-only target.
            q_seed: start and regularization target [rad or m], shape (nq,), inside the position
                limits; default: the middle of the limits.
            rng: source of the restart seeds; default ``np.random.default_rng(0)``, so a call is
                deterministic either way (same inputs and rng state, identical q).

        Returns:
            An :class:`IKResult`; ``success`` False (with a message) for unreachable targets or
            when every solution collides.

        Raises:
            IKError: a wrong shape, NaN/inf, a non-rotation ``target_rotation`` or a ``q_seed``
                outside the position limits; the message names the input.
        """
        p_t = _as_array(target_position, (3,), "target_position")
        r_t = None if target_rotation is None else _as_rotation(target_rotation, "target_rotation")
        lim = self.robot.limits
        if q_seed is None:
            seed = 0.5 * (lim.lower + lim.upper)
        else:
            seed = _as_array(q_seed, (self._nq,), "q_seed")
            bad = lim.violations(seed, tol=1e-9)
            if bad:
                raise IKError(
                    f"q_seed is outside the joint limits: {'; '.join(bad)}",
                    input="q_seed",
                    value=seed.tolist(),
                )
        seed = np.clip(seed, self._lo, self._hi)
        if rng is None:
            rng = np.random.default_rng(0)
        elif not isinstance(rng, np.random.Generator):
            raise IKError(
                f"rng must be a numpy.random.Generator, got {type(rng).__name__}", input="rng"
            )
        cfg = self.config

        dist = float(np.linalg.norm(p_t - self._reach_centre))
        if dist > self._reach_radius + cfg.position_tolerance:
            ep, eo = self._errors(seed, p_t, r_t)
            return IKResult(
                seed,
                False,
                ep,
                eo,
                0,
                f"target unreachable: it is {dist:.4f} m from the arm's base joint, the frame "
                f"{self.frame!r} reaches at most {self._reach_radius:.4f} m",
            )

        check = self.checker is not None and cfg.collision_free
        best: tuple[tuple[int, float], FloatArray, float, float] | None = None
        iterations = 0
        n_reached_colliding = 0
        n_attempts = cfg.restarts + 1
        for k in range(n_attempts):
            init = seed if k == 0 else self._restart_seed(k, seed, rng)
            q, n_it, how = self._attempt(init, p_t, r_t)
            iterations += n_it
            ep, eo = self._errors(q, p_t, r_t)
            reached = ep <= cfg.position_tolerance and (
                r_t is None or eo <= cfg.orientation_tolerance
            )
            colliding = check and self.checker.collides_unchecked(q)  # type: ignore[union-attr]
            if reached and not colliding:
                extra = "" if k == 0 else f" on restart {k}"
                return IKResult(q, True, ep, eo, iterations, f"converged ({how}){extra}")
            n_reached_colliding += int(reached and colliding)
            key = (int(colliding), self._cost(ep, eo, r_t is not None))
            if best is None or key < best[0]:
                best = (key, q, ep, eo)
        assert best is not None
        _, q, ep, eo = best
        if n_reached_colliding == n_attempts:
            msg = f"target reached by all {n_attempts} attempts, but every solution collides"
        elif n_reached_colliding:
            msg = (
                f"target reached by {n_reached_colliding} of {n_attempts} attempts, but those "
                "solutions collide; the others did not reach it"
            )
        else:
            what = f"position error {ep:.3g} m (tolerance {cfg.position_tolerance:g} m)"
            if r_t is not None:
                what += (
                    f", orientation error {eo:.3g} rad "
                    f"(tolerance {cfg.orientation_tolerance:g} rad)"
                )
            msg = f"target unreachable within the limits: best {what} after {n_attempts} attempts"
        return IKResult(q, False, ep, eo, iterations, msg)

    def solve_many(
        self,
        target_positions: ArrayLike,
        target_rotations: ArrayLike | None = None,
        q_seed: ArrayLike | None = None,
        rng: np.random.Generator | None = None,
    ) -> list[IKResult]:
        """:meth:`solve` for each of K targets, in order, sharing ``q_seed`` and ``rng``.

        Args:
            target_positions: shape (K, 3) [m].
            target_rotations: None, one rotation (3, 3) for all targets, or shape (K, 3, 3).
            q_seed: seed for every target, shape (nq,), or None.
            rng: restart seeds are drawn from it in target order; default
                ``np.random.default_rng(0)``.

        Returns:
            K results.
        """
        pts = np.asarray(target_positions, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise IKError(
                f"target_positions must have shape (K, 3), got {pts.shape}",
                input="target_positions",
            )
        rots: Sequence[ArrayLike | None]
        if target_rotations is None:
            rots = [None] * len(pts)
        else:
            r = np.asarray(target_rotations, dtype=float)
            if r.shape == (3, 3):
                rots = [r] * len(pts)
            elif r.shape == (len(pts), 3, 3):
                rots = list(r)
            else:
                raise IKError(
                    f"target_rotations must have shape (3, 3) or ({len(pts)}, 3, 3), got {r.shape}",
                    input="target_rotations",
                )
        if rng is None:
            rng = np.random.default_rng(0)
        return [self.solve(p, rr, q_seed, rng) for p, rr in zip(pts, rots, strict=True)]

    def __repr__(self) -> str:
        return (
            f"IKSolver(robot={self.robot.name!r}, frame={self.frame!r}, "
            f"collision_check={self.checker is not None and self.config.collision_free})"
        )
