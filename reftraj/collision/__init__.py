"""Collision checking of a robot against itself and a scene, through Pinocchio and Coal.

:class:`CollisionChecker` merges the robot's collision geometry and the scene's obstacles into
one Pinocchio ``GeometryModel`` with these pairs:

* the robot's self-collision pairs left after its SRDF (checked with ``self_margin``), and
* every moving robot geometry against every obstacle (checked with ``margin``),

less the allowed-collision pairs (``allowed``: robot link - obstacle or robot link - robot link
names, :mod:`~reftraj.collision.allowed`), which no query checks.

Robot geometry attached to the fixed base never moves, so its pairs with obstacles are
checked once, at construction (a fixed base that already collides with an obstacle is an error
unless the pair is allowed), and left out of every later query. ``checker.checked_pairs()``
lists the geometry pairs every query checks.

Single queries go through a per-joint broad phase (Pinocchio's ``TreeBroadPhaseManager`` over
Coal's ``SSaPCollisionManager``), which skips pairs whose bounding boxes are apart; batches go
through ``computeCollisionsInParallel`` on a pool of broad-phase managers, one per thread. Both
answer exactly as the naive all-pairs ``pinocchio.computeCollisions`` does (tested), only faster.

The checker takes a snapshot of the scene: after the scene changes (``scene.revision``), build a
new checker (``checker.stale`` tells).

Modules: :mod:`~reftraj.collision.checker` (:class:`CollisionChecker`, :class:`Distance`,
:func:`interpolate_segment`; configuration queries), :mod:`~reftraj.collision.motion` (its
segment, path and motion queries), :mod:`~reftraj.collision.model` (the merged geometry model
and its pairs), :mod:`~reftraj.collision.allowed` (allowed pairs by name),
:mod:`~reftraj.collision.reach` (how far each joint moves each geometry),
:mod:`~reftraj.collision.certify` (the certified continuous checks: the certificate is derived
there, the margin levels and the refinement).
"""

from reftraj.collision.checker import (
    DEFAULT_DT,
    DEFAULT_RESOLUTION,
    DEFAULT_TOLERANCE,
    CollisionChecker,
    Distance,
    interpolate_segment,
)

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_RESOLUTION",
    "DEFAULT_TOLERANCE",
    "CollisionChecker",
    "Distance",
    "interpolate_segment",
]
