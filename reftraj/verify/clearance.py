"""The certified clearance bound between the samples (branch and bound on the segments)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from reftraj.collision import CollisionChecker

__all__ = ["CLEARANCE_BOUND_TOL"]


FloatArray = NDArray[np.float64]

#: The certified clearance bound is refined until it is within this much of the smallest
#: clearance found at the samples and between them [m] (or the query budget is spent).
CLEARANCE_BOUND_TOL = 5e-4
_CLEARANCE_QUERIES = 2000


def _clearance_bound(
    checker: CollisionChecker, q: FloatArray, clearances: FloatArray | None
) -> float | None:
    """Certified lower bound on the clearance between the samples (see ``Verdict``).

    On a piece of motion from ``a`` to ``b`` (clearances ``d_a``, ``d_b``) no point moves more
    than ``m = motion_bound(b - a)``, so the clearance on it is at least
    ``min(d_a, d_b, (d_a + d_b - m) / 2)``. Branch and bound: the piece with the lowest bound
    is halved (one distance query at its middle) until every piece's bound is within
    :data:`CLEARANCE_BOUND_TOL` of the smallest clearance seen, or the query budget is spent;
    the result is the lowest bound left (always a valid lower bound).
    """
    import heapq

    reach = getattr(checker, "joint_reach", None)
    if clearances is None or reach is None or len(q) == 0:
        return None
    best = float(np.min(clearances))
    if len(q) == 1 or not math.isfinite(best):
        return best

    def lower(a: FloatArray, b: FloatArray, da: float, db: float) -> float:
        m = float((np.abs(b - a) @ reach).max()) if reach.size else 0.0
        return min(da, db, 0.5 * (da + db - m))

    heap = [
        (
            lower(q[k], q[k + 1], clearances[k], clearances[k + 1]),
            k,
            q[k],
            q[k + 1],
            clearances[k],
            clearances[k + 1],
        )
        for k in range(len(q) - 1)
    ]
    heapq.heapify(heap)
    count = len(heap)
    for _ in range(_CLEARANCE_QUERIES):
        lb, _, a, b, da, db = heap[0]
        if lb >= best - CLEARANCE_BOUND_TOL:
            break
        heapq.heappop(heap)
        mid = 0.5 * (a + b)
        dm = float(checker.clearance(mid))
        best = min(best, dm)
        for lo, hi, dlo, dhi in ((a, mid, da, dm), (mid, b, dm, db)):
            count += 1
            heapq.heappush(heap, (lower(lo, hi, dlo, dhi), count, lo, hi, dlo, dhi))
    return float(heap[0][0])
