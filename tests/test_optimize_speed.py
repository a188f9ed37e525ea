"""The optimizer's work per start: stacked distance expressions, rounds, parallel starts."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from reftraj.optimize import MinTimeProblem, optimal_motion, optimize, ruckig_start
from reftraj.optimize.collision import BallPairs, pair_distances
from reftraj.tasks.task import Task


def test_stacked_distances_equal_each_configurations(bookshelf2: Task) -> None:
    """The NLP's one expression for the pairs of several points equals the per-point values."""
    prob = MinTimeProblem(bookshelf2)
    rng = np.random.default_rng(1)
    qs = bookshelf2.start + rng.uniform(-0.3, 0.3, (2, bookshelf2.robot.nq))
    ref = prob.clearances(qs)
    n_pairs = len(prob.pairs)
    picks = [np.sort(rng.choice(n_pairs, 40, replace=False)) for _ in range(2)]
    n_balls = len(prob.spheres)
    parts = [prob._parts(idx)[2].offset(n_balls * k) for k, idx in enumerate(picks)]
    q = ca.SX.sym("q", bookshelf2.robot.nq, 2)
    centres = ca.horzcat(prob.centres(q[:, 0]), prob.centres(q[:, 1]))
    expr = pair_distances(
        centres, np.tile(prob.spheres.radii, 2), prob.primitives, BallPairs.join(parts)
    )
    got = np.asarray(ca.Function("d", [q], [expr])(qs.T), dtype=float).ravel()
    # self pairs of both points first, then the scene pairs of both, each in the given order
    want = []
    ns = prob.pairs.self_a.shape[0]
    for selfs in (True, False):
        for k, idx in enumerate(picks):
            want += list(ref[k, idx[idx < ns] if selfs else idx[idx >= ns]])
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_a_verified_round_ends_the_start(tasks: dict[str, Task]) -> None:
    """On BookShelf 3 (RRT seed 1) the second round is verified: no third NLP is built."""
    task = tasks["bookshelf-3"]
    res = optimize(task, ruckig_start(task, 1))
    assert res.verified
    assert res.rounds <= 2  # the code before ran a third round after the verified second
    assert res.time == pytest.approx(task.rest_time_bound(0.0035))


def test_parallel_starts_give_the_same_motion(tasks: dict[str, Task]) -> None:
    task = tasks["bookshelf-1"]
    one = optimal_motion(task, seeds=(0, 1))
    two = optimal_motion(task, seeds=(0, 1), jobs=2)
    assert two.jobs == 2 and one.jobs == 1
    assert one.time == two.time and one.source == two.source
    assert [s.row()["time"] for s in one.starts] == [s.row()["time"] for s in two.starts]
    assert one.trajectory is not None and two.trajectory is not None
    np.testing.assert_array_equal(one.trajectory.q, two.trajectory.q)
    assert two.cpu_time > 0.0 and all(s.cpu_time > 0.0 for s in two.starts)
