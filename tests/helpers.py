"""Independent checks shared by several test files (their own code, not reftraj's)."""

from __future__ import annotations

import itertools
import math

import numpy as np

#: Resolution [rad] of the independent dense check, 4x finer than the checker's default 0.01.
DENSE = 0.0025


def dense_free(checker, path, step: float = DENSE) -> bool:
    """Independent check: every segment of ``path`` sampled every ``step`` rad (own
    interpolation), all samples checked in one batch."""
    pts = []
    for a, b in itertools.pairwise(path.waypoints):
        m = max(1, math.ceil(np.linalg.norm(b - a) / step))
        pts.append(a + (np.arange(m + 1)[:, None] / m) * (b - a))
    return not checker.in_collision_batch(np.concatenate(pts)).any()
