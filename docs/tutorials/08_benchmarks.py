"""Tutorial 8: the benchmark suite - run it small, then read its result files.

The scripts under ``benchmarks/`` make every number of the README and of
``benchmarks/results/``. Each takes its budget on the command line, prints a markdown table and
writes ``<name>.md`` and ``<name>.jsonl`` (one JSON row per run, stamped with the command, the
commit and the date) into ``--out``. Here two of them run with tiny budgets into a scratch
folder, then the committed full-size results are read back.

Run: ``python docs/tutorials/08_benchmarks.py`` (under a minute; the full benchmarks take
minutes to hours: ``benchmarks/learning.py`` trains 300k steps per seed).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

quick = bool(os.environ.get("REFTRAJ_TUTORIAL_QUICK"))
BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
out = Path("bench_out")


def run(script: str, *args: str) -> None:
    cmd = [sys.executable, str(BENCH / script), *args, "--out", str(out)]
    print("$ python benchmarks/" + " ".join([script, *args, "--out", str(out)]))
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)


def rows(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


# 1. The learning benchmark: train the full TD3 variant per seed, evaluate the kept policy and
#    the baselines on the same reference path, every motion judged by the verifier.
run("learning.py", "--seeds", "0", "--budget", "2000" if quick else "20000", "--jobs", "1")
(row,) = rows(out / "learning_bookshelf-1_full_acceleration.jsonl")
print(f"seed {row['seed']}: {row['steps']} steps in {row['wall_time']:.1f} s")
for method in ("rl", "rrt-pid", "rrt-ruckig-blend"):
    t = row[f"{method}_time_to_rest"]
    verdict = f"verified, {t:.4f} s to rest" if row[f"{method}_verified"] else "not verified"
    print(f"  {method}: {verdict}")
if not row["rl_verified"]:
    print("  why RL is not:", row["rl_error"] or f"{row['rl_violations']} violations")

# 2. The frontier: time to rest against an acceleration cap (x the published limits).
run("frontier.py", "--caps", *(["1"] if quick else ["0.5", "1", "2"]), "--jobs", "1")
for r in rows(out / "frontier_bookshelf-1.jsonl"):
    if r["time_to_rest"] is not None:
        print(f"  cap {r['cap']}: {r['method']:<20} {r['time_to_rest']:.4f} s")

# 3. The committed results: five seeds of 300k steps on BookShelf 1. Every row says which
#    command, commit and date made it.
full = rows(BENCH / "results" / "learning_bookshelf-1_full_acceleration.jsonl")
print(f"committed: {len(full)} runs, made by `{full[0]['command']}`")
for r in full:
    rl = f"{r['rl_time_to_rest']:.4f} s" if r["rl_verified"] else "not verified"
    print(f"  seed {r['seed']}: RL {rl}, Ruckig blend {r['rrt-ruckig-blend_time_to_rest']:.4f} s")

# The markdown beside each .jsonl is the table the script printed; benchmarks/summarize.py
# turns every learning_*.jsonl of a folder into one summary table.
print(sorted(p.name for p in out.iterdir()))
