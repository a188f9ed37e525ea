"""The ``reftraj`` command.

Subcommands:
    run     plan, train the paper's TD3 variant, evaluate it against the baselines and write a
            report folder (``reftraj run bookshelf-1``).
    tasks   list every registered task: robot, validity of start and goal, their clearance
            and the velocity-only time bound.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _cmd_tasks(args: argparse.Namespace) -> int:
    from reftraj.errors import ReftrajError
    from reftraj.tasks import available_tasks, make_task

    names = args.names or list(available_tasks())
    rows = []
    status = 0
    for name in names:
        try:
            s = make_task(name).summary()
        except ReftrajError as exc:
            print(f"error: {exc}", file=sys.stderr)
            status = 2
            continue
        rows.append(s)
    if args.json:
        print(json.dumps(rows, indent=2, default=list))
        return status
    header = (
        f"{'task':<15} {'robot':<13} {'obst':>4} {'start':>6} {'clear[mm]':>9} {'goal':>6} "
        f"{'clear[mm]':>9} {'line':>8} {'T_vel[s]':>8}"
    )
    print(header)
    print("-" * len(header))
    for s in rows:

        def mm(x: float) -> str:
            return f"{x * 1000:9.1f}" if math.isfinite(x) else f"{'inf':>9}"

        print(
            f"{s['name']:<15} {s['robot']:<13} {s['obstacles']:>4} "
            f"{'valid' if s['start_valid'] else 'BAD':>6} {mm(s['start_clearance'])} "
            f"{'valid' if s['goal_valid'] else 'BAD':>6} {mm(s['goal_clearance'])} "
            f"{'free' if s['line_free'] else 'collides':>8} {s['time_bound']:8.3f}"
        )
    print(
        "\nclear: minimum distance robot-obstacle; line: the straight joint-space line "
        "start->goal; T_vel: shortest time with the joint speed limits alone."
    )
    return status


def _cmd_run(args: argparse.Namespace) -> int:
    from reftraj.errors import ReftrajError
    from reftraj.run import DEFAULT_BUDGET, run_task

    out = args.out or f"runs/{args.task}-seed{args.seed}"
    if args.budget is None:
        args.budget = DEFAULT_BUDGET
    try:
        rep = run_task(
            args.task,
            out,
            budget=args.budget,
            seed=args.seed,
            resume=args.resume,
            variant_name=args.variant,
            progress=not args.no_progress,
            max_wall_time=args.max_time,
            plant=args.plant,
        )
    except ReftrajError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if rep.interrupted:
        print(
            f"interrupted at step {rep.train.steps}; a checkpoint is in {out}/train. Resume with: "
            f"reftraj run {args.task} --out {out} --seed {args.seed} --budget {args.budget} "
            f"--plant {args.plant} --resume",
            file=sys.stderr,
        )
        return 130
    print(rep.markdown)
    print(f"report written to {out}/report.md")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``reftraj`` command."""
    parser = argparse.ArgumentParser(prog="reftraj", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="plan, train, evaluate against the baselines, write a report")
    r.add_argument("task", help="registered task name, e.g. bookshelf-1 (see `reftraj tasks`)")
    r.add_argument(
        "--budget",
        type=_positive_int,
        default=None,
        help="training env steps (default: reftraj.run.DEFAULT_BUDGET = 300k, about 5-7 minutes "
        "of training on 2 cores)",
    )
    r.add_argument("--seed", type=int, default=0, help="the one seed of the run (default 0)")
    r.add_argument("--out", help="report folder (default runs/<task>-seed<seed>)")
    r.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    r.add_argument(
        "--variant",
        default="full",
        help="which of the paper's configurations to train: full (default), no-reference, "
        "reference, no-curriculum, no-self-imitation, plain-td3",
    )
    r.add_argument(
        "--max-time",
        type=float,
        default=None,
        help="stop training after this many seconds, then evaluate",
    )
    r.add_argument(
        "--plant",
        default="acceleration",
        choices=["acceleration", "velocity", "jerk"],
        help="simulator plant: acceleration (default: the velocity follows the command within "
        "the arm's acceleration limits), velocity (the paper's: commands applied exactly, not "
        "executable on the arm), jerk (also jerk-limited)",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.set_defaults(func=_cmd_run)
    p = sub.add_parser("tasks", help="list the registered tasks and check them")
    p.add_argument("names", nargs="*", help="task names (default: all)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_tasks)
    return parser


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``reftraj`` command; returns the exit status."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
