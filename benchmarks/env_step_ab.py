"""``ReachEnv.step`` of two source trees, timed alternately in subprocesses (an A/B comparison).

Run: ``python benchmarks/env_step_ab.py OLD_TREE NEW_TREE [--rounds 10] [--steps 4000]
[--task bookshelf-1] [--repeat 1]``.

Each round starts one subprocess per tree (``PYTHONPATH`` = the tree, so each imports its own
``reftraj``), alternating which goes first; the subprocess builds the env of ``--task`` (reference
planned with seed 0, default EnvConfig with ``--repeat``), warms up, then times ``--steps``
steps of fixed random actions (resetting at episode ends) three times and reports the best
[us/step], wall and CPU (``time.process_time``). Per tree: best and median over the rounds. The
subprocesses also hash their observations, rewards and infos: equal hashes mean the two trees
computed the same numbers.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time


def child(task_name: str, steps: int, repeat: int) -> dict[str, float | str]:
    import numpy as np

    from reftraj.env import EnvConfig, ReachEnv
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    task = make_task(task_name)
    ref = plan_reference(task, np.random.default_rng(0))
    cfg = EnvConfig() if repeat == 1 else EnvConfig(action_repeat=repeat)  # trees before k
    env = ReachEnv(task, ref.path, cfg)
    acts = np.random.default_rng(4).uniform(-0.3, 0.3, (steps, task.robot.nq)).astype(np.float32)
    h = hashlib.sha256()
    env.reset(seed=0)
    for a in acts:  # warm-up and the hash of the results
        obs, r, te, tr, info = env.step(a)
        h.update(obs.tobytes())
        h.update(
            repr(
                (r, te, tr, sorted((k, v) for k, v in info.items() if k != "episode_path"))
            ).encode()
        )
        if te or tr:
            env.reset()
    best_wall = best_cpu = float("inf")
    for _ in range(3):
        env.reset(seed=0)
        w0, c0 = time.perf_counter(), time.process_time()
        for a in acts:
            _, _, te, tr, _ = env.step(a)
            if te or tr:
                env.reset()
        best_wall = min(best_wall, (time.perf_counter() - w0) / steps * 1e6)
        best_cpu = min(best_cpu, (time.process_time() - c0) / steps * 1e6)
    return {"wall_us": best_wall, "cpu_us": best_cpu, "hash": h.hexdigest()[:16]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("trees", nargs="*")
    parser.add_argument("--rounds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--task", default="bookshelf-1")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(args.task, args.steps, args.repeat)))
        return 0
    runs: dict[str, list[dict[str, float | str]]] = {t: [] for t in args.trees}
    for r in range(args.rounds):
        order = args.trees if r % 2 == 0 else args.trees[::-1]
        for tree in order:
            env = {**os.environ, "PYTHONPATH": os.path.abspath(tree)}
            cmd = [sys.executable, __file__, "--child", "--task", args.task]
            cmd += ["--steps", str(args.steps), "--repeat", str(args.repeat)]
            out = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if out.returncode:
                raise SystemExit(f"{tree}: {out.stderr}")
            runs[tree].append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(
        f"ReachEnv.step on {args.task}, action_repeat {args.repeat}: us/step, best of 3 per round"
    )
    for tree, rows in runs.items():
        wall = [float(x["wall_us"]) for x in rows]
        cpu = [float(x["cpu_us"]) for x in rows]
        hashes = sorted({str(x["hash"]) for x in rows})
        print(
            f"{tree}: wall best {min(wall):.2f} median {statistics.median(wall):.2f}; "
            f"cpu best {min(cpu):.2f} median {statistics.median(cpu):.2f}; hash {','.join(hashes)}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
