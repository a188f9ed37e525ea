"""See it: 3-D replays, plots and offscreen images (the ``viz`` extra).

- :func:`write_run_views`: a run folder's ``replay.html``, ``joint_profiles.png`` and
  ``learning_curves.png`` (what the HTML report embeds).
- :func:`replay_html`, :func:`replay_run`: a standalone HTML replay (meshcat's viewer) of one or
  more motions in a task's scene, with the goal, the reference path, a time slider and a play
  button; opens offline in a browser.
- :func:`plot_learning_curves`, :func:`plot_joint_profiles`, :func:`plot_frontier`: matplotlib
  figures (headless, Agg), each returned and optionally saved as PNG.
- :func:`render_rgb`, :class:`Renderer`, :class:`Camera`: an offscreen image (H, W, 3) uint8 of
  the robot in its scene, drawn by a small numpy z-buffer rasteriser (no display, no GPU, no
  OpenGL); :class:`HumanWindow` shows such images in a matplotlib window.

Numerics never import this package; it imports matplotlib only inside the plotting functions and
reads meshcat's JavaScript bundle only when writing a replay.
"""

from reftraj.viz.plots import plot_frontier, plot_joint_profiles, plot_learning_curves
from reftraj.viz.render import Camera, HumanWindow, Renderer, render_rgb
from reftraj.viz.replay import meshcat_viewer_js, read_run, replay_html, replay_run
from reftraj.viz.run_views import write_run_views

__all__ = [
    "Camera",
    "HumanWindow",
    "Renderer",
    "meshcat_viewer_js",
    "plot_frontier",
    "plot_joint_profiles",
    "plot_learning_curves",
    "read_run",
    "render_rgb",
    "replay_html",
    "replay_run",
    "write_run_views",
]
