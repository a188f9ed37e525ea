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


def random_policy_state(task, seed: int = 3) -> dict[str, object]:
    """A random TD3 actor's policy state for ``task`` (one hidden layer of 16)."""
    from reftraj.env.codec import ObservationCodec

    obs = ObservationCodec(task.robot.limits).empty().shape[0]
    sizes = [obs, 16, task.robot.nq]
    n = sum(i * o + o for i, o in itertools.pairwise(sizes))
    actor = np.random.default_rng(seed).normal(0.0, 0.5, n).astype(np.float32)
    return {"actor": actor, "sizes": sizes, "goal_conditioned": False, "plant": "acceleration"}
