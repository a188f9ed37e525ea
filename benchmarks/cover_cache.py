"""The optimizer's collision model with and without the covers' disk cache.

Run: ``python benchmarks/cover_cache.py [--tasks ...] [--tag T]``.

For every task (default: ur5-bookshelf-1 and panda-bookshelf-1), CPU seconds to build its
:class:`reftraj.optimize.MinTimeProblem` (the covers of the robot's convex links, the balls,
the primitives) in a fresh Python process with an empty cache folder (cold: the covers are
computed and written), then in another fresh process with that folder (warm: read back); the
balls of both are compared. Writes ``benchmarks/results/cover_cache<_tag>.jsonl`` (stamped)
and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from typing import Any

from _results import write_results

_CHILD = """
import hashlib, json, sys, time
from reftraj.optimize import MinTimeProblem
from reftraj.tasks import make_task
task = make_task(sys.argv[1])
c0 = time.process_time()
prob = MinTimeProblem(task)
cpu = time.process_time() - c0
balls = prob.spheres
digest = hashlib.sha256(balls.radii.tobytes()).hexdigest()
print(json.dumps({"cpu_time": cpu, "balls": int(balls.radii.size), "digest": digest}))
"""


def _build(task: str, cache: str) -> dict[str, Any]:
    env = {**os.environ, "REFTRAJ_CACHE_DIR": cache}
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, task], env=env, capture_output=True, text=True, check=True
    )
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main(argv: list[str] | None = None) -> int:
    from reftraj.run import provenance

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=["ur5-bookshelf-1", "panda-bookshelf-1"])
    parser.add_argument("--tag", default="")
    args = parser.parse_args(argv)
    stamp = provenance()
    rows = []
    for name in args.tasks:
        with tempfile.TemporaryDirectory() as cache:
            cold, warm = _build(name, cache), _build(name, cache)
        rows.append({"task": name, "cold": cold, "warm": warm})
        print(json.dumps(rows[-1]), flush=True)
    md = [
        "# The optimizer's collision model: covers computed (cold) or read from the disk cache",
        "",
        f"Made by `{stamp['command']}` at commit {stamp['commit']} on {stamp['date']}, on the "
        "shared 2-core machine. CPU seconds to build `MinTimeProblem(task)` in a fresh process "
        "with an empty cache folder (cold), then in another with that folder (warm); 'same': "
        "the balls' radii are identical.",
        "",
        "| task | balls | cold [CPU s] | warm [CPU s] | same |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        c, w = r["cold"], r["warm"]
        md.append(
            f"| {r['task']} | {c['balls']} | {c['cpu_time']:.2f} | {w['cpu_time']:.2f} | "
            f"{'yes' if c['digest'] == w['digest'] else 'NO'} |"
        )
    write_results("cover_cache", args.tag, rows, stamp, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
