"""Plots (matplotlib, headless): learning curves, joint profiles, the time-acceleration frontier.

Every function builds a :class:`matplotlib.figure.Figure` without pyplot (no window, no global
state, works headless) and returns it; with ``path`` it also saves it (PNG, or any format
matplotlib knows from the suffix). Needs the ``viz`` extra (matplotlib).

- :func:`plot_learning_curves`: greedy-evaluation metrics against env steps, the median over
  seeds and the spread (min-max or inter-quartile band), from ``benchmarks/learning.py`` rows
  (``benchmarks/results/learning_*.jsonl``) or a run's ``train/eval.jsonl``.
- :func:`plot_joint_profiles`: per joint, positions, velocities and accelerations of each
  method against the limits (the paper's Fig. 5).
- :func:`plot_frontier`: time to rest against the acceleration cap
  (``benchmarks/frontier.py`` rows, ``benchmarks/results/frontier_*.jsonl``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

import numpy as np

from reftraj.errors import ConfigError
from reftraj.viz._style import method_color

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from reftraj.limits import Limits
    from reftraj.timing.trajectory import Trajectory

__all__ = ["plot_frontier", "plot_joint_profiles", "plot_learning_curves", "read_jsonl"]

#: Axis labels of the learning-curve metrics (keys of the evaluation rows).
METRIC_LABELS = {
    "eval_verified": "greedy policy verified (fraction)",
    "eval_time_to_rest": "greedy time to rest [s]",
    "eval_success": "paper's success (fraction)",
    "eval_time_to_goal": "greedy time to goal radius [s]",
    "eval_reached": "goal reached (fraction)",
    "eval_max_acceleration": "max joint acceleration [rad/s²]",
}


#: Metrics that are fractions per seed (often 0 or 1): drawn as the mean over seeds, no band.
FRACTIONS = ("eval_verified", "eval_success", "eval_reached")


def _figure(width: float, height: float) -> Figure:
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise ConfigError(
            "plots need matplotlib: pip install 'reftraj[viz]'", input="matplotlib"
        ) from exc
    return Figure(figsize=(width, height), layout="constrained")


def _save(fig: Figure, path: str | FsPath | None, dpi: int) -> None:
    if path is not None:
        out = FsPath(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=dpi)


def read_jsonl(path: str | FsPath) -> list[dict[str, Any]]:
    """The rows of a JSON-lines file (``NaN`` and ``null`` both read as missing values).

    Raises:
        ConfigError: the file is missing or a line is not a JSON object.
    """
    p = FsPath(path)
    if not p.is_file():
        raise ConfigError(f"{p} does not exist", input=str(p))
    rows = []
    for i, line in enumerate(p.read_text().splitlines(), 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except ValueError as exc:
            raise ConfigError(f"{p}:{i} is not JSON: {exc}", input=str(p)) from exc
        if not isinstance(row, dict):
            raise ConfigError(f"{p}:{i} is not a JSON object", input=str(p))
        rows.append(row)
    return rows


def _num(x: Any) -> float:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else math.nan


Source = str | FsPath | Mapping[str, Any]


def _load(
    sources: Iterable[Source] | str | FsPath,
) -> list[tuple[list[dict[str, Any]], FsPath | None]]:
    """Each source's rows, with its path (None for a row given as a dict)."""
    if isinstance(sources, (str, FsPath)):
        sources = [sources]
    return [
        ([dict(s)], None) if isinstance(s, Mapping) else (read_jsonl(s), FsPath(s)) for s in sources
    ]


def _curves(
    loaded: list[tuple[list[dict[str, Any]], FsPath | None]],
) -> dict[str, list[list[dict[str, Any]]]]:
    """Group -> list of curves (one per seed), each a list of evaluation rows.

    A row with an ``evaluations`` list is one seed's curve (``benchmarks/learning.py``),
    grouped by task, variant and plant; a file of rows with a ``step`` is one curve
    (``train/eval.jsonl``), named after its run folder (or its own name).
    """
    groups: dict[str, list[list[dict[str, Any]]]] = {}
    loose: list[dict[str, Any]] = []
    for rows, name in loaded:
        evals = [r for r in rows if "step" in r and "evaluations" not in r]
        if evals and name is not None:
            label = name.parent.parent.name if name.parent.name == "train" else name.stem
            groups.setdefault(label, []).append(evals)
            continue
        loose += evals
        for r in rows:
            if isinstance(r.get("evaluations"), list):
                parts = [str(r[k]) for k in ("task", "variant", "plant") if r.get(k) is not None]
                groups.setdefault(" ".join(parts) or "run", []).append(r["evaluations"])
    if loose:
        groups.setdefault("run", []).append(loose)
    if not groups:
        raise ConfigError(
            "plot_learning_curves found no learning curve: give benchmarks/learning.py rows "
            "(with 'evaluations') or train/eval.jsonl files (rows with 'step')",
            input="rows_or_paths",
        )
    return groups


def plot_learning_curves(
    rows_or_paths: Iterable[Source] | str | FsPath,
    metrics: Sequence[str] = ("eval_verified", "eval_time_to_rest"),
    *,
    band: str = "minmax",
    show_seeds: bool = True,
    rest_bound: float | None = None,
    path: str | FsPath | None = None,
    dpi: int = 120,
) -> Figure:
    """Learning curves of the greedy evaluations against env steps.

    One panel per metric: the median over seeds as a line and their spread as a band, one
    colour per group.

    Args:
        rows_or_paths: ``benchmarks/learning.py`` rows (dicts with ``evaluations``) or paths of
            their ``.jsonl`` files (grouped by task, variant and plant), or paths of
            ``train/eval.jsonl`` files (each one seed, grouped by its run folder's name).
        metrics: keys of the evaluation rows, one panel each (see :data:`METRIC_LABELS`).
        band: ``"minmax"`` (the band spans all seeds) or ``"iqr"`` (25th to 75th percentile).
        show_seeds: also draw each seed's curve, thin.
        rest_bound: draw this time [s] (the rest-to-rest bound) on time panels; default: the
            rows' ``rest_bound`` where they give one.
        path: save the figure there.
        dpi: resolution of the saved image.

    Each seed's curve is held constant between its evaluations (they fall on different
    steps); missing values (a policy that did not reach the goal has no time) leave gaps, and
    the median is over the seeds that have a value. Fractions (:data:`FRACTIONS`, per seed
    often 0 or 1) are drawn as the mean over seeds: the fraction of seeds verified.

    Returns:
        The figure: one axes per metric, x label ``env steps``.
    """
    if band not in ("minmax", "iqr"):
        raise ConfigError(f"band must be 'minmax' or 'iqr', got {band!r}", input="band", value=band)
    if not metrics:
        raise ConfigError("metrics must name at least one metric", input="metrics")
    loaded = _load(rows_or_paths)
    groups = _curves(loaded)
    bound = rest_bound
    if bound is None:
        found = {
            float(r["rest_bound"])
            for rows, _ in loaded
            for r in rows
            if isinstance(r.get("rest_bound"), (int, float))
        }
        bound = found.pop() if len(found) == 1 else None
    fig = _figure(6.5, 2.6 * len(metrics))
    axes = fig.subplots(len(metrics), 1, sharex=True, squeeze=False)[:, 0]
    for gi, (label, curves) in enumerate(groups.items()):
        color = method_color(gi)
        steps = np.unique(np.concatenate([[r["step"] for r in c] for c in curves]).astype(float))
        for ax, metric in zip(axes, metrics, strict=True):
            grid = np.full((len(curves), len(steps)), np.nan)
            fraction = metric in FRACTIONS
            for k, c in enumerate(curves):
                xs = np.array([float(r["step"]) for r in c])
                ys = np.array([_num(r.get(metric)) for r in c])
                idx = np.searchsorted(xs, steps, side="right") - 1  # held since the last eval
                ok = idx >= 0
                grid[k, ok] = ys[idx[ok]]
                if show_seeds and not fraction and len(curves) > 1:
                    ax.step(xs, ys, where="post", color=color, alpha=0.3, linewidth=0.7)
            n = len(curves)
            seeds = f"{n} seed{'s' if n != 1 else ''}"
            if fraction:
                with np.errstate(all="ignore"):
                    mean = np.nansum(grid, axis=0) / np.isfinite(grid).sum(axis=0)
                ax.step(
                    steps,
                    mean,
                    where="post",
                    color=color,
                    linewidth=2,
                    label=f"{label}: mean of {seeds}",
                )
                continue
            med, lo, hi = _spread(grid, band)
            ax.step(
                steps,
                med,
                where="post",
                color=color,
                linewidth=2,
                label=f"{label}: median of {seeds}",
            )
            if n == 1:  # one seed: its curve is the median, there is no spread
                continue
            ax.fill_between(
                steps,
                lo,
                hi,
                step="post",
                color=color,
                alpha=0.2,
                label="min-max over seeds" if band == "minmax" else "25-75 % of seeds",
            )
    for ax, metric in zip(axes, metrics, strict=True):
        ax.set_ylabel(METRIC_LABELS.get(metric, metric), fontsize=9)
        if metric in FRACTIONS:
            ax.set_ylim(-0.05, 1.05)
        ax.grid(True, alpha=0.3)
        if not any(np.isfinite(np.asarray(ln.get_ydata(), float)).any() for ln in ax.get_lines()):
            ax.text(
                0.5,
                0.5,
                "no value yet (no verified motion)",
                transform=ax.transAxes,
                ha="center",
                va="center",
                color="0.4",
            )
        if bound is not None and "time" in metric:
            ax.axhline(
                bound, color="k", linestyle="--", linewidth=1, label=f"rest bound {bound:.3f} s"
            )
        ax.legend(fontsize=7, loc="best")
    axes[-1].set_xlabel("env steps")
    axes[0].set_title("Learning curves (greedy evaluations)")
    _save(fig, path, dpi)
    return fig


def _spread(grid: np.ndarray, band: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median and band over the seeds (rows) of ``grid``, NaN where no seed has a value."""
    have = np.isfinite(grid).any(axis=0)
    med, lo, hi = (np.full(grid.shape[1], np.nan) for _ in range(3))
    g = grid[:, have]
    if g.size:
        med[have] = np.nanmedian(g, axis=0)
        if band == "minmax":
            lo[have], hi[have] = np.nanmin(g, axis=0), np.nanmax(g, axis=0)
        else:
            lo[have], hi[have] = np.nanpercentile(g, [25, 75], axis=0)
    return med, lo, hi


_QUANTITIES = {
    "position": ("q", "position [rad]", None),
    "velocity": ("qd", "velocity [rad/s]", "velocity"),
    "acceleration": ("qdd", "acceleration [rad/s²]", "acceleration"),
    "jerk": ("jerk", "jerk [rad/s³]", "jerk"),
}


def plot_joint_profiles(
    trajectories: Mapping[str, Trajectory] | Sequence[tuple[str, Trajectory]],
    limits: Limits,
    quantities: Sequence[str] = ("position", "velocity", "acceleration"),
    *,
    title: str | None = None,
    path: str | FsPath | None = None,
    dpi: int = 110,
) -> Figure:
    """Per-joint profiles of each method against the limits (the paper's Fig. 5).

    Args:
        trajectories: method name -> trajectory (or pairs), each in its method's colour (the
            same colours as the replay's arms).
        limits: the robot's limits: positions [lower, upper], velocity, acceleration and jerk
            bounds drawn as dashed lines.
        quantities: rows of the grid, from ``"position"``, ``"velocity"``,
            ``"acceleration"``, ``"jerk"``.
        title: the figure's title (default: none).
        path: save the figure there.
        dpi: resolution of the saved image.

    Returns:
        The figure: a grid of len(quantities) x nq axes (one column per joint, titled with its
        name), x label ``time [s]``.

    Raises:
        ConfigError: no trajectory, an unknown quantity, or a joint count other than the
            limits'.
    """
    items = dict(trajectories)
    if not items:
        raise ConfigError("plot_joint_profiles needs at least one trajectory", input="trajectories")
    bad = [q for q in quantities if q not in _QUANTITIES]
    if bad or not quantities:
        raise ConfigError(
            f"quantities must be among {sorted(_QUANTITIES)}, got {list(quantities)}",
            input="quantities",
            value=list(quantities),
        )
    n = limits.n
    for name, traj in items.items():
        if traj.nq != n:
            raise ConfigError(
                f"trajectory {name!r} has {traj.nq} joints but the limits have {n}",
                input=f"trajectories[{name!r}]",
                value=traj.nq,
            )
    fig = _figure(2.3 * n + 0.6, 2.0 * len(quantities) + 0.8)
    axes = fig.subplots(len(quantities), n, sharex=True, squeeze=False)
    for row, quantity in enumerate(quantities):
        attr, ylabel, lim_attr = _QUANTITIES[quantity]
        for j in range(n):
            ax = axes[row, j]
            for i, (name, traj) in enumerate(items.items()):
                ax.plot(
                    traj.t,
                    getattr(traj, attr)[:, j],
                    color=method_color(i),
                    linewidth=1.2,
                    label=name,
                )
            if lim_attr is None:
                lims = [float(limits.lower[j]), float(limits.upper[j])]
            else:
                b = float(getattr(limits, lim_attr)[j])
                lims = [-b, b]
            for v in lims:
                ax.axhline(v, color="k", linestyle="--", linewidth=0.8)
            if row == 0:
                ax.set_title(limits.names[j], fontsize=9)
            if j == 0:
                ax.set_ylabel(ylabel)
            if row == len(quantities) - 1:
                ax.set_xlabel("time [s]")
            ax.grid(True, alpha=0.3)
            ax.tick_params(labelsize=7)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    from matplotlib.lines import Line2D

    handles.append(Line2D([], [], color="k", linestyle="--", linewidth=0.8))
    labels.append("limits")
    if title:
        fig.suptitle(title)
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 6), fontsize=8)
    _save(fig, path, dpi)
    return fig


def plot_frontier(
    rows: Iterable[Mapping[str, Any]] | str | FsPath,
    task: str | None = None,
    *,
    path: str | FsPath | None = None,
    dpi: int = 120,
) -> Figure:
    """The frontier: time to rest at the goal against the acceleration cap.

    One line per method (verified motions only), the rest-to-rest bound dashed.

    Args:
        rows: ``benchmarks/frontier.py`` rows (``task``, ``cap``, ``method``,
            ``time_to_rest``) or the path of their ``.jsonl`` file.
        task: the task to plot (default: the only one in the rows).
        path: save the figure there.
        dpi: resolution of the saved image.

    Returns:
        The figure: x ``acceleration cap [x the published limits]`` (log 2), y ``time to rest
        at the goal [s]``.

    Raises:
        ConfigError: no row of that task with a time, or several tasks and none chosen.
    """
    data = read_jsonl(rows) if isinstance(rows, (str, FsPath)) else [dict(r) for r in rows]
    tasks = sorted({str(r.get("task")) for r in data})
    if task is None:
        if len(tasks) != 1:
            raise ConfigError(
                f"the rows hold tasks {tasks}; choose one with task=...", input="task", value=tasks
            )
        task = tasks[0]
    mine = [r for r in data if r.get("task") == task and _num(r.get("time_to_rest")) > 0]
    mine = [r for r in mine if r.get("verified") is not False]
    if not mine:
        raise ConfigError(
            f"no frontier row of task {task!r} has a verified time to rest (tasks: {tasks})",
            input="task",
            value=task,
        )
    methods = list(dict.fromkeys(str(r["method"]) for r in mine))
    fig = _figure(6.5, 4.2)
    ax = fig.subplots()
    colours = iter(range(len(methods)))
    markers = iter("osD^vPX*" * 4)
    size = 9.0
    for method in methods:
        pts = sorted(
            (float(r["cap"]), float(r["time_to_rest"])) for r in mine if r["method"] == method
        )
        xs, ys = zip(*pts, strict=True)
        if method == "bound":
            ax.plot(xs, ys, "k--", label="bound (obstacles ignored)")
        else:
            # shrinking markers: methods with equal times stay visible
            ax.plot(
                xs,
                ys,
                "-",
                marker=next(markers),
                markersize=size,
                color=method_color(next(colours)),
                label=method,
            )
            size = max(size - 1.2, 3.0)
    ax.set_xscale("log", base=2)
    ax.set_xlabel("acceleration cap [x the published limits]")
    ax.set_ylabel("time to rest at the goal [s]")
    ax.set_title(f"{task}: time to rest vs acceleration cap (verified motions)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    _save(fig, path, dpi)
    return fig
