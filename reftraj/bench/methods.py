"""Every method through the same simulator and the same metrics.

A *method* turns a task and its reference path into a :class:`~reftraj.control.Controller`;
:func:`evaluate` runs it with :func:`~reftraj.rollout.rollout` and scores it with
:func:`~reftraj.metrics.metrics`. The baselines of the paper's Table I:

* ``rrt-pid``: the RRT + shortcut path tracked by a PID controller whose gains and reference
  speed are tuned per task (:func:`~reftraj.control.pid.tune_pid`): the paper's "fine-tuned
  PID". Tuning keeps only runs within the robot's acceleration limits, as a controller for the
  real arm must (our simulator, like the paper's, enforces only positions and velocities);
* ``rrt-pid-unlimited``: the same tuning without the acceleration limits - the fastest PID the
  simulator allows, at accelerations the arm cannot make (for reference);
* ``rrt-ruckig-stop`` / ``rrt-ruckig-blend``: the same path time-parameterized by Ruckig under
  the velocity, acceleration and jerk limits (stopping at every waypoint / blending through
  them), played as velocity commands;

and ``rl``: a trained policy (any learner's :class:`~reftraj.learners.protocol.Policy`).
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
from reftraj.tasks.task import Task

__all__ = [
    "BASELINES",
    "MethodResult",
    "baseline_controller",
    "evaluate",
    "results_table",
    "run_baseline",
]

BASELINES = ("rrt-pid", "rrt-pid-unlimited", "rrt-ruckig-stop", "rrt-ruckig-blend")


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
    """

    method: str
    task: str
    metrics: Metrics | None
    setup_time: float = 0.0
    details: dict[str, Any] = field(default_factory=dict)

    @property
    def success(self) -> bool:
        """Reached the goal without collision (False when the method failed to set up)."""
        return self.metrics is not None and self.metrics.success

    def row(self) -> dict[str, Any]:
        m = self.metrics
        if m is None:
            return {
                "method": self.method,
                "task": self.task,
                "success": False,
                "error": self.details.get("error"),
                "setup_time": self.setup_time,
            }
        return {
            "method": self.method,
            "task": self.task,
            "success": m.success,
            "time_to_goal": m.time_to_goal,
            "max_acceleration": m.max_acceleration,
            "rms_acceleration": m.rms_acceleration,
            "rms_jerk": m.rms_jerk,
            "collisions": m.n_collisions,
            "min_clearance": m.min_clearance,
            "path_length": m.path_length,
            "velocity_bound_line": m.velocity_bound_line,
            "velocity_bound_path": m.velocity_bound_path,
            "reach_bound": m.reach_bound,
            "reach_bound_acc": m.reach_bound_acc,
            "setup_time": self.setup_time,
        }


def baseline_controller(method: str, task: Task, path: Path) -> tuple[Controller, dict[str, Any]]:
    """Build a baseline's controller for ``task`` along ``path`` (shortcut RRT path).

    Returns:
        The controller and details of its construction.
    """
    from reftraj.control.pid import PIDTracker, PIDTuneConfig, tune_pid
    from reftraj.control.player import TrajectoryPlayer
    from reftraj.errors import UnknownNameError
    from reftraj.timing.ruckig import TimingConfig, time_parameterize

    if method in ("rrt-pid", "rrt-pid-unlimited"):
        ratio = 1.0 if method == "rrt-pid" else None
        tuned = tune_pid(task, path, PIDTuneConfig(max_acceleration_ratio=ratio))
        return PIDTracker(path, tuned.config), {
            "pid": tuned.config.to_dict(),
            "trials": len(tuned.trials),
        }
    if method in ("rrt-ruckig-stop", "rrt-ruckig-blend"):
        mode = method.rsplit("-", 1)[1]
        res = time_parameterize(
            path, task.robot.limits, TimingConfig(mode=mode), checker=task.checker
        )
        details = {"duration": res.trajectory.duration, "fallbacks": res.fallbacks}
        return TrajectoryPlayer(res.trajectory), details
    raise UnknownNameError("baseline", method, list(BASELINES), input="method")


def evaluate(
    controller: Controller,
    task: Task,
    method: str,
    reference: Path | None = None,
    max_steps: int = 1000,
    setup_time: float = 0.0,
    details: dict[str, Any] | None = None,
) -> MethodResult:
    """Roll ``controller`` out on ``task`` and score it (clearance at every sample)."""
    r = rollout(controller, task, max_steps=max_steps)
    return MethodResult(
        method, task.name, metrics(r, task, reference=reference), setup_time, details or {}
    )


def run_baseline(method: str, task: Task, path: Path, max_steps: int = 1000) -> MethodResult:
    """Build and evaluate one baseline. A baseline that cannot be set up on this path (e.g. no
    tuned PID reaches the goal within the limits, a PlanningError) is a failed result with the
    reason in ``details["error"]``, not an exception."""
    from reftraj.errors import PlanningError

    t0 = time.perf_counter()
    try:
        ctrl, details = baseline_controller(method, task, path)
    except PlanningError as exc:
        return MethodResult(method, task.name, None, time.perf_counter() - t0, {"error": str(exc)})
    return evaluate(ctrl, task, method, path, max_steps, time.perf_counter() - t0, details)


def _fmt(x: Any, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float):
        return f"{x:.{digits}f}"
    return str(x)


def results_table(results: list[MethodResult]) -> str:
    """A markdown table: time to goal, accelerations, success per method and task.

    The last column is :func:`~reftraj.tasks.reach_time_bound`: no controller reaches the goal
    radius sooner (obstacles ignored), with velocity limits only / within acceleration limits.
    """
    head = (
        "| task | method | success | time to goal [s] | max acc [rad/s^2] | RMS acc [rad/s^2] "
        "| RMS jerk [rad/s^3] | min clearance [mm] | velocity bound, line / path [s] "
        "| any controller >=, vel / acc limits [s] |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    rows = []
    for r in results:
        m = r.metrics
        if m is None:
            rows.append(f"| {r.task} | {r.method} | failed: {r.details.get('error', '?')} ||||||||")
            continue
        clear = None if m.min_clearance is None else 1000 * m.min_clearance
        rows.append(
            f"| {r.task} | {r.method} | {_fmt(m.success)} | {_fmt(m.time_to_goal)} | "
            f"{_fmt(m.max_acceleration, 1)} | {_fmt(m.rms_acceleration, 1)} | "
            f"{_fmt(m.rms_jerk, 0)} | "
            f"{_fmt(clear, 1)} | {_fmt(m.velocity_bound_line)} / {_fmt(m.velocity_bound_path)} | "
            f"{_fmt(m.reach_bound, 4)} / {_fmt(m.reach_bound_acc, 4)} |"
        )
    return head + "\n".join(rows) + "\n"
