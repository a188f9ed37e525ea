"""Colours and names shared by the replay, the plots and the renderer (internal)."""

from __future__ import annotations

#: One colour per method, in order of appearance (tab10 without green, which marks the goal).
METHOD_COLORS = (
    "#1f77b4",  # blue
    "#ff7f0e",  # orange
    "#9467bd",  # purple
    "#d62728",  # red
    "#8c564b",  # brown
    "#e377c2",  # pink
    "#17becf",  # cyan
    "#bcbd22",  # olive
)
#: The goal (ghost arm, marker) and the reference path.
GOAL_COLOR = "#2ca02c"
REFERENCE_COLOR = "#444444"


def method_color(i: int) -> str:
    """The colour of the ``i``-th method (cycles after eight)."""
    return METHOD_COLORS[i % len(METHOD_COLORS)]


def hex_to_rgb(color: str) -> tuple[float, float, float]:
    """``"#rrggbb"`` as (r, g, b) in [0, 1]."""
    c = color.lstrip("#")
    return (int(c[0:2], 16) / 255.0, int(c[2:4], 16) / 255.0, int(c[4:6], 16) / 255.0)
