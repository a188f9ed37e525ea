"""The cells that play one method's motion on one task.

``methods`` (Table I) on either plant, ``profiles`` (Figure 5: the per-joint accelerations as
an artifact) and ``frontier`` (the time to rest under an acceleration cap).
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from reftraj.bench.suite.cells import CellOutput
from reftraj.bench.suite.training import run_method, task_and_reference
from reftraj.errors import ConfigError
from reftraj.sim import DEFAULT_DT

__all__ = ["FRONTIER_METHODS", "frontier_cell", "methods_cell", "profiles_cell"]


def methods_cell(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """Table I: one method on one task and plant (the paper's yardstick on the velocity plant)."""
    task, path = task_and_reference(p["task"], p["seed"])
    res, facts = run_method(p["method"], task, path, s, p["seed"], p["plant"])
    row = {**res.row(), **facts, "yardstick": "paper" if p["plant"] == "velocity" else "rest"}
    # the task's obstacle-free bounds on every row, a failed run's (no metrics) too
    row["rest_bound"] = task.rest_time_bound(DEFAULT_DT)
    row["reach_bound"] = task.reach_time_bound(DEFAULT_DT)
    row["reach_bound_acc"] = task.reach_time_bound(DEFAULT_DT, acceleration_limited=True)
    row["reference_waypoints"] = len(path)
    return CellOutput([row])


def profiles_cell(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """Figure 5: one method's motion; its per-joint accelerations as an artifact."""
    task, path = task_and_reference(p["task"], p["seed"])
    plant = str(s["plant"])
    res, facts = run_method(p["method"], task, path, s, p["seed"], plant)
    row = {**res.row(), **facts}
    arts = {}
    traj = res.trajectory
    if traj is not None:
        buf = io.BytesIO()
        np.savez(buf, q=traj.q, qd=traj.qd, qdd=traj.qdd, jerk=traj.jerk, dt=traj.dt)
        arts["trajectory.npz"] = buf.getvalue()
        lim = task.robot.limits.acceleration
        row["max_acceleration_ratio_per_joint"] = [
            float(x) for x in np.max(np.abs(traj.qdd), axis=0) / lim
        ]
    return CellOutput([row], arts)


#: Without a binding jerk limit, the acceleration ramps to its cap in this time [s].
_NOJERK_RAMP = 5e-4
#: Frontier method -> (the method it runs, without a binding jerk limit).
FRONTIER_METHODS = {
    "ruckig-stop": ("rrt-ruckig-stop", False),
    "ruckig-blend": ("rrt-ruckig-blend", False),
    "ruckig-stop-nojerk": ("rrt-ruckig-stop", True),
    "ruckig-blend-nojerk": ("rrt-ruckig-blend", True),
    "pid": ("rrt-pid", False),
    "optimal": ("optimal", False),
    "rl": ("rl", False),
}


def frontier_cell(p: dict[str, Any], s: dict[str, Any]) -> CellOutput:
    """The frontier: one method under one acceleration cap (limits x cap) on one task."""
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    method, cap = str(p["method"]), float(p["cap"])
    base = make_task(p["task"])
    lim = base.robot.limits.scaled(acceleration=cap, jerk=cap)
    task = base.with_limits(lim)
    bound = task.rest_time_bound(DEFAULT_DT)
    head = {"method": method, "cap": cap, "rest_bound": bound}
    if method == "bound":
        return CellOutput([{**head, "verified": None, "time_to_rest": bound, "ratio_to_bound": 1}])
    if method not in FRONTIER_METHODS:
        raise ConfigError(
            f"unknown frontier method {method!r}: expected one of {['bound', *FRONTIER_METHODS]}",
            input="grid.methods",
            value=method,
        )
    name, nojerk = FRONTIER_METHODS[method]
    path = plan_reference(task, np.random.default_rng(p["seed"])).path
    run_task = (
        task.with_limits(lim.with_values(jerk=lim.acceleration / _NOJERK_RAMP)) if nojerk else task
    )
    res, facts = run_method(name, run_task, path, s, p["seed"], "acceleration")
    m = res.metrics
    ok = m is not None and m.success
    t = m.time_to_rest if ok else None
    row = {
        **head,
        **facts,
        "verified": ok,
        "time_to_rest": t,
        "ratio_to_bound": t / bound if t else None,
        "acceleration_ratio": None if m is None else m.acceleration_ratio,
        "jerk_ratio": None if m is None else m.jerk_ratio,
        "error": res.details.get("error"),
    }
    return CellOutput([row])
