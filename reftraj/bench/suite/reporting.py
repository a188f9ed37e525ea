"""A suite run's report: ``summary.md`` (mean, spread, median per group) and PNG plots.

:func:`write_report` reads a run folder (``run.json`` and the finished cells) and writes, in it,
``summary.md``: the header (command, commit, machine, date, how many cells finished; a quick
run says so at the top) and the kind's tables; and the kind's plots:

* ``methods`` (Table I): per task, plant and method the success count, the mean, standard
  deviation and median over seeds of the time to rest (acceleration plant) or of the time to
  the goal radius (the paper's yardstick, velocity plant), the limit ratios, the obstacle-free
  bounds, the paper's Table I beside ours, and RL against the PID seed by seed along the same
  reference (the Table I claim: faster / slower, the median ratio);
* ``learning`` (Figures 3 and 6): the final results per variant, how fast each learns (per
  seed the mean return without the reference terms over the run and the step of the first
  verified greedy evaluation) and ``curves_<task>.png``: the return without the reference terms
  and the greedy success against env steps, the mean over seeds with a one-standard-deviation
  band;
* ``profiles`` (Figure 5): ``accelerations_<task>.png``: every method's per-joint accelerations
  against the limits (:func:`reftraj.viz.plot_joint_profiles`);
* ``generalization`` (Table II): train / test / overall successes, the test goals outside the
  nominal goal's success ball apart, the paper's counts beside;
* ``frontier``: time to rest against the acceleration cap, ``frontier_<task>.png``
  (:func:`reftraj.viz.plot_frontier`);
* ``perf``: ours, the reference and their ratio per quantity.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from reftraj._io import atomic_write_text
from reftraj.bench.suite.cells import parse_key
from reftraj.bench.suite.config import KINDS
from reftraj.bench.suite.runner import _done_ids, read_rows

__all__ = ["PAPER_TABLE1", "PAPER_TABLE2", "cell_commits", "left_to_do", "stats", "write_report"]

#: The paper's Table I: time [s] to reach the goal (velocity plant, until the goal radius).
PAPER_TABLE1: dict[str, dict[str, float]] = {
    "rrt-pid": {
        "open-computer": 0.82, "bookshelf-1": 0.56, "bookshelf-2": 0.65, "bookshelf-3": 0.62,
        "bookshelf-4": 0.80, "bookshelf-5": 0.75, "bookshelf-6": 1.28,
    },
    "rl": {
        "open-computer": 0.22, "bookshelf-1": 0.34, "bookshelf-2": 0.26, "bookshelf-3": 0.25,
        "bookshelf-4": 0.48, "bookshelf-5": 0.55, "bookshelf-6": 0.50,
    },
}  # fmt: skip
#: Our method -> the paper's Table I row beside it (the paper's PID was not held to the
#: acceleration limits: our limited ``rrt-pid`` is no counterpart).
_PAPER_ROW = {"rrt-pid-unlimited": "rrt-pid", "rl": "rl"}
#: The paper's Table II: (W, H, N) -> (train reached, train goals, test reached, test goals).
PAPER_TABLE2 = {(100.0, 100.0, 10): (10, 10, 49, 50), (200.0, 200.0, 50): (49, 50, 45, 50)}


def _num(x: Any) -> float | None:
    if x is None or x == "" or isinstance(x, bool):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def stats(values: Iterable[Any]) -> dict[str, float | int | None]:
    """Summary statistics of the finite numbers among ``values``.

    ``n``, ``mean``, ``std`` (sample; 0 for one value), ``median``, ``min``, ``max`` (None where
    there are no numbers).
    """
    xs = [v for v in (_num(x) for x in values) if v is not None]
    if not xs:
        return {"n": 0, "mean": None, "std": None, "median": None, "min": None, "max": None}
    return {
        "n": len(xs),
        "mean": statistics.fmean(xs),
        "std": statistics.stdev(xs) if len(xs) > 1 else 0.0,
        "median": statistics.median(xs),
        "min": min(xs),
        "max": max(xs),
    }


def _f(x: Any, d: int = 3) -> str:
    v = _num(x)
    return "-" if v is None else f"{v:.{d}f}"


def _ms(s: dict[str, Any], d: int = 3) -> str:
    """``mean ± std (median m)``."""
    if not s["n"]:
        return "-"
    return f"{_f(s['mean'], d)} ± {_f(s['std'], d)} (median {_f(s['median'], d)})"


def _groups(
    rows: Sequence[dict[str, Any]], keys: Sequence[str]
) -> dict[tuple[Any, ...], list[dict[str, Any]]]:
    out: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for r in rows:
        out.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    return out


def _first(rows: Sequence[dict[str, Any]], key: str) -> Any:
    """The first value of ``key`` among ``rows`` (a failed run's row may lack it), else None."""
    return next((r[key] for r in rows if r.get(key) not in (None, "")), None)


def _optimized(row: dict[str, Any], blend: dict[tuple[Any, ...], Any]) -> bool:
    """Whether an ``optimal`` row's kept motion is an optimized one, not its Ruckig start."""
    if isinstance(row.get("optimized"), bool):
        return bool(row["optimized"])
    start = blend.get((row.get("task"), row.get("plant"), row.get("seed")))
    t = _num(row.get("time_to_rest"))
    return start is not None and t is not None and t < float(start) - 1e-9


def _at_bound(row: dict[str, Any]) -> bool:
    """Whether an ``optimal`` row's time to rest attains the obstacle-free bound.

    Its record, else its time against its ``rest_bound`` (the same bound).
    """
    if isinstance(row.get("optimum_at_bound"), bool):
        return bool(row["optimum_at_bound"])
    t, bound = _num(row.get("time_to_rest")), _num(row.get("rest_bound"))
    return t is not None and bound is not None and t <= bound + 1e-9


def _count(rows: Sequence[dict[str, Any]], key: str) -> str:
    ok = sum(1 for r in rows if r.get(key) is True)
    return f"{ok}/{len(rows)}"


# ---------------------------------------------------------------------------- per kind
def _methods(rows: list[dict[str, Any]], folder: Path) -> str:
    out = []
    rest = [r for r in rows if r.get("plant") != "velocity"]
    if rest:
        out.append(
            "## Executable yardstick (rest to rest at the goal, verified within the plant's "
            "limits)\n\n| task | plant | method | verified | time to rest [s] | / rest bound "
            "(mean) | time to goal radius [s] | max acc / limit (max) | rest bound [s] |\n"
            "|---|---|---|---|---|---|---|---|---|"
        )
        blend = {
            (r.get("task"), r.get("plant"), r.get("seed")): r.get("time_to_rest")
            for r in rest
            if r.get("method") == "rrt-ruckig-blend" and r.get("success") is True
        }
        for (task, plant, method), g in _groups(rest, ("task", "plant", "method")).items():
            ok = [r for r in g if r.get("success") is True]
            t = stats(r.get("time_to_rest") for r in ok)
            bound = _num(_first(g, "rest_bound"))
            ratio = None if t["mean"] is None or not bound else t["mean"] / bound
            verified = _count(g, "success")
            if method == "optimal":
                n = sum(_optimized(r, blend) for r in ok)
                verified += f" (optimized {n}/{len(g)}"
                at = sum(_at_bound(r) for r in ok)
                verified += f", at the bound {at}/{len(g)})" if at else ")"
            out.append(
                f"| {task} | {plant} | {method} | {verified} | {_ms(t)} | "
                f"{_f(ratio, 2)} | {_ms(stats(r.get('time_to_goal') for r in g))} | "
                f"{_f(stats(r.get('acceleration_ratio') for r in g)['max'], 2)} | {_f(bound)} |"
            )
        if any(r.get("method") == "optimal" for r in rest):
            out.append(
                "\n`optimal`: optimized k/n counts the seeds whose kept motion is an optimized "
                "one (at the bound m/n: those whose time to rest equals the obstacle-free "
                "bound, provably the optimum); on the others the optimizer verified no motion "
                "faster than its start, the "
                "Ruckig (blend) trajectory along the same path, and returned that (rows made "
                "before cells recorded it: judged by the time against that seed's "
                "`rrt-ruckig-blend`)."
            )
        out.append("")
    vel = [r for r in rows if r.get("plant") == "velocity"]
    if vel:
        out.append(
            "## The paper's yardstick (velocity plant: commands applied exactly, until the "
            "first entry into the goal radius; not executable on the arm)\n\n"
            "| task | method | reached w/o collision | time to goal radius [s] | paper's Table I "
            "[s] | max acc / limit (max) | bound, vel / acc limits [s] |\n"
            "|---|---|---|---|---|---|---|"
        )
        for (task, method), g in _groups(vel, ("task", "method")).items():
            ok = [r for r in g if r.get("reached_clean") is True]
            paper = PAPER_TABLE1.get(_PAPER_ROW.get(str(method), ""), {}).get(str(task))
            out.append(
                f"| {task} | {method} | {_count(g, 'reached_clean')} | "
                f"{_ms(stats(r.get('time_to_goal') for r in ok))} | {_f(paper, 2)} | "
                f"{_f(stats(r.get('acceleration_ratio') for r in g)['max'], 2)} | "
                f"{_f(_first(g, 'reach_bound'))} / {_f(_first(g, 'reach_bound_acc'))} |"
            )
        out.append(
            "\nThe paper's PID row is beside `rrt-pid-unlimited` (the paper's PID was not held to "
            "the acceleration limits) and its RL row beside `rl`."
        )
    paired = _rl_against_pid(rows)
    if paired:
        out.append(paired)
    return "\n".join(out)


#: plant -> (the PID row RL is paired with, the time compared, the column that says it counts).
_PAIRS = {
    "acceleration": ("rrt-pid", "time_to_rest", "success"),
    "velocity": ("rrt-pid-unlimited", "time_to_goal", "reached_clean"),
}


def _rl_against_pid(rows: list[dict[str, Any]]) -> str:
    """The paper's Table I comparison seed by seed: RL against the PID along the same reference.

    A seed's ``rl`` and PID cells plan the same reference (the cell's seed is the planner's), so
    they pair up. Per task and plant: the seeds where both finished, where RL is faster / slower
    (both counted), where only one of them counts (verified on the acceleration plant, reached
    without collision on the velocity plant), and the median ratio of their times.
    """
    lines = []
    groups = _groups(rows, ("task", "plant"))
    for (task, plant), g in sorted(groups.items(), key=lambda kv: str(kv[0][1]) != "acceleration"):
        if plant not in _PAIRS:
            continue
        pid_method, key, ok_key = _PAIRS[str(plant)]
        by = {(r.get("method"), r.get("seed")): r for r in g}
        seeds = [sd for (m, sd) in by if m == "rl" and (pid_method, sd) in by]
        if not seeds:
            continue
        faster = slower = only_rl = only_pid = 0
        ratios = []
        for sd in seeds:
            rl, pid = by[("rl", sd)], by[(pid_method, sd)]
            a = _num(rl.get(key)) if rl.get(ok_key) is True else None
            b = _num(pid.get(key)) if pid.get(ok_key) is True else None
            if a is not None and b is not None:
                faster += a < b
                slower += a > b
                ratios.append(a / b)
            else:
                only_rl += a is not None
                only_pid += b is not None
        lines.append(
            f"| {task} | {plant} | {pid_method} | {len(seeds)} | {faster} | {slower} | "
            f"{only_rl} / {only_pid} | {_f(statistics.median(ratios) if ratios else None, 2)} |"
        )
    if not lines:
        return ""
    return (
        "\n## RL against the PID along the same reference, seed by seed (the paper's Table I "
        "comparison)\n\nTime to rest, verified (acceleration plant); time to the goal radius, "
        "reached without collision (velocity plant).\n\n| task | plant | against | seeds | RL "
        "faster | RL slower | only RL / only the PID counts | median RL / PID |\n"
        "|---|---|---|---|---|---|---|---|\n" + "\n".join(lines)
    )


def _learning(rows: list[dict[str, Any]], folder: Path) -> str:
    final = [r for r in rows if r.get("row") == "final"]
    out = [
        "## Final greedy policy (handed over to the finisher)\n\n| task | variant | verified | "
        "time to rest [s] | final return w/o reference terms |\n|---|---|---|---|---|"
    ]
    curve = [r for r in rows if r.get("row") == "curve"]
    last: dict[tuple[Any, ...], list[float]] = {}
    for (task, var, _seed), g in _groups(curve, ("task", "variant", "seed")).items():
        vals = [v for v in (_num(r.get("return_no_reference")) for r in g) if v is not None]
        if vals:
            last.setdefault((task, var), []).append(vals[-1])
    for (task, var), g in _groups(final, ("task", "variant")).items():
        ok = [r for r in g if r.get("success") is True]
        out.append(
            f"| {task} | {var} | {_count(g, 'success')} | "
            f"{_ms(stats(r.get('time_to_rest') for r in ok))} | "
            f"{_ms(stats(last.get((task, var), [])), 1)} |"
        )
    out.append(_learning_speed(curve))
    for task in dict.fromkeys(r.get("task") for r in curve):
        name = f"curves_{task}.png"
        if _plot_curves([r for r in curve if r.get("task") == task], folder / name, str(task)):
            out.append(f"\n![learning curves, {task}]({name})")
    return "\n".join(out)


def _learning_speed(curve: list[dict[str, Any]]) -> str:
    """How fast each variant learns, per seed then over seeds.

    Per seed: the mean over all its evaluations of the return without the reference terms (the
    area under its learning curve over the run's length; the evaluations are equally spaced)
    and the env step of its first verified greedy evaluation.
    """
    out = [
        "\n## Learning speed (per seed, then mean ± std and median over seeds)\n\n"
        "| task | variant | mean return over the run w/o reference terms | "
        "seeds with a verified evaluation | first verified evaluation [env steps] |\n"
        "|---|---|---|---|---|"
    ]
    for (task, var), g in _groups(curve, ("task", "variant")).items():
        seeds = _groups(g, ("seed",))
        areas: list[float] = []
        firsts: list[float] = []
        for sg in seeds.values():
            sg = sorted(sg, key=lambda r: float(r["step"]))
            vals = [v for v in (_num(r.get("return_no_reference")) for r in sg) if v is not None]
            if vals:
                areas.append(statistics.fmean(vals))
            hit = [float(r["step"]) for r in sg if (_num(r.get("eval_verified")) or 0.0) > 0]
            if hit:
                firsts.append(hit[0])
        out.append(
            f"| {task} | {var} | {_ms(stats(areas), 1)} | {len(firsts)}/{len(seeds)} | "
            f"{_ms(stats(firsts), 0)} |"
        )
    return "\n".join(out)


def _plot_curves(rows: list[dict[str, Any]], path: Path, task: str) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:  # pragma: no cover - matplotlib is a dependency of the viz extra
        return False
    metrics = (("return_no_reference", "return without the reference terms"),
               ("eval_success", "greedy success rate"))  # fmt: skip
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for var, g in _groups(rows, ("variant",)).items():
        seeds = _groups(g, ("seed",))
        for ax, (m, label) in zip(axes, metrics, strict=True):
            curves = []
            for sg in seeds.values():
                pts = [(float(r["step"]), _num(r.get(m))) for r in sg]
                pts = [(x, y) for x, y in pts if y is not None]
                if pts:
                    curves.append(np.array(pts))
            if not curves:
                continue
            end = min(c[-1, 0] for c in curves)
            start = max(c[0, 0] for c in curves)
            grid = np.linspace(start, end, 50) if end > start else np.array([start])
            ys = np.array([np.interp(grid, c[:, 0], c[:, 1]) for c in curves])
            mean, std = ys.mean(axis=0), ys.std(axis=0)
            lo, hi = mean - std, mean + std
            if m == "eval_success":  # a rate: its band stays in [0, 1]
                lo, hi = np.clip(lo, 0.0, 1.0), np.clip(hi, 0.0, 1.0)
            (line,) = ax.plot(grid, mean, label=f"{var[0]} ({len(curves)} seeds)")
            ax.fill_between(grid, lo, hi, color=line.get_color(), alpha=0.2)
            ax.set_xlabel("env steps")
            ax.set_ylabel(label)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{task}: mean over seeds, band one standard deviation")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return True


def _profiles(rows: list[dict[str, Any]], folder: Path) -> str:
    from reftraj.tasks import make_task
    from reftraj.timing.trajectory import Trajectory

    out = [
        "## Per-joint peak accelerations / limit (seed 0)\n\n| task | method | verified | "
        "time to rest [s] | per joint |\n|---|---|---|---|---|"
    ]
    cells = {
        json.loads(p.read_text())["id"]: json.loads(p.read_text())
        for p in (folder / "cells").glob("*.json")
    }
    for task in dict.fromkeys(r.get("task") for r in rows):
        trajs = {}
        for r in rows:
            if r.get("task") != task or r.get("seed") != 0:
                continue
            per = r.get("max_acceleration_ratio_per_joint")
            out.append(
                f"| {task} | {r.get('method')} | {r.get('success')} | {_f(r.get('time_to_rest'))} "
                f"| {'-' if not per else ', '.join(f'{x:.2f}' for x in json.loads(per))} |"
            )
            for art in cells.get(r["cell"], {}).get("artifacts", []):
                with np.load(folder / "artifacts" / art) as z:
                    trajs[str(r.get("method"))] = Trajectory(
                        z["q"], z["qd"], z["qdd"], z["jerk"], float(z["dt"])
                    )
        if trajs:
            try:
                from reftraj.viz import plot_joint_profiles
            except ImportError:  # pragma: no cover
                continue
            name = f"accelerations_{task}.png"
            fig = plot_joint_profiles(
                trajs, make_task(str(task)).robot.limits, ("acceleration",),
                title=f"{task}: joint accelerations", path=folder / name,
            )  # fmt: skip
            import matplotlib.pyplot as plt

            plt.close(fig)
            out.append(f"\n![joint accelerations, {task}]({name})\n")
    return "\n".join(out)


def _generalization(rows: list[dict[str, Any]], folder: Path) -> str:
    out = [
        "## Goal generalization (reached without collision: the paper's count; executable: "
        "handed over to the finisher, verified)\n\n| (W, H, N) | seeds | train | test | overall | "
        "test outside the nominal goal's ball | executable train / test | paper train / test |\n"
        "|---|---|---|---|---|---|---|---|"
    ]
    for (w, h, n), g in _groups(rows, ("width_mm", "height_mm", "n_train")).items():

        def tot(k: str, g: list[dict[str, Any]] = g) -> int:
            return int(sum(_num(r.get(k)) or 0 for r in g))

        paper = PAPER_TABLE2.get((float(w), float(h), int(n)))
        ptxt = "-" if paper is None else f"{paper[0]}/{paper[1]} / {paper[2]}/{paper[3]}"
        out.append(
            f"| ({w:.0f}, {h:.0f}, {n}) | {len(g)} | {tot('train_reached')}/{tot('train_goals')} "
            f"| {tot('test_reached')}/{tot('test_goals')} | "
            f"{tot('train_reached') + tot('test_reached')}/{tot('train_goals') + tot('test_goals')}"
            f" | {tot('test_outside_reached')}/{tot('test_outside_ball')} | "
            f"{tot('train_executable')}/{tot('train_goals')} / "
            f"{tot('test_executable')}/{tot('test_goals')} | {ptxt} |"
        )
    out.append(
        "\nA test goal is outside the nominal goal's success ball when it lies farther than the "
        "goal radius from the task's goal: reaching the nominal goal would not count for it."
    )
    return "\n".join(out)


def _frontier(rows: list[dict[str, Any]], folder: Path) -> str:
    out = [
        "## Time to rest [s] against the acceleration cap (x the published limits)\n\n"
        "| task | method | cap | verified | time to rest [s] | / bound |\n|---|---|---|---|---|---|"
    ]
    agg = []
    for (task, method, cap), g in _groups(rows, ("task", "method", "cap")).items():
        t = stats(r.get("time_to_rest") for r in g if r.get("verified") in (True, None))
        ok = "-" if method == "bound" else _count(g, "verified")
        out.append(
            f"| {task} | {method} | {cap} | {ok} | {_ms(t)} | "
            f"{_f(stats(r.get('ratio_to_bound') for r in g)['mean'], 2)} |"
        )
        if t["median"] is not None:
            agg.append({"task": task, "method": method, "cap": cap, "time_to_rest": t["median"]})
    for task in dict.fromkeys(r["task"] for r in agg):
        try:
            from reftraj.viz import plot_frontier
        except ImportError:  # pragma: no cover
            break
        name = f"frontier_{task}.png"
        fig = plot_frontier([r for r in agg if r["task"] == task], task, path=folder / name)
        import matplotlib.pyplot as plt

        plt.close(fig)
        out.append(f"\n![frontier, {task}]({name})")
    return "\n".join(out)


def _perf(rows: list[dict[str, Any]], folder: Path) -> str:
    out = [
        "## Speed, ours beside the reference in the same run (median over seeds; ratio < 1: "
        "ours is faster)\n\n| measure | quantity | unit | ours | reference | reference value "
        "| ratio |\n|---|---|---|---|---|---|---|"
    ]
    for (m, q, ref), g in _groups(rows, ("measure", "quantity", "reference_name")).items():
        out.append(
            f"| {m} | {q} | {g[0].get('unit')} | {_f(stats(r.get('ours') for r in g)['median'])} "
            f"| {ref or '-'} | {_f(stats(r.get('reference') for r in g)['median'])} | "
            f"{_f(stats(r.get('ratio') for r in g)['median'], 2)} |"
        )
    return "\n".join(out)


#: kind -> its report: the function named ``_<kind>`` above (one for every kind, at import).
_KIND: dict[str, Callable[[list[dict[str, Any]], Path], str]] = {
    kind: globals()[f"_{kind}"] for kind in KINDS
}


def cell_commits(folder: str | Path) -> dict[str | None, int]:
    """Commit -> number of the run's finished cells it ran (None: a cell file without one)."""
    out: dict[str | None, int] = {}
    for p in sorted(Path(folder, "cells").glob("*.json")):
        c = json.loads(p.read_text()).get("commit")
        out[c] = out.get(c, 0) + 1
    return out


def continued_by(head: dict[str, Any]) -> str:
    """``"; continued by `cmd` (commit abc, date), ..."``: the parts of a run after its first.

    From ``run.json``'s ``parts``; "" for a run of one part or one written before parts existed.
    """
    later = (head.get("parts") or [])[1:]
    if not later:
        return ""
    return "; continued by " + ", ".join(
        f"`{p.get('command')}` (commit {str(p.get('commit'))[:10]}"
        f"{', with local changes' if p.get('local_changes') else ''}, {p.get('date')})"
        for p in later
    )


def left_to_do(head: dict[str, Any], done: set[str]) -> str:
    """What a run has not finished, in a line: ``""`` when all is done.

    The unfinished cells of ``run.json``'s ``cells`` / ``keys`` grouped by their parameters
    other than the task and the seed, each group as its tasks with their seeds, e.g.
    ``method=rl, plant=velocity: bookshelf-1 (seeds 1, 2), bookshelf-2 (seed 4)``.
    """
    groups: dict[str, dict[str, list[str]]] = {}
    for cell, key in zip(head.get("cells", []), head.get("keys", []), strict=False):
        if cell in done:
            continue
        params = parse_key(str(key))
        task, seed = params.pop("task", ""), params.pop("seed", "")
        rest = ", ".join(f"{k}={v}" for k, v in params.items()) or "cells"
        groups.setdefault(rest, {}).setdefault(task, []).append(seed)
    if not groups:
        return ""

    def seeds(xs: list[str]) -> str:
        xs = sorted(xs, key=lambda x: (len(x), x))
        return f"seed{'s' if len(xs) > 1 else ''} {', '.join(xs)}" if any(xs) else ""

    parts = []
    for rest, tasks in groups.items():
        items = [f"{t} ({seeds(sd)})" if t else seeds(sd) for t, sd in tasks.items()]
        parts.append(f"{rest}: {', '.join(items)}")
    n = len(head.get("cells", [])) - len(done & set(head.get("cells", [])))
    return f"not finished yet ({n} cell{'s' if n != 1 else ''}): " + "; ".join(parts)


def write_report(folder: str | Path) -> Path:
    """Write ``summary.md`` and the plots of a run folder; returns the summary's path."""
    folder = Path(folder)
    head = json.loads((folder / "run.json").read_text())
    cfg = head["config"]
    rows = read_rows(folder)
    done_ids = _done_ids(folder)
    done = len(done_ids)
    failed = sorted((folder / "failed").glob("*.json")) if (folder / "failed").is_dir() else []
    lines = [f"# Suite {head['suite']}: {head.get('description', '')}\n"]
    if cfg.get("quick"):
        lines.append(
            "**Quick run** (`--quick`: tiny budgets, few seeds): it checks the machinery, its "
            "numbers are not results.\n"
        )
    m = head.get("machine", {})
    lines += [
        f"- command: `{head.get('command')}`{continued_by(head)}",
        f"- commit: {head.get('commit')}"
        + (" (with local changes)" if head.get("local_changes") else ""),
        f"- machine: {m.get('node')}, {m.get('processor')}, {m.get('cores')} cores, "
        f"{m.get('platform')}, Python {m.get('python')}",
        f"- started: {head.get('date')}",
        f"- grid: {json.dumps(cfg.get('grid'))} x {cfg.get('seeds')} seeds; settings "
        f"{json.dumps(cfg.get('settings'))}",
        f"- cells finished: {done} of {len(head.get('cells', []))}"
        + (f"; {len(failed)} failed (see failed/)" if failed else ""),
    ]
    left = left_to_do(head, done_ids)
    if left:
        lines.append(f"- {left}")
    commits = cell_commits(folder)
    if set(commits) - {head.get("commit")}:
        lines.append(
            "- the finished cells were run by commits "
            + ", ".join(f"{str(c)[:10]} ({n} cells)" for c, n in commits.items())
            + " (the run was resumed on newer code)"
        )
    lines.append("")
    if rows:
        lines.append(_KIND[cfg["kind"]](rows, folder))
    for p in failed:
        f = json.loads(p.read_text())
        lines.append(f"\n- failed cell `{f['key']}`: {f['error']}")
    path = folder / "summary.md"
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path
