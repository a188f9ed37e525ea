"""Tutorial 7: see it - joint profiles, learning curves, the frontier, images and the 3-D replay.

``reftraj.viz`` (the ``viz`` extra: ``pip install "reftraj[viz]"``) draws what the library
computed: matplotlib figures (headless, no window), offscreen RGB images of the robot in its
scene (a small numpy rasteriser: no display, no GPU) and a 3-D replay of several motions as one
HTML file that opens offline in a browser. Everything is saved in the working folder.

Run: ``python docs/tutorials/07_visualize.py`` (about 15 s).
"""

from pathlib import Path

import numpy as np

import reftraj
from reftraj.bench import run_baseline
from reftraj.planning.reference import plan_reference
from reftraj.viz import (
    plot_frontier,
    plot_joint_profiles,
    plot_learning_curves,
    render_rgb,
    replay_html,
)

RESULTS = Path(__file__).resolve().parents[2] / "benchmarks" / "results"
task = reftraj.make_task("bookshelf-2")
ref = plan_reference(task, np.random.default_rng(0))

# Two executable motions: Ruckig blending through the reference path's waypoints, and the
# time-optimal motion warm-started from it (each played through the rollout and passed by the
# verifier).
motions = {}
for method in ("rrt-ruckig-blend", "optimal"):
    res = run_baseline(method, task, ref.path)
    assert res.success and res.trajectory is not None, method
    motions[method] = res.trajectory
    print(f"{method}: {res.trajectory.duration:.4f} s, verified")

# 1. The paper's Fig. 5: positions, velocities and accelerations of every joint against the
#    limits (dashed), one colour per method.
fig = plot_joint_profiles(motions, task.robot.limits, path="joint_profiles.png")
print("joint_profiles.png:", len(fig.axes), "panels")

# 2. Learning curves over seeds: the rows benchmarks/learning.py wrote (five seeds, BookShelf 1):
#    the fraction of seeds whose greedy policy is verified, and the time to rest (median, band,
#    each seed thin).
fig = plot_learning_curves(
    [RESULTS / "learning_bookshelf-1_full_acceleration.jsonl"], path="learning_curves.png"
)
print("learning_curves.png:", [ax.get_ylabel() for ax in fig.axes])

# 3. The time-acceleration frontier of benchmarks/frontier.py.
fig = plot_frontier(RESULTS / "frontier_bookshelf-1.jsonl", path="frontier.png")
print("frontier.png:", fig.axes[0].get_xlabel())

# 4. Offscreen images (what Gymnasium's render_mode="rgb_array" returns): start and goal.
start, goal = render_rgb(task, task.start), render_rgb(task, task.goal)
print("image:", start.shape, start.dtype, "- differs at the goal:", bool((start != goal).any()))
import matplotlib.image  # noqa: E402  (after the figures: the plots never need pyplot)

matplotlib.image.imsave("start_and_goal.png", np.hstack([start, goal]))

# 5. The 3-D replay: both arms played together in the bookcase, the goal and the reference
#    path drawn, one checkbox per method, play/pause and a time slider. It needs no server and
#    no network; replay.html#t=0.15 opens it paused at 0.15 s.
out = replay_html(task, motions, "replay.html", ref.path)
print(f"{out.name}: {out.stat().st_size / 1e6:.1f} MB, opens offline in any browser")

# For a folder written by `reftraj run`: reftraj.viz.write_run_views(folder) writes its replay,
# joint profiles and learning curve.
