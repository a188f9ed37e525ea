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

Targets the arm cannot reach give ``IKResult.success == False`` with a message; when the
target is reached but the solutions collide, ``IKResult.collisions`` and the message name the
pairs in collision (e.g. ``link5_0 <-> shelf_2``: move the target or the obstacle, or allow the
pair). Only invalid input (wrong shapes, NaN, a seed outside the limits, a non-rotation matrix)
raises :class:`~reftraj.errors.IKError`.

Modules: :mod:`~reftraj.ik.config` (:class:`IKConfig`, :class:`IKResult`),
:mod:`~reftraj.ik.kinematics` (:func:`frame_pose_function`, the reach bound),
:mod:`~reftraj.ik.ipopt` (the NLP), :mod:`~reftraj.ik.dls` (damped least squares),
:mod:`~reftraj.ik.solver` (:class:`IKSolver`).
"""

from reftraj.ik.config import IKConfig, IKResult
from reftraj.ik.kinematics import frame_pose_function
from reftraj.ik.solver import IKSolver

__all__ = ["IKConfig", "IKResult", "IKSolver", "frame_pose_function"]
