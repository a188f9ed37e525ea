"""Crash safety: training killed with SIGKILL at random times and resumed ends bit-identical to
an uninterrupted run, and corrupted checkpoints are refused with nothing changed.

Run: ``python benchmarks/crash_safety.py [--runs 10] [--steps 20000] [--checkpoint-every 2000]
[--max-kills 3] [--flips 10] [--jobs 2] [--seed 0] [--out benchmarks/results]``.

1. One uninterrupted run of BookShelf 1 (``reftraj.learners.train.train`` on
   ``make_env_for_task``, ``--steps`` env steps, a checkpoint every ``--checkpoint-every`` steps
   and the default ``checkpoint_seconds``) in a subprocess: the yardstick.
2. ``--runs`` runs of the same configuration, each in a subprocess killed with SIGKILL 1 to
   ``--max-kills`` times, each kill once the child has reported a random env step (uniform over
   5 % of the steps to 400 before the end) and a random delay of 0-1 s later, and resumed
   (``resume=True`` when a checkpoint exists) until done. Every final policy
   state (``policy.pt``: the learner's ``policy_state()``, tensors compared exactly) and every
   log (``log.jsonl``, ``log.csv``, ``eval.jsonl``, bytes) must equal the yardstick's. The
   child reports the env steps it has done; the steps lost by a kill are the steps reached when
   it was killed minus the steps of the checkpoint the next start resumes from, and must stay
   within the cadence (``checkpoint_every`` + one episode, 300 steps).
3. ``--flips`` copies of the yardstick's folder whose ``checkpoint.pt`` has 2 bytes changed at
   random positions (plus 2 copies with the flips in the header line and 2 in the zip
   directory): every resume must be refused with a ``CheckpointError`` naming the file, and
   every file of the folder must be unchanged.

Writes ``crash_safety.json`` and ``crash_safety.md`` in ``--out``, stamped with the command,
the commit and the date. At most ``--jobs`` training processes run at a time.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path as FsPath
from typing import Any

TASK = "bookshelf-1"
EPISODE_MAX = 300  # env steps of the longest episode (EnvConfig.max_steps)


# ----------------------------------------------------------------------------- the child
def _setup(steps: int, checkpoint_every: int, seed: int) -> tuple[Any, Any, Any]:
    import numpy as np
    import torch

    torch.set_num_threads(1)
    from reftraj.learners.train import TrainConfig
    from reftraj.planning.reference import plan_reference
    from reftraj.tasks import make_task

    task = make_task(TASK)
    ref = plan_reference(task, np.random.default_rng(seed)).path
    cfg = TrainConfig(total_steps=steps, checkpoint_every=checkpoint_every, seed=seed)
    return task, ref, cfg


def child(out: FsPath, steps: int, checkpoint_every: int, seed: int) -> None:
    """One (re)start of a run in ``out``: resume when a checkpoint exists; print the env steps
    done (relative to this start) every 25 steps and at every episode end."""
    from reftraj.learners import save_policy
    from reftraj.learners.train import make_env_for_task, train

    task, ref, cfg = _setup(steps, checkpoint_every, seed)
    env = make_env_for_task(task, ref, cfg)
    step = env.step
    count = [0]

    def counting_step(action: Any) -> Any:  # observes only: the numbers are not changed
        r = step(action)
        count[0] += 1
        if count[0] % 25 == 0 or r[2] or r[3]:
            print(f"steps {count[0]}", flush=True)
        return r

    env.step = counting_step  # type: ignore[method-assign]
    resume = (out / "checkpoint.pt").exists()
    print(f"start resume={int(resume)}", flush=True)
    res = train(env, cfg, out_dir=out, resume=resume)
    print(f"removed {len(res.removed_temporaries)}", flush=True)
    save_policy(out / "policy.pt", "td3", res.learner.policy_state())
    print(f"done {res.steps}", flush=True)


# ----------------------------------------------------------------------------- the parent
def _checkpoint_steps(out: FsPath) -> int:
    from reftraj.learners.checkpoint import load_checkpoint

    p = out / "checkpoint.pt"
    return int(load_checkpoint(p, "train")["steps"]) if p.exists() else 0


def _start(out: FsPath, args: argparse.Namespace) -> subprocess.Popen[str]:
    cmd = [
        sys.executable,
        __file__,
        "--child",
        str(out),
        "--steps",
        str(args.steps),
        "--checkpoint-every",
        str(args.checkpoint_every),
        "--seed",
        str(args.seed),
    ]
    return subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True
    )


def _attempt(
    out: FsPath, args: argparse.Namespace, kill_at: int | None, delay: float = 0.0
) -> dict[str, Any]:
    """Start the child in ``out``; SIGKILL it ``delay`` s after it reports env step ``kill_at``
    (absolute; None: let it finish)."""
    start_steps = _checkpoint_steps(out)
    proc = _start(out, args)
    last = [0]
    lines: list[str] = []
    sent = [False]

    def kill() -> None:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            sent[0] = True

    def reader() -> None:
        assert proc.stdout is not None
        armed = kill_at is not None
        for line in proc.stdout:
            lines.append(line.strip())
            if line.startswith("steps "):
                last[0] = int(line.split()[1])
                if armed and kill_at is not None and start_steps + last[0] >= kill_at:
                    armed = False
                    threading.Timer(delay, kill).start()

    th = threading.Thread(target=reader, daemon=True)
    th.start()
    t0 = time.perf_counter()
    try:
        proc.wait(timeout=args.child_timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise RuntimeError(f"child in {out} did not finish in {args.child_timeout} s") from None
    th.join(timeout=10)
    killed = sent[0] and proc.returncode == -signal.SIGKILL
    err = proc.stderr.read() if proc.stderr is not None else ""
    wall = time.perf_counter() - t0
    done = [ln for ln in lines if ln.startswith("done ")]
    removed = [int(ln.split()[1]) for ln in lines if ln.startswith("removed ")]
    if not killed and (proc.returncode != 0 or not done):  # (a kill after the end: no kill)
        raise RuntimeError(f"child in {out} failed (rc {proc.returncode}):\n{err[-3000:]}")
    return {
        "killed": killed,
        "after_s": round(wall, 2),
        "start_step": start_steps,
        "reached_step": start_steps + last[0],
        "finished": bool(done),
        "removed_temporaries": removed[0] if removed else None,
    }


def _files(out: FsPath) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(out.iterdir())}


def _same_policy(a: FsPath, b: FsPath) -> bool:
    import torch

    from reftraj.learners.checkpoint import load_checkpoint

    def flat(x: Any, pre: str = "") -> dict[str, Any]:
        if isinstance(x, dict):
            return {k2: v2 for k, v in x.items() for k2, v2 in flat(v, f"{pre}/{k}").items()}
        if isinstance(x, list):
            return {k2: v2 for i, v in enumerate(x) for k2, v2 in flat(v, f"{pre}/{i}").items()}
        return {pre: x}

    fa, fb = flat(load_checkpoint(a, "policy")), flat(load_checkpoint(b, "policy"))
    if fa.keys() != fb.keys():
        return False
    for k, x in fa.items():
        y = fb[k]
        if isinstance(x, torch.Tensor):
            if not (isinstance(y, torch.Tensor) and torch.equal(x, y)):
                return False
        elif hasattr(x, "shape"):
            if not (getattr(y, "shape", None) == x.shape and (x == y).all()):
                return False
        elif x != y:
            return False
    return True


def crash_run(i: int, work: FsPath, args: argparse.Namespace) -> dict[str, Any]:
    rng = random.Random(args.seed * 1000 + i)
    out = work / f"run{i}"
    n_kills = rng.randint(1, args.max_kills)
    # the kills: once the child has reached a random step, after a random delay (0-1 s)
    targets = sorted(rng.randint(args.steps // 20, args.steps - 400) for _ in range(n_kills))
    attempts = []
    for target in targets:
        a = _attempt(out, args, target, rng.uniform(0.0, 1.0))
        attempts.append(a)
        if a["finished"]:
            break
    if not attempts[-1]["finished"]:
        attempts.append(_attempt(out, args, None))
    kills = []
    for a, nxt in itertools.pairwise(attempts):
        if a["killed"]:
            kills.append(
                {
                    "after_s": a["after_s"],
                    "reached_step": a["reached_step"],
                    "resumed_from": nxt["start_step"],
                    "steps_lost": a["reached_step"] - nxt["start_step"],
                    "removed_temporaries_on_restart": nxt["removed_temporaries"],
                }
            )
    return {"run": i, "starts": len(attempts), "kills": kills, "out": out}


def flip_tests(yard: FsPath, work: FsPath, args: argparse.Namespace) -> list[dict[str, Any]]:
    from reftraj.errors import CheckpointError
    from reftraj.learners.train import make_env_for_task, train

    task, ref, cfg = _setup(args.steps, args.checkpoint_every, args.seed)
    data = (yard / "checkpoint.pt").read_bytes()
    header_end = data.index(b"\n") + 1
    central = data.find(b"PK\x01\x02", header_end)  # the zip directory runs to the end
    rng = random.Random(args.seed + 77)
    plan: list[tuple[str, list[int]]] = []
    for _ in range(args.flips):
        plan.append(("random", rng.sample(range(len(data)), 2)))
    for _ in range(2):
        plan.append(("header", rng.sample(range(header_end), 2)))
    for _ in range(2):
        plan.append(("zip directory", rng.sample(range(central, len(data)), 2)))

    def region(pos: int) -> str:
        return "header" if pos < header_end else "zip directory" if pos >= central else "payload"

    rows = []
    for k, (kind, positions) in enumerate(plan):
        folder = work / f"flip{k}"
        shutil.copytree(yard, folder)
        b = bytearray(data)
        for pos in positions:
            b[pos] = (b[pos] + rng.randint(1, 255)) % 256  # always another value
        (folder / "checkpoint.pt").write_bytes(bytes(b))
        before = _files(folder)
        env = make_env_for_task(task, ref, cfg)
        try:
            train(env, cfg, out_dir=folder, resume=True)
            refused, message = False, ""
        except CheckpointError as exc:
            refused, message = True, str(exc)
        rows.append(
            {
                "kind": kind,
                "positions": positions,
                "regions": [region(p) for p in positions],
                "refused": refused,
                "names_file": str(folder / "checkpoint.pt") in message,
                "folder_unchanged": _files(folder) == before,
                "message": message[:160],
            }
        )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--steps", type=int, default=20_000)
    ap.add_argument("--checkpoint-every", type=int, default=2_000)
    ap.add_argument("--max-kills", type=int, default=3)
    ap.add_argument("--flips", type=int, default=10)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--child-timeout", type=float, default=3600.0)
    ap.add_argument("--out", default="benchmarks/results")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child is not None:
        child(FsPath(args.child), args.steps, args.checkpoint_every, args.seed)
        return

    from reftraj.run import provenance

    stamp = provenance()
    t_all = time.perf_counter()
    work = FsPath(tempfile.mkdtemp(prefix="crash_safety_"))
    yard = work / "uninterrupted"
    t0 = time.perf_counter()
    _attempt(yard, args, None)
    horizon = time.perf_counter() - t0
    print(f"uninterrupted run: {horizon:.1f} s", flush=True)
    with ThreadPoolExecutor(max_workers=args.jobs) as ex:
        runs = list(ex.map(lambda i: crash_run(i, work, args), range(args.runs)))
    logs = ("log.jsonl", "log.csv", "eval.jsonl")
    ref_logs = {n: (yard / n).read_bytes() for n in logs}
    for r in runs:
        out = r.pop("out")
        r["policy_identical"] = _same_policy(yard / "policy.pt", out / "policy.pt")
        r["logs_identical"] = all((out / n).read_bytes() == ref_logs[n] for n in logs)
        print(
            f"run {r['run']}: {r['starts']} starts, lost {[k['steps_lost'] for k in r['kills']]}"
            f", policy identical {r['policy_identical']}, logs identical {r['logs_identical']}",
            flush=True,
        )
    flips = flip_tests(yard, work, args)
    lost = [k["steps_lost"] for r in runs for k in r["kills"]]
    bound = args.checkpoint_every + EPISODE_MAX
    summary = {
        "runs": len(runs),
        "kills": len(lost),
        "all_policies_identical": all(r["policy_identical"] for r in runs),
        "all_logs_identical": all(r["logs_identical"] for r in runs),
        "steps_lost_max": max(lost, default=0),
        "steps_lost_mean": round(sum(lost) / len(lost), 1) if lost else 0.0,
        "steps_lost_bound": bound,
        "within_bound": all(x <= bound for x in lost),
        "orphan_temporaries_removed": sum(
            k["removed_temporaries_on_restart"] or 0 for r in runs for k in r["kills"]
        ),
        "flips": len(flips),
        "flips_refused": sum(f["refused"] for f in flips),
        "flips_naming_the_file": sum(f["names_file"] for f in flips),
        "flips_folder_unchanged": sum(f["folder_unchanged"] for f in flips),
        "uninterrupted_wall_s": round(horizon, 1),
        "total_wall_s": round(time.perf_counter() - t_all, 1),
    }
    settings = {
        "task": TASK,
        "steps": args.steps,
        "checkpoint_every": args.checkpoint_every,
        "checkpoint_seconds": "default (60)",
        "max_kills": args.max_kills,
        "seed": args.seed,
        "jobs": args.jobs,
    }
    result = {**stamp, "settings": settings, "summary": summary, "runs": runs, "flips": flips}
    out = FsPath(args.out)
    out.mkdir(parents=True, exist_ok=True)
    from reftraj._io import json_dumps

    (out / "crash_safety.json").write_text(json_dumps(result, indent=1) + "\n")
    md = [
        "# Crash safety",
        "",
        f"Command: `{stamp['command']}`; commit {stamp['commit']}; {stamp['date']}.",
        "",
        f"{TASK}, {args.steps} env steps, a checkpoint every {args.checkpoint_every} steps "
        f"(and every 60 s), seed {args.seed}; {len(runs)} runs killed with SIGKILL at random "
        f"times (1 to {args.max_kills} kills each) and resumed until done, compared with one "
        "uninterrupted run.",
        "",
        "| figure | value |",
        "| --- | --- |",
        *[f"| {k} | {v} |" for k, v in summary.items()],
        "",
        "| run | starts | steps lost per kill | policy identical | logs identical |",
        "| --- | --- | --- | --- | --- |",
        *[
            f"| {r['run']} | {r['starts']} | {[k['steps_lost'] for k in r['kills']]} | "
            f"{r['policy_identical']} | {r['logs_identical']} |"
            for r in runs
        ],
        "",
        "| flip | positions | regions | refused | names the file | folder unchanged |",
        "| --- | --- | --- | --- | --- | --- |",
        *[
            f"| {f['kind']} | {f['positions']} | {', '.join(f['regions'])} | {f['refused']} | "
            f"{f['names_file']} | {f['folder_unchanged']} |"
            for f in flips
        ],
        "",
    ]
    (out / "crash_safety.md").write_text("\n".join(md))
    print(json.dumps(summary, indent=1))
    shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
