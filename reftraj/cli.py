"""The ``reftraj`` command.

Subcommands:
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``reftraj`` command."""
    parser = argparse.ArgumentParser(prog="reftraj", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("tasks", help="list the registered tasks and check them")
    p.add_argument("names", nargs="*", help="task names (default: all)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_tasks)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``reftraj`` command; returns the exit status."""
    args = build_parser().parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
