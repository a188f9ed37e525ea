"""The IK objective as a CasADi/IPOPT nonlinear program."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    pass

FloatArray = NDArray[np.float64]


class IpoptProblem:
    """The IK objective as a CasADi/IPOPT NLP, built once, solved for any target and seed.

    Minimises over q inside ``[lo, hi]``::

        ||p(q) - p*||^2  +  w_o^2 * (3 - trace(R*^T R(q)))  +  regularization * ||q - q_ref||^2

    with the target ``(p*, R*)``, the seed ``q_ref`` and ``w_o`` as parameters.

    Args:
        fk: forward kinematics ``fk(q) -> (p, R)`` from :func:`frame_pose_function`.
        nq: number of joint coordinates.
        regularization: weight [m^2/rad^2] of ``||q - q_ref||^2``, >= 0.
        max_iterations: IPOPT iteration limit per solve, >= 1.
    """

    def __init__(
        self, fk: ca.Function, nq: int, regularization: float, max_iterations: int
    ) -> None:
        self._nq = nq
        q = ca.SX.sym("q", nq)
        p_t = ca.SX.sym("p_target", 3)
        r_t = ca.SX.sym("R_target", 3, 3)
        q_ref = ca.SX.sym("q_ref", nq)
        w_o = ca.SX.sym("w_o")
        pos, rot = fk(q)
        cost = ca.sumsqr(pos - p_t)
        cost += w_o**2 * (3.0 - ca.trace(ca.mtimes(r_t.T, rot)))
        cost += regularization * ca.sumsqr(q - q_ref)
        params = ca.vertcat(p_t, ca.reshape(r_t, 9, 1), q_ref, w_o)
        opts: dict[str, Any] = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.max_iter": int(max_iterations),
            "ipopt.tol": 1e-10,
            "ipopt.acceptable_tol": 1e-8,
            "error_on_fail": False,
        }
        self._nlp = ca.nlpsol("ik", "ipopt", {"x": q, "p": params, "f": cost}, opts)
        self._params = np.zeros(3 + 9 + nq + 1)

    def solve(
        self,
        init: FloatArray,
        p_t: FloatArray,
        r_t: FloatArray | None,
        w_o: float,
        lo: FloatArray,
        hi: FloatArray,
    ) -> tuple[FloatArray, int, bool, str]:
        """Solve from ``init`` (also ``q_ref``), shape (nq,), inside ``[lo, hi]``.

        ``p_t``: target position [m], shape (3,); ``r_t``: target rotation (3, 3) or None
        (then ``w_o`` should be 0); ``w_o``: orientation weight [m/rad].

        Returns:
            q (may be non-finite when IPOPT fails badly), iterations, IPOPT's success flag and
            its return status.
        """
        par = self._params
        par[:3] = p_t
        par[3:12] = (r_t if r_t is not None else np.eye(3)).reshape(-1, order="F")
        par[12 : 12 + self._nq] = init
        par[-1] = w_o
        sol = self._nlp(x0=init, p=par, lbx=lo, ubx=hi)
        stats = self._nlp.stats()
        q = np.asarray(sol["x"], dtype=float).reshape(-1)
        return q, int(stats.get("iter_count", 0)), bool(stats["success"]), stats["return_status"]
