"""Tutorial 6: the optimum as a yardstick - how far is each method from the fastest motion?

``reftraj.optimize.optimal_motion`` first tries the motions that attain the obstacle-free lower
bound on the time to rest (one that the verifier passes is the optimum), then solves a minimum-
time rest-to-rest problem (CasADi + IPOPT, on the simulator's own discrete model, around the
obstacles), warm-started from Ruckig along an RRT path. Every other method can then be measured
against the best motion we can find, not only against the obstacle-free bound. Here on
BookShelf task 1, beside Ruckig along the RRT path (see ``docs/optimum.md`` for the problem).

Run: ``python docs/tutorials/06_optimum.py`` (three RRT seeds, about 15 s; one seed in quick
mode).
"""

import os

import numpy as np

import reftraj
from reftraj.bench import results_table, run_baseline
from reftraj.optimize import OptimizeConfig, optimal_motion
from reftraj.planning.reference import plan_reference

quick = bool(os.environ.get("REFTRAJ_TUTORIAL_QUICK"))
task = reftraj.make_task("bookshelf-1")

seeds = (0,) if quick else (0, 1, 2)

# 1. The optimum. On BookShelf 1 the straight line to the goal misses the shelf: a motion at
#    the obstacle-free bound verifies, so it is the optimum, found in milliseconds.
res = optimal_motion(task, seeds=seeds)
print(f"optimal: {res.time:.4f} s to rest ({res.source}); at the bound: {res.at_bound}")
print(f"solve time {res.solve_time:.3f} s")

# 2. The NLP, as on a task where every bound motion collides (direct=False skips them): one
#    warm start per RRT seed (Ruckig blend along its shortcut path), each optimized; the
#    fastest motion the verifier passes is kept.
nlp = optimal_motion(task, seeds=seeds, config=OptimizeConfig(direct=False))
print(f"NLP: {nlp.time:.4f} s to rest ({nlp.source}); verified starts {nlp.n_verified}")
for start in nlp.starts:
    print(f"  {start.source}: {start.status}")
print(f"solve time {nlp.solve_time:.1f} s")

# 3. The bound: no motion, obstacles ignored, can be faster than this within the velocity and
#    acceleration limits. On BookShelf 1 the straight line is free, so the optimum meets it.
bound = task.rest_time_bound(reftraj.DEFAULT_DT)
print(f"obstacle-free rest-to-rest bound: {bound:.4f} s; optimum / bound = {res.time / bound:.3f}")
assert res.trajectory is not None and reftraj.verify(res.trajectory, task).ok

# 4. The baselines on the seed-0 path, and "optimal" as a method like them: the same rollout,
#    metrics and verifier, played by a TrajectoryPlayer.

ref = plan_reference(task, np.random.default_rng(0))
rows = [run_baseline(name, task, ref.path) for name in ("rrt-ruckig-blend", "optimal")]
print(results_table(rows))
for r in rows:
    assert r.metrics is not None and r.metrics.time_to_rest is not None
    print(f"{r.method}: {r.metrics.time_to_rest / res.time:.2f} x the optimum")
