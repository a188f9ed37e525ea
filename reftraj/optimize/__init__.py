"""Time-optimal rest-to-rest motions around the obstacles.

The yardstick every method is measured against (CasADi + IPOPT on the simulator's own model).

* :mod:`~reftraj.optimize.direct`: the motions that attain the obstacle-free lower bound on the
  time to rest, tried first (one that verifies is the optimum);
* :mod:`~reftraj.optimize.cover`: conservative covers of convex links (hulls, boxes,
  cylinders) by balls around exact convex pieces;
* :mod:`~reftraj.optimize.kinematics`: covering balls of the robot's shapes, their centres
  as CasADi expressions;
* :mod:`~reftraj.optimize.collision`: smooth distances of ball pairs and of balls to the
  scene's primitives;
* :mod:`~reftraj.optimize.problem`: the NLP (:class:`MinTimeProblem`) and how its solution is
  played on the control grid;
* :mod:`~reftraj.optimize.solve`: starts (sharing the fastest verified time across
  processes), active constraints, verification (:func:`optimize`, :func:`optimal_motion`).

See ``docs/optimum.md``.
"""

from reftraj.optimize.direct import bound_motions, rest_bound
from reftraj.optimize.problem import Knots, MinTimeProblem, OptimizeConfig
from reftraj.optimize.solve import (
    SUPPORTED_PLANTS,
    OptimumResult,
    StartResult,
    optimal_motion,
    optimize,
    ruckig_start,
)

__all__ = [
    "SUPPORTED_PLANTS",
    "Knots",
    "MinTimeProblem",
    "OptimizeConfig",
    "OptimumResult",
    "StartResult",
    "bound_motions",
    "optimal_motion",
    "optimize",
    "rest_bound",
    "ruckig_start",
]
