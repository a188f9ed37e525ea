"""RRT and RRT-Connect in joint space: the planners of the paper's reference path.

:func:`plan` grows random trees in the joint-position box of the robot, with the Euclidean
joint-space metric, and returns a collision-free :class:`~reftraj.planning.path.Path` from the
start to the goal (both exact). Two algorithms:

* ``"rrt_connect"`` (Kuffner & LaValle 2000, the default): one tree from the start, one from the
  goal; each iteration extends one tree one step towards a random sample, then the other tree
  greedily connects (repeated steps) towards the new node; the trees swap roles every iteration.
* ``"rrt"`` (LaValle 1998): one tree, grown from the goal by default (``root``; the goals of the
  BookShelf tasks sit in narrow pockets that a tree grown from the start rarely enters); the
  sample is the other end with probability ``goal_bias``; the plan is found when an extension
  reaches the other end. The path is returned start -> goal either way.

Before growing trees both algorithms check the straight segment start -> goal; when it is free,
that segment is the path (it is also what shortcutting would make of any path).

Collision checking. A returned path always passes ``checker.path_free(path, resolution)``: its
edges are certified free (the whole straight motion, not samples of it; see
:mod:`reftraj.collision`) by the very routine ``path_free`` uses
(``checker.segment_collides_unchecked``), in path order (start -> goal). Each new node is
checked on its own first (most blocked extensions end in collision), then the edge is certified.
With ``lazy_resolution`` (the default) the trees grow with edges *sampled* at that coarser
resolution (configurations of :func:`~reftraj.collision.interpolate_segment`, one batch to
``any_in_collision``, coarse to fine, stopping at the first collision: a fast filter, not a
certificate); when the trees meet, the edges of the path found are certified and the subtree
below the first edge that fails is pruned, and the search goes on (lazy collision checking, as
in Bohlin & Kavraki's Lazy PRM). Most tree edges never end up in a path, so this saves most of
the certification work (``docs/concepts.md`` has a measurement).

Randomness comes only from the ``rng`` argument: the same seed gives the same path, byte for
byte. The time budget only aborts a search; it never changes a search that finishes within it.
"""

from __future__ import annotations

from reftraj.planning.rrt.config import ALGORITHMS, ROOTS, PlanResult, RRTConfig
from reftraj.planning.rrt.config import config_from_dict as config_from_dict
from reftraj.planning.rrt.search import plan
from reftraj.planning.rrt.segments import SegmentChecker
from reftraj.planning.rrt.segments import _check_order as _check_order
from reftraj.planning.rrt.segments import _Tree as _Tree

__all__ = ["ALGORITHMS", "ROOTS", "PlanResult", "RRTConfig", "SegmentChecker", "plan"]
