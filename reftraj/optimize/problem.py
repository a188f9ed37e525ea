"""The minimum-time rest-to-rest problem as an NLP, and its solution as a played trajectory.

Transcription (multiple shooting on ``N`` equal segments of free duration ``h``, total time
``T = N h``): knots ``q_i, v_i`` (i = 0..N), one constant acceleration ``a_i`` per segment, and
the exact integration ``q_{i+1} = q_i + v_i h + a_i h^2 / 2``, ``v_{i+1} = v_i + a_i h`` as
equality constraints. Bounds: ``|a_i| <= a_max``, ``|v_i| <= v_max`` (the velocity is linear in
a segment, so its extremes are at the knots), positions inside the limits at the knots,
``q_0 = start``, ``q_N = goal``, and ``|v_0|, |v_N| <= a_max dt / 2``.

Why that boundary condition: the simulator and the verifier use the discrete model in which the
robot rests before sample 0, holds the velocity ``qd_k = (q_k - q_{k-1}) / dt`` during step k
and may change it by ``a_max dt`` per step. Sampling the continuous motion every ``dt`` gives
``qd_k`` = the mean of ``v`` over step k, so a step's velocity change is the mean of ``a``
under a triangular window (``<= a_max``), and the first step's velocity is at most
``|v_0| + a_max dt / 2 = a_max dt`` (the discrete model's first step); the same at the end, where
the last step's velocity ``<= a_max dt`` is exactly what the verifier accepts as a stop. With
``v_0 = v_N = 0`` every motion would be one step slower than the discrete optimum: the jump
lets the transcription reach the obstacle-free bound :func:`~reftraj.tasks.task.rest_time_bound`
(the bang-bang discrete motion ``qd_k = k a dt`` is the sampled ``v(t) = a dt / 2 + a t``).

The optimal ``T`` is then rounded up to ``K dt`` by slowing the whole motion by
``lambda = K dt / T >= 1`` (velocities / lambda, accelerations / lambda^2, the same path), which
keeps every constraint, and the motion is sampled at ``k dt``; so what is played is exactly what
the NLP's constraints allow, within IPOPT's tolerances (far below the verifier's).

The jerk-limited transcription (``MinTimeProblem(..., jerk=True)``, for the jerk plant): knots
``q_i, v_i, a_i``, one constant jerk ``j_i`` per segment, the exact cubic integration, ``|j_i| <=
j_max``, ``|a_i| <= a_max`` (the acceleration is linear in a segment), ``|v_i| <= v_max - j_max
h^2 / 8`` (the velocity is quadratic: at most that bulge between its knots), and rest at both
ends (``v = a = 0``). The sampled motion then keeps every discrete limit: ``qd_k``, ``qdd_k`` and
``jerk_k`` are means of ``v``, ``a`` and ``j`` under windows of one, two and three steps, and the
motion extended by rest before and after is C2, so even the first and the hold samples' jerks
are such means. Unlike the constant-acceleration case no boundary jump is allowed, so its time
is the continuous optimum (in free space Ruckig's straight-line time, sampled: tested); the
discrete model may allow a step or so less at each end (no discrete jerk bound is computed).

Collision avoidance: at ``samples_per_segment`` points of every segment (fractions of ``h``)
the positions are the segment's polynomial; there, each active ball pair
(:mod:`reftraj.optimize.collision`) must be apart by its margin plus ``OptimizeConfig.margin``.
Which (point, pair) constraints are active is decided outside (:mod:`reftraj.optimize.solve`).

Derivatives: the distances are written in the evaluation points' configurations and their
Jacobian and Hessian are taken there (one nq x nq block per point) and carried to the unknowns by
the chain rule (``OptimizeConfig.chain_rule``): the same matrices as CasADi's differentiation
of the whole NLP, which took as long as IPOPT's solve on the long tasks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from reftraj.errors import ConfigError
from reftraj.learners._state import check_int
from reftraj.optimize.collision import (
    BallPairs,
    Primitive,
    ball_pairs,
    pair_distances,
    scene_primitives,
)
from reftraj.optimize.kinematics import (
    DEFAULT_INFLATION,
    RobotSpheres,
    fit_spheres,
    sphere_centres_function,
)
from reftraj.timing.trajectory import Trajectory

__all__ = ["Knots", "MinTimeProblem", "OptimizeConfig", "knots_from_trajectory"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
#: Sampled bound motions per control step of the bound (``OptimizeConfig.direct_samples=None``).
_SAMPLES_PER_STEP = 32
#: The fewest IPOPT iterations a solve gets, however large (``OptimizeConfig.work_limit``).
_MIN_ITER = 50


@dataclass(frozen=True)
class OptimizeConfig:
    """Settings of the trajectory optimizer (all defaults documented).

    Attributes:
        segments: number of segments ``N``; None: ``duration of the warm start / (4 dt)``,
            clipped to [min_segments, max_segments] (the jerk-limited transcription: twice
            that, clipped to [2 min_segments, max_segments], since its optimal switching times
            need the finer grid).
        min_segments, max_segments: the range of the automatic ``N``.
        samples_per_segment: collision evaluation points per segment (>= 1), default 2.
        margin: clearance [m] the NLP keeps beyond the checker's margins (covers the motion
            between evaluation points), >= 0. Default 5 mm.
        inflation: largest excess [m] of a covering ball over its capsule, > 0. Default 3 mm.
        activation: a ball pair enters the NLP at an evaluation point where its clearance
            (minus margins) is below this [m], > 0. Default 0.1 m.
        rounds: active-set rounds per start (solve, add the pairs that came close, re-solve),
            default 2 (on the 7 paper tasks a third round never gave a task's best motion; the
            version before used 3).
        extra_rounds: rounds a start may run beyond ``rounds``, one for each round whose
            played motion (the control-grid configurations, not only the evaluation points)
            puts a ball pair inside its margin that was not constrained there: the pairs found
            are added and the round redone. Default 3 (0: at most ``rounds``).
        restart_depth: after a round whose motion is not verified, the next round starts from
            that round's solution (IPOPT's iterate if it stopped at a limit) when no ball pair
            is deeper than this [m] inside its margin along it, else again from the start's
            warm start (a motion cut through an obstacle is not pushed out from inside), >= 0.
            Default 0.02 m.
        share_best: end a start after a round whose motion is not verified and not faster
            than the fastest motion already verified (by any start of :func:`optimal_motion`,
            in any of its processes, or an initial motion), when the next round would go on
            from that round's solution (a miss within ``restart_depth``) and so only add
            constraints there. After a deeper miss the next round starts again from the warm
            start, a solve the round does not bound, and runs. Default True (False: every
            start runs its rounds, as before).
        chain_rule: give IPOPT the constraints' Jacobian and the Lagrangian's Hessian with
            their distance parts by the chain rule through the evaluation points'
            configurations (the same matrices, built in a fraction of the time). Default True
            (False: CasADi differentiates the whole NLP in the unknowns, as before).
        direct: on the plants with an obstacle-free lower bound on the time to rest (the
            acceleration plant, :data:`~reftraj.optimize.direct.BOUND_PLANTS`), try the
            motions that attain it (:func:`~reftraj.optimize.direct.bound_motions`) before any
            start: one that verifies is the optimum, and no NLP is built; and end every start
            (before its planning) once a motion at the bound is verified. Default True.
        direct_samples: with ``direct``, how many more motions at the bound to draw and try
            after the four built ones (:func:`~reftraj.optimize.direct.sampled_bound_motions`,
            seed 0; each screened by the checker at every fourth sample before the verifier),
            >= 0; None (default): 32 per control step of the bound (3,200 on the paper's tasks,
            about 0.6 s; 7,000-11,000 on the UR5 / Panda tasks, whose NLP starts take a minute).
        direct_start: with ``direct``, when no bound motion verifies, optimize the ``"sync"``
            one too, as the first start (it passes through the obstacles; the NLP pushes it
            out). Default False: on BookShelf 3-6 (``benchmarks/results/optimum_direct_nlp.md``)
            it beat RRT seed 0's start on BookShelf 4 only (0.4130 s against 0.4200 s), was
            slower on 5 and not verified on 6, at up to 8x the CPU seconds.
        max_iter: IPOPT iterations per solve, at most.
        work_limit: IPOPT iterations per solve times the solve's collision constraints, at
            most (> 0): the iteration cap of a large NLP, ``min(max_iter, max(50, work_limit /
            constraints))``. A budget in iterations keeps a solve the same on any machine and
            under any load, which a CPU-time limit does not (the UR5 tasks' solves, 19,000
            constraints, stopped at 20 CPU s at a load-dependent iteration before). Default
            2e6: about 100 iterations on the UR5 tasks, 150 on the Panda's; above ``max_iter``
            on the 7 paper tasks (at most about 3,000 constraints).
        max_cpu_time: IPOPT CPU seconds per solve: a safety net, meant not to bind (default 120).
        tol: IPOPT tolerance.
        regularization: weight of the acceleration effort ``mean((a / a_max)^2) T`` beside the
            time (keeps the non-critical joints well-posed), >= 0. Default 1e-4.
        dt: the control period [s] the solution is played at.
    """

    segments: int | None = None
    min_segments: int = 30
    max_segments: int = 100
    samples_per_segment: int = 2
    margin: float = 0.005
    inflation: float = DEFAULT_INFLATION
    activation: float = 0.1
    rounds: int = 2
    extra_rounds: int = 3
    restart_depth: float = 0.02
    share_best: bool = True
    chain_rule: bool = True
    direct: bool = True
    direct_samples: int | None = None
    direct_start: bool = False
    max_iter: int = 500
    work_limit: float = 2e6
    max_cpu_time: float = 120.0
    tol: float = 1e-7
    regularization: float = 1e-4
    dt: float = 0.0035

    def __post_init__(self) -> None:
        ints: dict[str, int] = {
            "min_segments": self.min_segments,
            "max_segments": self.max_segments,
            "samples_per_segment": self.samples_per_segment,
            "rounds": self.rounds,
            "max_iter": self.max_iter,
        }
        if self.segments is not None:
            ints["segments"] = self.segments
        check_int(self.extra_rounds, "extra_rounds", 0)
        if self.direct_samples is not None:
            check_int(self.direct_samples, "direct_samples", 0)
        for name, val in ints.items():
            if not isinstance(val, int) or isinstance(val, bool) or val < 1:
                raise ConfigError(f"{name} must be an integer >= 1, got {val!r}", input=name)
        if self.min_segments > self.max_segments:
            raise ConfigError(
                f"min_segments ({self.min_segments}) must be <= max_segments ({self.max_segments})",
                input="min_segments",
            )
        pos: dict[str, float] = {
            "inflation": self.inflation,
            "activation": self.activation,
            "max_cpu_time": self.max_cpu_time,
            "work_limit": self.work_limit,
            "tol": self.tol,
            "dt": self.dt,
        }
        for name, x in pos.items():
            if not (math.isfinite(x) and x > 0):
                raise ConfigError(f"{name} must be > 0, got {x!r}", input=name, value=x)
        for name, y in (
            ("margin", self.margin),
            ("regularization", self.regularization),
            ("restart_depth", self.restart_depth),
        ):
            if not (math.isfinite(y) and y >= 0):
                raise ConfigError(f"{name} must be >= 0, got {y!r}", input=name, value=y)
        for name, flag in (
            ("share_best", self.share_best),
            ("chain_rule", self.chain_rule),
            ("direct", self.direct),
            ("direct_start", self.direct_start),
        ):
            if not isinstance(flag, bool):
                raise ConfigError(f"{name} must be True or False, got {flag!r}", input=name)

    def bound_samples(self, bound: float) -> int:
        """How many sampled bound motions to try for a bound of ``bound`` [s] to rest."""
        if self.direct_samples is not None:
            return self.direct_samples
        return _SAMPLES_PER_STEP * (round(bound / self.dt) + 1)

    def iteration_cap(self, constraints: int) -> int:
        """IPOPT's iterations for a solve with ``constraints`` collision constraints."""
        by_work = int(self.work_limit // max(constraints, 1))
        return int(min(self.max_iter, max(_MIN_ITER, by_work)))

    def n_segments(self, duration: float, jerk: bool = False) -> int:
        """``N`` for a warm start of ``duration`` [s] (``jerk``: the jerk-limited transcription)."""
        if self.segments is not None:
            return self.segments
        k = 2 if jerk else 1
        n = math.ceil(k * duration / (4.0 * self.dt))
        return int(min(max(n, k * self.min_segments), self.max_segments))


@dataclass(frozen=True)
class Knots:
    """A point of the transcription.

    ``h`` [s], ``q`` (N+1, nq) [rad], ``v`` (N+1, nq) [rad/s]; without ``j``, ``a`` (N, nq)
    [rad/s^2] is each segment's constant acceleration; with ``j`` (N, nq) [rad/s^3], each
    segment's constant jerk, ``a`` (N+1, nq) is the acceleration at the knots.
    """

    h: float
    q: FloatArray
    v: FloatArray
    a: FloatArray
    j: FloatArray | None = None

    @property
    def n(self) -> int:
        """Number of segments."""
        return int(self.q.shape[0] - 1)

    @property
    def duration(self) -> float:
        """``N h`` [s]."""
        return self.n * self.h

    def _at(self, q0: FloatArray, v0: FloatArray, seg: IntArray, tau: FloatArray) -> FloatArray:
        """Positions ``tau`` [s] (column) into segments ``seg`` from knot states ``q0, v0``."""
        out = q0[seg] + v0[seg] * tau + 0.5 * self.a[seg] * tau**2
        if self.j is not None:
            out += self.j[seg] * tau**3 / 6.0
        return out

    def positions(self, points: FloatArray) -> FloatArray:
        """Positions [rad] at normalized times ``points`` (in segments: i + f), shape (P, nq)."""
        i = np.minimum(np.floor(points).astype(np.intp), self.n - 1)
        return self._at(self.q, self.v, i, (points - i)[:, None] * self.h)

    def to_trajectory(self, start: FloatArray, goal: FloatArray, dt: float) -> Trajectory:
        """The motion slowed to the next multiple ``K dt`` of its duration, sampled every ``dt``.

        Slowing by ``lambda = K dt / T >= 1`` divides velocities, accelerations and jerks by
        ``lambda``, ``lambda^2``, ``lambda^3`` (module notes). Integrated forward from ``start``
        with the segments' accelerations (or jerks; no jumps at the knots), and the rounding
        residue at the end (IPOPT's tolerance, ~1e-9 rad) spread linearly over the motion, so
        that it starts and ends exactly.
        """
        n, h = self.n, self.h
        qf = np.empty_like(self.q)
        vf = np.empty_like(self.v)
        qf[0], vf[0] = start, self.v[0]
        ones = np.ones(1, dtype=np.intp)
        for i in range(n):
            seg = i * ones
            qf[i + 1] = self._at(qf, vf, seg, np.full((1, 1), h))[0]
            vf[i + 1] = vf[i] + self.a[i] * h
            if self.j is not None:
                vf[i + 1] += 0.5 * self.j[i] * h * h
        total = n * h
        k = max(1, math.ceil(total / dt - 1e-9))
        t = np.arange(k + 1) * (total / k)  # solution time of the samples k dt / lambda
        seg = np.minimum((t / h).astype(np.intp), n - 1)
        q = self._at(qf, vf, seg, (t - seg * h)[:, None])
        q += (t / total)[:, None] * (goal - qf[n])
        q[0], q[-1] = start, goal
        return Trajectory.from_positions(q, dt)


def knots_from_trajectory(traj: Trajectory, n: int, jerk: bool = False) -> Knots:
    """A warm start for ``n`` segments from a sampled motion.

    Positions interpolated at ``n + 1`` equally spaced times, velocities, accelerations (and
    jerks, with ``jerk``: the accelerations at the knots, zero at the ends) by differences (not
    exactly consistent with the integration: IPOPT makes them so).
    """
    total = max(traj.duration, traj.dt)
    h = total / n
    q = np.stack([traj.sample(i * h) for i in range(n + 1)])
    v = np.gradient(q, h, axis=0)
    v[0] = 0.0
    v[-1] = 0.0
    if not jerk:
        return Knots(h, q, v, np.diff(v, axis=0) / h)
    a = np.gradient(v, h, axis=0)
    a[0] = 0.0
    a[-1] = 0.0
    return Knots(h, q, v, a, np.diff(a, axis=0) / h)


def _chain_derivatives(
    xs: ca.SX,
    f: ca.SX,
    g: ca.SX,
    start: int,
    n_dist: int,
    z: ca.SX,
    dist_z: ca.SX,
    zq: ca.SX,
) -> dict[str, ca.Function]:
    """The NLP's constraint Jacobian and Lagrangian Hessian by the chain rule (exact).

    ``g[start : start + n_dist]`` are the distances ``dist_z``, functions of the evaluation
    points' configurations ``z`` (nq, K), at ``z = zq(xs)``. Their Jacobian is ``J_z J`` and
    their part of the Hessian ``J^T H_z J + sum_j (grad_z)_j hess(zq_j)``, with ``J_z``,
    ``H_z``, ``grad_z`` the Jacobian of the distances and the Hessian and gradient of
    ``lambda . dist`` in ``z`` (block diagonal: one nq x nq block per point, cheap to
    differentiate) and ``J`` the Jacobian of ``zq`` (a few entries per row); the rest (the
    integration, the limits, the objective) is differentiated as CasADi does. The same matrices
    as CasADi's own (tested), built in a fraction of the time: differentiating the distances in
    all the unknowns took as long as solving on the long tasks. The SX parts are composed in MX
    (inlining the distances' Hessian, hundreds of thousands of nodes, into one SX function cost
    more than it saved).

    Returns:
        ``{"hess_lag": nlp_hess_l(x, p, lam_f, lam_g) -> triu(H), "jac_g": nlp_jac_g(x, p) ->
        (g, J)}``, the forms ``nlpsol`` takes.
    """
    lam_f = ca.SX.sym("lam_f")
    lam_g = ca.SX.sym("lam_g", g.shape[0])
    top, bottom = g[:start], g[start + n_dist :]
    lam_r = ca.vertcat(lam_g[:start], lam_g[start + n_dist :])
    rest_h = ca.hessian(lam_f * f + ca.dot(lam_r, ca.vertcat(top, bottom)), xs)[0]
    x_m = ca.MX.sym("x", xs.shape[0])
    lf_m = ca.MX.sym("lam_f")
    lg_m = ca.MX.sym("lam_g", g.shape[0])
    p_m = ca.MX.sym("p", 0, 1)
    hess = ca.Function("rest_h", [xs, lam_f, lam_g], [rest_h])(x_m, lf_m, lg_m)
    rest_j = [top, ca.jacobian(top, xs), bottom, ca.jacobian(bottom, xs)]
    g_top, j_top, g_bot, j_bot = ca.Function("rest_j", [xs], rest_j)(x_m)
    g_m, j_m = [g_top], [j_top]
    if n_dist:
        lam_d = ca.SX.sym("lam_d", n_dist)
        zv, zqv = ca.vec(z), ca.vec(zq)
        hz, gz = ca.hessian(ca.dot(lam_d, dist_z), zv)
        w = ca.SX.sym("w", zv.shape[0])
        second = ca.hessian(ca.dot(w, zqv), xs)[0]
        zq_m, jq_m = ca.Function("zq", [xs], [zqv, ca.jacobian(zqv, xs)])(x_m)
        hz_m, gz_m = ca.Function("hz", [zv, lam_d], [hz, gz])(zq_m, lg_m[start : start + n_dist])
        hess += ca.mtimes(jq_m.T, ca.mtimes(hz_m, jq_m))
        hess += ca.Function("second", [xs, w], [second])(x_m, gz_m)
        d_m, jd_m = ca.Function("dz", [zv], [dist_z, ca.jacobian(dist_z, zv)])(zq_m)
        g_m.append(d_m)
        j_m.append(ca.mtimes(jd_m, jq_m))
    g_m.append(g_bot)
    j_m.append(j_bot)
    return {
        "hess_lag": ca.Function("nlp_hess_l", [x_m, p_m, lf_m, lg_m], [ca.triu(hess)]),
        "jac_g": ca.Function("nlp_jac_g", [x_m, p_m], [ca.vertcat(*g_m), ca.vertcat(*j_m)]),
    }


class MinTimeProblem:
    """The NLP of one task.

    Covering balls, primitives, ball pairs and limits, built once; each :meth:`solve` transcribes it
    with a given set of active collision constraints.

    Args:
        task: the task (robot, scene, start, goal, checker margins).
        config: settings (default :class:`OptimizeConfig()`).
        jerk: the jerk-limited transcription (piecewise constant jerk, module notes) instead of
            the piecewise constant acceleration.

    Raises:
        CollisionModelError: a robot geometry or an obstacle the optimizer cannot express.
    """

    def __init__(
        self, task: object, config: OptimizeConfig | None = None, *, jerk: bool = False
    ) -> None:
        from reftraj.tasks.task import Task

        if not isinstance(task, Task):
            raise ConfigError(f"task must be a Task, got {type(task).__name__}", input="task")
        self.task = task
        self.config = config or OptimizeConfig()
        self.jerk = bool(jerk)
        checker = task.checker
        gm = checker.geom_model
        n_robot = task.robot.collision_model.ngeoms
        self.spheres: RobotSpheres = fit_spheres(gm, n_robot, self.config.inflation)
        self.primitives: list[Primitive] = scene_primitives(gm, n_robot)
        extra = self.config.margin
        self.pairs: BallPairs = ball_pairs(
            gm, n_robot, self.spheres, checker.margin + extra, checker.self_margin + extra
        )
        self.centres = sphere_centres_function(task.robot.model, self.spheres)
        q = ca.SX.sym("q", task.robot.nq)
        self._dist = ca.Function(
            "dist", [q], [pair_distances(self.centres(q), self.spheres.radii, *self._parts()[1:])]
        )
        self._batch: dict[int, ca.Function] = {}

        lim = task.robot.limits
        self.nq = task.robot.nq
        self.lower, self.upper = lim.lower, lim.upper
        # a hair inside the limits, so that IPOPT's bound tolerance never shows in the verifier
        self.vmax = lim.velocity * (1.0 - 1e-7)
        self.amax = lim.acceleration * (1.0 - 1e-7)
        self.jmax = lim.jerk * (1.0 - 1e-7)

    def _parts(
        self, idx: IntArray | None = None
    ) -> tuple[RobotSpheres, list[Primitive], BallPairs]:
        p = self.pairs
        if idx is None:
            return self.spheres, self.primitives, p
        ns = p.self_a.shape[0]
        s, o = idx[idx < ns], idx[idx >= ns] - ns
        sub = BallPairs(
            p.self_a[s], p.self_b[s], p.scene_ball[o], p.scene_obstacle[o], p.margin, p.self_margin
        )
        return self.spheres, self.primitives, sub

    def clearances(self, qs: FloatArray) -> FloatArray:
        """Every ball pair's clearance minus its margin [m] at configurations ``qs``.

        ``qs`` of shape (P, nq); the result of shape (P, n_pairs), pairs in the order of
        :attr:`pairs` (self pairs, then scene pairs).
        """
        m = qs.shape[0]
        f = self._batch.get(m)
        if f is None:
            f = self._dist.map(m)
            self._batch[m] = f
        return np.asarray(f(qs.T), dtype=float).T.reshape(m, -1)

    def pair_name(self, k: int) -> str:
        """Human-readable name of ball pair ``k`` (geometry names)."""
        p, s = self.pairs, self.spheres
        ns = p.self_a.shape[0]
        names = s.geometry_names
        if k < ns:
            return f"{names[s.geometry[p.self_a[k]]]} <-> {names[s.geometry[p.self_b[k]]]}"
        j = k - ns
        return (
            f"{names[s.geometry[p.scene_ball[j]]]} <-> {self.primitives[p.scene_obstacle[j]].name}"
        )

    def pair_geometries(self, k: int) -> tuple[int, ...]:
        """The robot geometries (indices) of ball pair ``k``: two for a self pair, else one."""
        p, g = self.pairs, self.spheres.geometry
        ns = p.self_a.shape[0]
        if k < ns:
            return int(g[p.self_a[k]]), int(g[p.self_b[k]])
        return (int(g[p.scene_ball[k - ns]]),)

    def evaluation_points(self, n: int) -> FloatArray:
        """Normalized times (segment index + fraction) of the collision evaluation points."""
        m = self.config.samples_per_segment
        return np.concatenate([np.arange(n * m) / m, [float(n)]])

    def solve(
        self, guess: Knots, active: dict[int, IntArray], h_max: float
    ) -> tuple[Knots, str, bool, int]:
        """One IPOPT solve from ``guess`` with the collision constraints ``active``.

        ``active`` maps an evaluation point's index to the ball pairs constrained there; the
        segment duration ``h`` is free in (0, h_max]. The NLP is built anew (its size follows
        ``active``; building is about as costly as solving on the long tasks).

        Returns:
            The solution, IPOPT's return status, its success flag and iteration count.
        """
        cfg, nq, n = self.config, self.nq, guess.n
        task = self.task
        dt = cfg.dt
        jerk = self.jerk
        # scaled unknowns (order 1): h = h_max hs, v = v_max vs, a = a_max as, j = j_max js
        hs = ca.SX.sym("h")
        qs = ca.SX.sym("q", nq, n + 1)
        vs = ca.SX.sym("v", nq, n + 1)
        as_ = ca.SX.sym("a", nq, n + 1 if jerk else n)
        js = ca.SX.sym("j", nq, n if jerk else 0)
        h = h_max * hs
        q = qs
        v = vs * ca.repmat(ca.DM(self.vmax), 1, n + 1)
        a = as_ * ca.repmat(ca.DM(self.amax), 1, as_.shape[1])
        jk = js * ca.repmat(ca.DM(self.jmax), 1, js.shape[1])
        vscale = ca.repmat(ca.DM(self.vmax), 1, n)
        if jerk:
            a0 = a[:, :-1]
            g_parts = [
                ca.vec(q[:, 1:] - q[:, :-1] - v[:, :-1] * h - 0.5 * a0 * h**2 - jk * h**3 / 6),
                ca.vec((v[:, 1:] - v[:, :-1] - a0 * h - 0.5 * jk * h**2) / vscale),
                ca.vec((a[:, 1:] - a0 - jk * h) / ca.repmat(ca.DM(self.amax), 1, n)),
            ]
        else:
            g_parts = [
                ca.vec(q[:, 1:] - q[:, :-1] - v[:, :-1] * h - 0.5 * a * h**2),
                ca.vec((v[:, 1:] - v[:, :-1] - a * h) / vscale),
            ]
        n_eq = (3 if jerk else 2) * nq * n
        lbg = [np.zeros(n_eq)]
        points = self.evaluation_points(n)
        seg = np.minimum(np.floor(points).astype(np.intp), n - 1)
        frac = points - seg
        qps = []
        for p in range(points.size):
            i = int(seg[p])
            tau = float(frac[p]) * h
            qp = q[:, i] + v[:, i] * tau + 0.5 * a[:, i] * tau**2
            qps.append(qp + jk[:, i] * tau**3 / 6 if jerk else qp)
        # the active pairs of every point, the points' balls side by side: one expression per
        # obstacle (building them pair by pair took seconds), written in the points'
        # configurations z (for the chain rule's derivatives), then in the unknowns
        pts = [p for p, idx in sorted(active.items()) if idx.size]
        z = ca.SX.sym("z", nq, len(pts))
        sub = [self._parts(active[p])[2].offset(len(self.spheres) * k) for k, p in enumerate(pts)]
        zq = ca.horzcat(*[qps[p] for p in pts]) if pts else ca.SX(nq, 0)
        dist_z = ca.SX(0, 1)
        if sub:
            radii = np.tile(self.spheres.radii, len(pts))
            cols = ca.horzcat(*[self.centres(z[:, k]) for k in range(len(pts))])
            dist_z = pair_distances(cols, radii, self.primitives, BallPairs.join(sub))
            g_parts.append(ca.Function("dist", [z], [dist_z])(zq))
            lbg.append(np.zeros(dist_z.shape[0]))
        n_dist = dist_z.shape[0]
        # positions inside the limits at every evaluation point, tightened by the most a
        # quadratic piece of length h / m can bulge past its ends (a_max (h / m)^2 / 8)
        m = cfg.samples_per_segment
        bulge = ca.DM(self.amax) * (h / m) ** 2 / 8.0
        for qp in qps:
            g_parts.append(qp - ca.DM(self.lower) - bulge)
            g_parts.append(ca.DM(self.upper) - qp - bulge)
        lbg.append(np.zeros(2 * nq * len(qps)))
        if jerk:
            # the velocity is quadratic in a segment: tightened at the knots by the most it
            # can bulge past them (j_max h^2 / 8)
            vb = 1.0 - ca.DM(self.jmax / self.vmax) * h**2 / 8.0
            for i in range(n + 1):
                g_parts.append(ca.vertcat(vb - vs[:, i], vb + vs[:, i]))
            lbg.append(np.zeros(2 * nq * (n + 1)))
        gg = ca.vertcat(*g_parts)
        eff = ca.sumsqr(js if jerk else as_) / (n * nq)
        f = n * h * (1.0 + cfg.regularization * eff)
        xs = ca.vertcat(hs, ca.vec(qs), ca.vec(vs), ca.vec(as_), ca.vec(js))
        opts: dict[str, Any] = {
            "print_time": False,
            "ipopt": {
                "print_level": 0,
                "sb": "yes",
                "max_iter": cfg.iteration_cap(n_dist),
                "max_cpu_time": cfg.max_cpu_time,
                "tol": cfg.tol,
                "constr_viol_tol": 1e-9,
                "mu_strategy": "adaptive",
            },
        }
        if cfg.chain_rule:
            opts.update(_chain_derivatives(xs, f, gg, n_eq, n_dist, z, dist_z, zq))
        solver = ca.nlpsol("mintime", "ipopt", {"x": xs, "f": f, "g": gg}, opts)
        lo_q = np.repeat(self.lower[:, None], n + 1, axis=1)
        hi_q = np.repeat(self.upper[:, None], n + 1, axis=1)
        lo_q[:, 0] = hi_q[:, 0] = task.start
        lo_q[:, -1] = hi_q[:, -1] = task.goal
        # scaled bounds: |v| <= 1, |a| <= 1, |j| <= 1, h in (0, 1]; the ends: with constant
        # accelerations |v| <= a_max dt / 2 / v_max, with jerks at rest (v = a = 0)
        hi_v = np.ones((nq, n + 1))
        end_v = 0.0 if jerk else np.minimum(1.0, 0.5 * self.amax * dt / self.vmax)
        hi_v[:, 0] = hi_v[:, -1] = end_v
        hi_a = np.ones(as_.shape)
        if jerk:
            hi_a[:, 0] = hi_a[:, -1] = 0.0
        one_j = np.ones(js.numel())
        lbx = np.concatenate([[1e-6], lo_q.T.ravel(), -hi_v.T.ravel(), -hi_a.T.ravel(), -one_j])
        ubx = np.concatenate([[1.0], hi_q.T.ravel(), hi_v.T.ravel(), hi_a.T.ravel(), one_j])
        x0 = np.concatenate(
            [
                [guess.h / h_max],
                guess.q.ravel(),
                (guess.v / self.vmax).ravel(),
                (guess.a / self.amax).ravel(),
                np.zeros(0) if guess.j is None else (guess.j / self.jmax).ravel(),
            ]
        )
        x0 = np.clip(x0, lbx, ubx)
        lbg_all = np.concatenate(lbg)
        ubg_all = np.concatenate([np.zeros(n_eq), np.full(lbg_all.size - n_eq, np.inf)])
        sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg_all, ubg=ubg_all)
        st = solver.stats()
        xv = np.asarray(sol["x"], dtype=float).ravel()
        k = 1
        qv = xv[k : k + nq * (n + 1)].reshape(n + 1, nq)
        k += nq * (n + 1)
        vv = xv[k : k + nq * (n + 1)].reshape(n + 1, nq) * self.vmax
        k += nq * (n + 1)
        na = as_.shape[1]
        av = xv[k : k + nq * na].reshape(na, nq) * self.amax
        k += nq * na
        jv = xv[k:].reshape(n, nq) * self.jmax if jerk else None
        out = Knots(float(xv[0]) * h_max, qv, vv, av, jv)
        return out, str(st["return_status"]), bool(st["success"]), int(st.get("iter_count", 0))
