"""Damped least squares for one frame: the errors, the cost and the Levenberg-Marquardt polish."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

if TYPE_CHECKING:
    pass

from reftraj.ik.config import IKConfig

FloatArray = NDArray[np.float64]


#: Error reduction at which the damped-least-squares polish stops: it aims this factor below
#: the acceptance tolerances.
POLISH_FACTOR = 1e-2
#: Maximum number of damped-least-squares iterations after IPOPT (polish / fallback).
POLISH_ITERATIONS = 50


class DampedLeastSquares:
    """Frame errors and the damped-least-squares (Levenberg-Marquardt) solve of one frame.

    Uses Pinocchio's ``computeFrameJacobian`` in ``LOCAL_WORLD_ALIGNED``; every step is clipped
    to the box ``[lo, hi]``. Owns a Pinocchio ``Data`` (not thread-safe).

    Args:
        model: the Pinocchio model.
        fid: frame index.
        lo: lower joint bounds, shape (nq,).
        hi: upper joint bounds, shape (nq,).
        config: tolerances and orientation weight (``position_tolerance``,
            ``orientation_tolerance``, ``orientation_weight``).
    """

    def __init__(
        self, model: pin.Model, fid: int, lo: FloatArray, hi: FloatArray, config: IKConfig
    ) -> None:
        self.model, self.fid, self.config = model, fid, config
        self._lo, self._hi = lo, hi
        self._data = model.createData()

    def pose(self, q: FloatArray) -> pin.SE3:
        """World placement of the frame at ``q``."""
        pin.forwardKinematics(self.model, self._data, q)
        return pin.updateFramePlacement(self.model, self._data, self.fid)

    def errors(self, q: FloatArray, p_t: FloatArray, r_t: FloatArray | None) -> tuple[float, float]:
        """(position error [m], rotation error angle [rad], 0.0 without ``r_t``) at ``q``."""
        m = self.pose(q)
        ep = float(np.linalg.norm(m.translation - p_t))
        eo = 0.0 if r_t is None else float(np.linalg.norm(pin.log3(r_t.T @ m.rotation)))
        return ep, eo

    def cost(self, ep: float, eo: float, weighted: bool) -> float:
        """``ep^2 + (w eo)^2`` [m^2], with ``w = orientation_weight`` if ``weighted`` else 0."""
        w = self.config.orientation_weight if weighted else 0.0
        return ep * ep + (w * eo) ** 2

    def polish(
        self, q0: FloatArray, p_t: FloatArray, r_t: FloatArray | None
    ) -> tuple[FloatArray, int]:
        """Levenberg-Marquardt on the task error from ``q0``, steps clipped to the box.

        No regularization. Returns the polished q and the number of iterations used.
        """
        model, data, fid = self.model, self._data, self.fid
        cfg = self.config
        w = cfg.orientation_weight if r_t is not None else 0.0
        use_rot = r_t is not None and w > 0
        q = q0.copy()
        ep, eo = self.errors(q, p_t, r_t)
        cost = self.cost(ep, eo, r_t is not None)
        lam = 1e-6
        n_iter = 0
        while n_iter < POLISH_ITERATIONS:
            if ep <= cfg.position_tolerance * POLISH_FACTOR and (
                r_t is None or eo <= cfg.orientation_tolerance * POLISH_FACTOR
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
                ep_n, eo_n = self.errors(q_new, p_t, r_t)
                cost_n = self.cost(ep_n, eo_n, r_t is not None)
                if cost_n < cost:
                    q, ep, eo, cost = q_new, ep_n, eo_n, cost_n
                    lam = max(lam * 0.1, 1e-12)
                    improved = True
                    break
                lam *= 10.0
            if not improved:
                break
        return q, n_iter
