"""One table from the learning benchmark's result files: RL vs the baselines, time to rest.

Run: ``python benchmarks/summarize.py [--results benchmarks/results] [--plant acceleration]``.

Reads every ``learning_<task>_full_<plant>*.jsonl`` (the rows ``benchmarks/learning.py`` wrote,
each stamped with its command, commit and date) and writes ``summary_<plant>.md``: per task and
seed the time to rest at the goal of each verified motion, as seconds and as a ratio to the
obstacle-free rest-to-rest bound, and whether RL <= Ruckig (blend). Rows of tagged runs (another
budget, another reward) are listed under their tag.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

TASKS = [f"bookshelf-{k}" for k in range(1, 7)] + ["open-computer"]
METHODS = ("rl", "rrt-pid", "rrt-ruckig-stop", "rrt-ruckig-blend")


def _cell(t: float | None, bound: float) -> str:
    return "-" if t is None else f"{t:.4f} ({t / bound:.2f})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default=str(Path(__file__).resolve().parent / "results"))
    ap.add_argument("--plant", default="acceleration")
    args = ap.parse_args(argv)
    folder = Path(args.results)
    rows: list[tuple[str, dict[str, Any]]] = []
    for task in TASKS:
        for path in sorted(folder.glob(f"learning_{task}_full_{args.plant}*.jsonl")):
            tag = path.stem.removeprefix(f"learning_{task}_full_{args.plant}").lstrip("_")
            for line in path.read_text().splitlines():
                if line.strip():
                    rows.append((tag, json.loads(line)))
    if not rows:
        print(f"no learning results for plant {args.plant!r} in {folder}", file=sys.stderr)
        return 1
    lines = [
        f"# Learning results, {args.plant} plant: time to rest at the goal [s] (ratio to the "
        "obstacle-free rest-to-rest bound)",
        "",
        "Verified motions only ('-': the method's motion was not verified). Made from the rows "
        "of `benchmarks/learning.py`; each row's command, commit and date are listed below.",
        "",
        "| task | run | seed | bound [s] | RL | PID | Ruckig stop | Ruckig blend | RL <= blend "
        "| RL switch step | steps | wall [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    stamps: set[tuple[str, str, str]] = set()
    for tag, r in rows:
        bound = r["rest_bound"]
        cells = [_cell(r.get(f"{m}_time_to_rest"), bound) for m in METHODS]
        lines.append(
            f"| {r['task']} | {tag or 'default'} | {r['seed']} | {bound:.4f} | "
            + " | ".join(cells)
            + f" | {r.get('rl_le_rrt-ruckig-blend')} | {r.get('rl_switch_step')} | {r['steps']} | "
            f"{r['wall_time']:.0f} |"
        )
        stamps.add((r.get("command", "?"), r.get("commit", "?"), r.get("date", "?")))
    default = [r for tag, r in rows if not tag or tag == "1M"]
    tasks_won = {r["task"] for r in default if r.get("rl_le_rrt-ruckig-blend") and r["seed"] == 0}
    lines += [
        "",
        f"Seed 0, default runs (BookShelf 5-6 with 1M steps): RL <= Ruckig (blend) on "
        f"{len(tasks_won)} of {len({r['task'] for r in default})} tasks "
        f"({', '.join(sorted(tasks_won)) or 'none'}).",
        "",
        "Runs:",
        "",
    ]
    lines += [f"- `{c}` at {commit[:10]} on {d}" for c, commit, d in sorted(stamps)]
    out = folder / f"summary_{args.plant}.md"
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
