"""The inverse-kinematics solver: IPOPT, then the damped-least-squares polish, then restarts."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from reftraj.errors import ConfigError, IKError

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker
    from reftraj.robot import Robot

from reftraj.ik.config import IKConfig, IKResult
from reftraj.ik.dls import DampedLeastSquares
from reftraj.ik.ipopt import IpoptProblem
from reftraj.ik.kinematics import frame_pose_function, reach_bound

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------- validation
def _as_array(value: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    """``value`` as a finite float array of ``shape``, else IKError naming ``name``."""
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
    """``value`` as a rotation matrix (re-orthonormalised), else IKError naming ``name``."""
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


class IKSolver:
    """Inverse kinematics of one frame of a robot (see :mod:`reftraj.ik` for the method).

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
        self._reach_centre, self._reach_radius = reach_bound(model, self._fid, lim.upper, lim.lower)
        self.fk = frame_pose_function(model, self._fid)
        self._ipopt = IpoptProblem(
            self.fk, nq, self.config.regularization, self.config.max_iterations
        )
        self._dls = DampedLeastSquares(model, self._fid, self._lo, self._hi, self.config)

    def _attempt(
        self, init: FloatArray, p_t: FloatArray, r_t: FloatArray | None
    ) -> tuple[FloatArray, int, str]:
        """One IPOPT solve from ``init`` followed by the polish. Returns q, iterations, how."""
        w_o = self.config.orientation_weight if r_t is not None else 0.0
        q, n_ip, ok, status = self._ipopt.solve(init, p_t, r_t, w_o, self._lo, self._hi)
        how = "ipopt + dls polish"
        if not np.all(np.isfinite(q)):
            q, how = init.copy(), f"dls fallback (ipopt returned a non-finite point, {status})"
        else:
            q = np.clip(q, self._lo, self._hi)
            if not ok:
                e_ip = self._dls.cost(*self._dls.errors(q, p_t, r_t), r_t is not None)
                e_in = self._dls.cost(*self._dls.errors(init, p_t, r_t), r_t is not None)
                if e_in < e_ip:
                    q = init.copy()
                how = f"dls fallback (ipopt: {status})"
        q, n_dls = self._dls.polish(q, p_t, r_t)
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
            when every solution collides (then ``collisions`` and the message name the pairs in
            collision at those solutions).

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
            ep, eo = self._dls.errors(seed, p_t, r_t)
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
        hits: Counter[tuple[str, str]] = Counter()
        n_attempts = cfg.restarts + 1
        for k in range(n_attempts):
            init = seed if k == 0 else self._restart_seed(k, seed, rng)
            q, n_it, how = self._attempt(init, p_t, r_t)
            iterations += n_it
            ep, eo = self._dls.errors(q, p_t, r_t)
            reached = ep <= cfg.position_tolerance and (
                r_t is None or eo <= cfg.orientation_tolerance
            )
            colliding = check and self.checker.collides_unchecked(q)  # type: ignore[union-attr]
            if reached and not colliding:
                extra = "" if k == 0 else f" on restart {k}"
                return IKResult(q, True, ep, eo, iterations, f"converged ({how}){extra}")
            if reached and colliding:
                n_reached_colliding += 1
                hits.update(self.checker.colliding_pairs(q))  # type: ignore[union-attr]
            key = (int(colliding), self._dls.cost(ep, eo, r_t is not None))
            if best is None or key < best[0]:
                best = (key, q, ep, eo)
        assert best is not None
        _, q, ep, eo = best
        collisions = tuple(pair for pair, _ in hits.most_common())
        listing = ", ".join(
            f"{a} <-> {b} in {n} of {n_reached_colliding}" for (a, b), n in hits.most_common(5)
        )
        if len(hits) > 5:
            listing += f" and {len(hits) - 5} more pairs"
        if n_reached_colliding == n_attempts:
            msg = (
                f"target reached by all {n_attempts} attempts, but every solution collides: "
                f"{listing}"
            )
        elif n_reached_colliding:
            msg = (
                f"target reached by {n_reached_colliding} of {n_attempts} attempts, but those "
                f"solutions collide ({listing}); the others did not reach it"
            )
        else:
            what = f"position error {ep:.3g} m (tolerance {cfg.position_tolerance:g} m)"
            if r_t is not None:
                what += (
                    f", orientation error {eo:.3g} rad "
                    f"(tolerance {cfg.orientation_tolerance:g} rad)"
                )
            msg = f"target unreachable within the limits: best {what} after {n_attempts} attempts"
        return IKResult(q, False, ep, eo, iterations, msg, collisions)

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
