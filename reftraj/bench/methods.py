"""Every method through the same simulator and the same metrics.

A *method* turns a task and its reference path into a :class:`~reftraj.control.Controller`;
:func:`evaluate` runs it with :func:`~reftraj.rollout.rollout` on one plant and scores it with
:func:`~reftraj.metrics.metrics` (the independent verifier included). The baselines of the
paper's Table I:

* ``rrt-pid``: the RRT + shortcut path tracked by a PID controller whose gains and reference
  speed are tuned per task (:func:`~reftraj.bench.pid_tuning.tune_pid`): the paper's "fine-tuned
  PID", tuned within the robot's acceleration limits; on an executable plant it hands over to
  the finisher (:func:`~reftraj.control.finisher.finish`: Ruckig to rest at the goal);
* ``rrt-pid-unlimited``: the same tuning without the acceleration limits - on the velocity
  plant only (the paper's, which lets it exceed them; on the acceleration plant it would be
  ``rrt-pid`` again);
* ``rrt-ruckig-stop`` / ``rrt-ruckig-blend``: the same path time-parameterized by Ruckig under
  the velocity, acceleration and jerk limits (stopping at every waypoint / blending through
  them), played as velocity commands; they end at rest at the goal by construction;

``optimal``: the time-optimal rest-to-rest motion around the obstacles
(:func:`~reftraj.optimize.optimal_motion`, CasADi + IPOPT), warm-started from the
``rrt-ruckig-blend`` trajectory of the same path, played as velocity commands: the yardstick
(the fastest verified of the optimized and the Ruckig motion, so never slower than Ruckig);

and ``rl``: a trained policy (any learner's :class:`~reftraj.learners.protocol.Policy`), with the
same finisher on an executable plant (:func:`evaluate_policy_method`).

On the ``velocity`` plant (``paper=True``) methods run as in the paper: until the first entry
into the goal radius, no finisher; those numbers are the paper's yardstick and labelled so.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from reftraj.control.controller import Controller
from reftraj.metrics import Metrics, metrics
from reftraj.planning.path import Path
from reftraj.rollout import rollout
from reftraj.sim import DEFAULT_PLANT
from reftraj.tasks.task import Task
from reftraj.timing.trajectory import Trajectory

__all__ = [
    "BASELINES",
    "OPTIMAL",
    "MethodResult",
    "baseline_controller",
    "baselines_for",
    "evaluate",
    "evaluate_policy_method",
    "paper_table",
    "results_table",
    "run_baseline",
]

BASELINES = ("rrt-pid", "rrt-pid-unlimited", "rrt-ruckig-stop", "rrt-ruckig-blend")
#: The optimizer as a method (:func:`baseline_controller` builds it like a baseline).
OPTIMAL = "optimal"


def baselines_for(plant: str) -> tuple[str, ...]:
    """The baselines that make sense on ``plant``.

    All four on the velocity plant, the three that differ on a plant that enforces the acceleration
    limits.
    """
    if plant == "velocity":
        return BASELINES
    return tuple(b for b in BASELINES if b != "rrt-pid-unlimited")


@dataclass(frozen=True)
class MethodResult:
    """One method on one task.

    Attributes:
        method: method name.
        task: task name.
        metrics: the rollout's metrics; None when the method could not build a controller
            (e.g. no PID gains reached the goal within the limits): ``details["error"]`` says why.
        setup_time: seconds spent building the controller (tuning, time-parameterization).
        details: method-specific facts (PID gains, Ruckig fallbacks, ...).
        trajectory: the executed motion (the rollout's trajectory), None when the method
            failed to set up.
    """

    method: str
    task: str
    metrics: Metrics | None
    setup_time: float = 0.0
    details: dict[str, Any] = field(default_factory=dict)
    trajectory: Trajectory | None = field(default=None, repr=False, compare=False)

    @property
    def success(self) -> bool:
        """Whether the motion is executable.

        The motion is executable: verified rest to rest within the plant's limits, without
        collision (False when the method failed to set up).
        """
        return self.metrics is not None and self.metrics.success

    def row(self) -> dict[str, Any]:
        """The result as one flat row of the report tables and ``results.json``."""
        m = self.metrics
        if m is None:
            return {
                "method": self.method,
                "task": self.task,
                "success": False,
                "error": self.details.get("error"),
                "setup_time": self.setup_time,
            }
        v = m.verdict
        return {
            "method": self.method,
            "task": self.task,
            "plant": m.plant,
            "success": m.success,
            "verified": m.verified,
            "time_to_rest": m.time_to_rest,
            "rest_bound": m.rest_bound,
            "velocity_ratio": m.velocity_ratio,
            "acceleration_ratio": m.acceleration_ratio,
            "jerk_ratio": m.jerk_ratio,
            "violations": m.n_violations,
            "first_violation": None
            if v is None or v.first_violation is None
            else v.first_violation.message,
            "reached_clean": m.reached_clean,
            "time_to_goal": m.time_to_goal,
            "max_acceleration": m.max_acceleration,
            "rms_acceleration": m.rms_acceleration,
            "rms_jerk": m.rms_jerk,
            "collisions": m.n_collisions,
            "min_clearance": m.min_clearance,
            "clearance_bound": m.clearance_bound,
            "path_length": m.path_length,
            "velocity_bound_line": m.velocity_bound_line,
            "velocity_bound_path": m.velocity_bound_path,
            "reach_bound": m.reach_bound,
            "reach_bound_acc": m.reach_bound_acc,
            "setup_time": self.setup_time,
        }


def baseline_controller(
    method: str, task: Task, path: Path, plant: str = DEFAULT_PLANT, paper: bool = False
) -> tuple[Controller, dict[str, Any]]:
    """Build a baseline's controller for ``task`` along ``path`` (shortcut RRT path).

    Args:
        method: one of :data:`BASELINES` or :data:`OPTIMAL`.
        task: the task.
        path: the reference path.
        plant: the simulator plant the controller is tuned and finished for.
        paper: run as in the paper (no finisher: the PID stops at the goal radius).

    Returns:
        The controller and details of its construction.

    Raises:
        PlanningError: the method cannot be set up (no PID trial reached the goal, no
            collision-free hand-over to the finisher, ...).
    """
    from reftraj.bench.pid_tuning import PIDTuneConfig, tune_pid
    from reftraj.control.pid import PIDTracker
    from reftraj.control.player import TrajectoryPlayer
    from reftraj.errors import UnknownNameError
    from reftraj.timing.ruckig import TimingConfig, time_parameterize

    if method in ("rrt-pid", "rrt-pid-unlimited"):
        ratio = 1.0 if method == "rrt-pid" else None
        objective = "goal" if paper else "rest"  # what the method is judged by
        tune = PIDTuneConfig(max_acceleration_ratio=ratio, objective=objective)
        tuned = tune_pid(task, path, tune, plant=plant)
        pid = PIDTracker(path, tuned.config)
        details: dict[str, Any] = {"pid": tuned.config.to_dict(), "trials": len(tuned.trials)}
        if paper:
            return pid, details
        steps = math.ceil(tuned.time_to_goal / tuned.config.dt) + 1000  # past the goal entry
        return _finished(pid, task, plant, details, steps)
    if method in ("rrt-ruckig-stop", "rrt-ruckig-blend"):
        mode = method.rsplit("-", 1)[1]
        res = time_parameterize(
            path, task.robot.limits, TimingConfig(mode=mode), checker=task.checker
        )
        info = {"duration": res.trajectory.duration, "fallbacks": res.fallbacks}
        return TrajectoryPlayer(res.trajectory), info
    if method == OPTIMAL:
        return _optimal(task, path, plant)
    raise UnknownNameError("baseline", method, [*BASELINES, OPTIMAL], input="method")


def _optimal(task: Task, path: Path, plant: str) -> tuple[Controller, dict[str, Any]]:
    """The optimizer warm-started from Ruckig (blend) along ``path``."""
    from reftraj.control.player import TrajectoryPlayer
    from reftraj.errors import PlanningError
    from reftraj.optimize import optimal_motion
    from reftraj.timing.ruckig import TimingConfig, time_parameterize

    res = time_parameterize(
        path, task.robot.limits, TimingConfig(mode="blend"), checker=task.checker
    )
    opt = optimal_motion(task, seeds=(), initial=[res.trajectory], plant=plant)
    info = opt.summary()
    if opt.trajectory is None:
        statuses = "; ".join(f"{s.source}: {s.status}" for s in opt.starts)
        raise PlanningError(f"no verified optimal motion on {task.name} ({statuses})")
    return TrajectoryPlayer(opt.trajectory), info


def _finished(
    controller: Controller, task: Task, plant: str, details: dict[str, Any], max_steps: int = 1000
) -> tuple[Controller, dict[str, Any]]:
    """``controller`` handed over to the finisher (Ruckig to rest at the goal).

    ``max_steps`` bounds the controller's rollout in which the hand-over is chosen.
    """
    from reftraj.control.finisher import finish

    fin = finish(controller, task, plant=plant, max_steps=max_steps)
    return fin.controller, {**details, "finisher": fin.summary()}


def evaluate(
    controller: Controller,
    task: Task,
    method: str,
    reference: Path | None = None,
    max_steps: int = 1000,
    setup_time: float = 0.0,
    details: dict[str, Any] | None = None,
    plant: str = DEFAULT_PLANT,
    paper: bool = False,
) -> MethodResult:
    """Roll ``controller`` out on ``task`` on ``plant`` and score it.

    The score is :func:`~reftraj.metrics.metrics` of the rollout, with the clearance at every
    sample and the verifier's verdict on the whole motion.

    The rollout runs until the robot is at rest at the goal (or ``max_steps``); with ``paper``
    it stops at the first entry into the goal radius, as the paper's evaluation does.
    """
    r = rollout(
        controller,
        task,
        max_steps=max_steps,
        plant=plant,
        stop_on_goal=paper,
        stop_at_rest=not paper,
    )
    return MethodResult(
        method,
        task.name,
        metrics(r, task, reference=reference),
        setup_time,
        details or {},
        r.trajectory,
    )


def run_baseline(
    method: str,
    task: Task,
    path: Path,
    max_steps: int = 1000,
    plant: str = DEFAULT_PLANT,
    paper: bool = False,
) -> MethodResult:
    """Build and evaluate one baseline on ``plant``.

    A baseline that cannot be set up on this path (e.g. no tuned PID reaches the goal within the
    limits, no collision-free hand-over: a PlanningError) is a failed result with the reason in
    ``details["error"]``, not an exception.
    """
    from reftraj.errors import PlanningError

    t0 = time.perf_counter()
    try:
        ctrl, details = baseline_controller(method, task, path, plant=plant, paper=paper)
    except PlanningError as exc:
        return MethodResult(method, task.name, None, time.perf_counter() - t0, {"error": str(exc)})
    return evaluate(
        ctrl, task, method, path, max_steps, time.perf_counter() - t0, details, plant, paper
    )


def evaluate_policy_method(
    policy: Controller,
    task: Task,
    method: str,
    reference: Path | None = None,
    max_steps: int = 1000,
    details: dict[str, Any] | None = None,
    plant: str | None = None,
    paper: bool = False,
) -> MethodResult:
    """Evaluate a trained policy on ``task``.

    On an executable plant the policy hands over to the finisher (a hand-over that cannot be
    made collision-free is a failed result); with ``paper`` it is evaluated as in the paper.
    ``plant`` defaults to the policy's own (``policy.plant``).
    """
    from reftraj.errors import PlanningError

    plant = plant or str(getattr(policy, "plant", DEFAULT_PLANT))
    info = dict(details or {})
    t0 = time.perf_counter()
    ctrl: Controller = policy
    if not paper:
        try:
            ctrl, info = _finished(policy, task, plant, info)
        except PlanningError as exc:
            return MethodResult(method, task.name, None, 0.0, {**info, "error": str(exc)})
    return evaluate(
        ctrl, task, method, reference, max_steps, time.perf_counter() - t0, info, plant, paper
    )


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def results_table(results: list[MethodResult]) -> str:
    """The executable yardstick as a markdown table.

    Verdict, time to rest at the goal (and its ratio to the obstacle-free rest-to-rest bound), limit
    ratios, violations, clearance.

    Every number comes from the rollout on the result's plant and the independent verifier; a
    motion that breaks a limit of its plant's constraint set is "no" in the verified column.
    """
    head = (
        "| task | method | plant | verified | time to rest [s] | / rest bound | "
        "time to goal radius [s] | max vel / limit | max acc / limit | max jerk / limit | "
        "violations | min clearance, samples / certified [mm] | first violation |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for r in results:
        m = r.metrics
        if m is None:
            rows.append(
                f"| {r.task} | {r.method} | | failed: {r.details.get('error', '?')} ||||||||||"
            )
            continue
        clear = None if m.min_clearance is None else 1000 * m.min_clearance
        cert = None if m.clearance_bound is None else 1000 * m.clearance_bound
        ratio = None if m.time_to_rest is None else m.time_to_rest / m.rest_bound
        fv = m.verdict.first_violation if m.verdict is not None else None
        rows.append(
            f"| {r.task} | {r.method} | {m.plant} | {_fmt(m.success)} | {_fmt(m.time_to_rest)} "
            f"| {_fmt(ratio, 2)} | {_fmt(m.time_to_goal)} | {_fmt(m.velocity_ratio, 2)} | "
            f"{_fmt(m.acceleration_ratio, 2)} | {_fmt(m.jerk_ratio, 2)} | {m.n_violations} | "
            f"{_fmt(clear, 1)} / {_fmt(cert, 1)} | {'-' if fv is None else fv.message} |"
        )
    return head + "\n".join(rows) + "\n"


def paper_table(results: list[MethodResult]) -> str:
    """The paper's yardstick as a markdown table.

    Time to the first entry into the goal radius (whatever the speed there), reached without
    collision, accelerations in rad/s^2, and the lower bounds on that time. Label it as such
    wherever it is shown: these motions need not stop, and on the velocity plant need not respect
    the acceleration limits.
    """
    head = (
        "| task | method | plant | reached w/o collision | time to goal radius [s] "
        "| max acc [rad/s^2] | max acc / limit | RMS jerk [rad/s^3] | min clearance [mm] "
        "| any controller >=, vel / acc limits [s] |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for r in results:
        m = r.metrics
        if m is None:
            err = r.details.get("error", "?")
            rows.append(f"| {r.task} | {r.method} | | failed: {err} |||||||")
            continue
        clear = None if m.min_clearance is None else 1000 * m.min_clearance
        rows.append(
            f"| {r.task} | {r.method} | {m.plant} | {_fmt(m.reached_clean)} | "
            f"{_fmt(m.time_to_goal)} | {_fmt(m.max_acceleration, 1)} | "
            f"{_fmt(m.max_acceleration_ratio, 2)} | {_fmt(m.rms_jerk, 0)} | {_fmt(clear, 1)} | "
            f"{_fmt(m.reach_bound, 4)} / {_fmt(m.reach_bound_acc, 4)} |"
        )
    return head + "\n".join(rows) + "\n"
