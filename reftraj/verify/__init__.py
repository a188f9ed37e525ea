"""The independent verifier: is a sampled trajectory executable on the arm it was made for?

:func:`verify` judges a :class:`~reftraj.timing.trajectory.Trajectory` against a task's robot
limits, scene, start and goal, sharing no code with the methods that produce trajectories. It
trusts the positions only: velocities, accelerations and jerks are recomputed from them by
finite differences, as a position controller that receives one sample every ``dt`` executes
them (the discrete model every plant of the simulator uses):

* the robot rests at ``q[0]`` before the first sample (three virtual samples equal to ``q[0]``
  precede it), so the first step's acceleration is ``qd[1] / dt`` and its jerk ``qdd[1] / dt``;
* ``qd[k] = (q[k] - q[k-1]) / dt`` is the velocity held during step k, ``qdd[k] = (qd[k] -
  qd[k-1]) / dt``, ``jerk[k] = (qdd[k] - qdd[k-1]) / dt``;
* after the last sample the controller holds ``q[-1]``: the two hold samples ``M`` and ``M + 1``
  (times ``M dt`` and ``(M + 1) dt``) are judged too, so stopping abruptly at the end counts
  as the acceleration (or jerk) it takes.

What is judged (each check reports a :class:`Violation` at its first sample):

* limits, by the plant the motion was made for (:data:`PLANT_CONSTRAINTS`): ``"velocity"`` (the
  paper's plant) judges position and velocity, ``"acceleration"`` adds acceleration, ``"jerk"``
  adds jerk. Every kind's ratio to its limit is reported for every plant (``ratios``,
  ``joint_ratios``); the position ratio is ``|q - centre| / half range`` (1 = at a limit).
  Derivative limits are judged with a relative tolerance ``rtol`` (default 1e-6) for rounding,
  positions with an absolute tolerance ``atol`` (default 1e-6 rad);
* collision: the whole straight joint-space motion between consecutive samples must be free
  (``checker.first_collision(q)``, certified continuous by the checker), the task's
  allowed-collision pairs left out (a checker that allows other pairs is refused); the minimum
  robot-scene clearance over the samples is reported with its sample;
* start and goal: ``max |q[0] - start|`` and ``max |q[-1] - goal|`` must be <= ``atol``;
* rest at the end: the velocity held during the last step must be no larger, per joint, than
  what one step within the limits can stop: ``a_max dt`` (the acceleration plant's own stops
  end so; a Ruckig rest-to-rest motion sampled at dt leaves at most ``a_max dt / 2``), and with a
  jerk-limited plant ``min(a_max dt, j_max dt^2)``, times ``1 + rtol``; ``rest_tol`` overrides
  it. The hold samples after the end are judged for acceleration and jerk as well, so stopping
  from that speed must keep the limits too. Rest at the start is the convention above.

The stored ``qd``, ``qdd`` and ``jerk`` of the trajectory are not used for judging; their largest
deviation from the finite differences is reported as information (``stored_deviation``).
"""

from __future__ import annotations

from reftraj.verify.checks import executed_derivatives, verify
from reftraj.verify.clearance import CLEARANCE_BOUND_TOL as CLEARANCE_BOUND_TOL
from reftraj.verify.verdict import (
    CHECK_KINDS,
    DEFAULT_VERIFY_PLANT,
    HOLD_SAMPLES,
    LIMIT_KINDS,
    LIMIT_RTOL,
    PLANT_CONSTRAINTS,
    POSITION_TOL,
    Verdict,
    Violation,
)

__all__ = [
    "CHECK_KINDS",
    "DEFAULT_VERIFY_PLANT",
    "HOLD_SAMPLES",
    "LIMIT_KINDS",
    "LIMIT_RTOL",
    "PLANT_CONSTRAINTS",
    "POSITION_TOL",
    "Verdict",
    "Violation",
    "executed_derivatives",
    "verify",
]
