"""The ``reftraj`` command.

Subcommands:
    run     plan, train the paper's TD3 variant, evaluate it against the baselines and write a
            report folder, for a registered task or a task file (``reftraj run bookshelf-1``,
            ``reftraj run task.toml``); ``--resume`` continues an interrupted run, ``--json``
            prints the results as JSON.
    replay  write (``--open``: and open in the browser) the 3-D replay of a finished run
            folder: ``replay.html``, every method's motion in the scene (the ``viz`` extra).
    bench   run a benchmark suite (``reftraj bench table1 --quick``): the grid of cells of
            ``benchmarks/suites/SUITE.toml`` on a process pool or Ray, resumable, with a
            summary and plots in ``OUT/SUITE/<timestamp>/``.
    tasks   list every registered task (or the names and task files given): robot, validity
            of start and goal, their clearance to the obstacles and between the robot's own
            links (each with its closest pair) and the velocity-only time bound.
    template  write a commented task file with every key (``reftraj template task.toml``).

``reftraj --version`` prints the version. Exit status: 0 done, 2 bad input (a one-line
``error:`` message on stderr, never a traceback), 130 interrupted (the message says how to
resume).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence

__all__ = ["main"]


def _cmd_tasks(args: argparse.Namespace) -> int:
    from reftraj._io import json_dumps
    from reftraj.errors import ReftrajError
    from reftraj.tasks import available_tasks, resolve_task

    names = args.names or list(available_tasks())
    rows = []
    status = 0
    for name in names:
        try:
            s = resolve_task(name).task.summary()
        except ReftrajError as exc:
            print(f"error: {exc}", file=sys.stderr)
            status = 2
            continue
        rows.append(s)
    if args.json:
        print(json_dumps(rows, indent=2, default=list))
        return status
    header = (
        f"{'task':<15} {'robot':<13} {'obst':>4} {'start':>6} {'obst[mm]':>8} {'self[mm]':>8} "
        f"{'goal':>6} {'obst[mm]':>8} {'self[mm]':>8} {'line':>8} {'T_vel[s]':>8}"
    )
    print(header)
    print("-" * len(header))

    def mm(x: float) -> str:
        return f"{x * 1000:8.1f}" if math.isfinite(x) else f"{'inf':>8}"

    def pair(p: Sequence[str]) -> str:
        return f"{p[0]} <-> {p[1]}" if p[0] else "-"

    for s in rows:
        ends = " ".join(
            f"{'valid' if s[f'{e}_valid'] else 'BAD':>6} {mm(s[f'{e}_clearance'])} "
            f"{mm(s[f'{e}_self_clearance'])}"
            for e in ("start", "goal")
        )
        print(
            f"{s['name']:<15} {s['robot']:<13} {s['obstacles']:>4} {ends} "
            f"{'free' if s['line_free'] else 'collides':>8} {s['time_bound']:8.3f}"
        )
        print(
            "    closest: "
            + "; ".join(
                f"{e} {pair(s[f'{e}_closest'])}, self {pair(s[f'{e}_self_closest'])}"
                for e in ("start", "goal")
            )
        )
        if s["allowed_collisions"]:
            print("    allowed: " + ", ".join(pair(p) for p in s["allowed_collisions"]))
    print(
        "\nobst: minimum distance robot-obstacle; self: minimum distance between the robot's own"
        "\nlinks (the self-collision pairs its SRDF keeps); allowed pairs count in neither."
        "\nline: the straight joint-space line start->goal; T_vel: shortest time with the joint"
        "\nspeed limits alone."
    )
    return status


def _cmd_run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from reftraj._io import json_dumps
    from reftraj.errors import ReftrajError
    from reftraj.run import run_task

    label = Path(args.task).stem if args.task.endswith(".toml") else args.task
    out = args.out or f"runs/{label}-seed{0 if args.seed is None else args.seed}"
    try:
        from reftraj.tasks.taskfile_overrides import parse_override_items

        rep = run_task(
            args.task,
            out,
            overrides=parse_override_items(args.set) if args.set else None,
            budget=args.budget,
            seed=args.seed,
            resume=args.resume,
            variant_name=args.variant,
            progress=not args.no_progress,
            max_wall_time=args.max_time,
            plant=args.plant,
            checkpoint_every=args.checkpoint_every,
            checkpoint_seconds=args.checkpoint_seconds,
            force=args.force,
            optimum=not args.no_optimum,
            episode_steps=args.episode_steps,
        )
    except ReftrajError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. the folder changed under the run, or the disk is full
        where = f" {exc.filename}" if exc.filename else f" in {out}"
        print(f"error: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    if rep.interrupted:
        print(
            f"interrupted at step {rep.train.steps}; a checkpoint is in {out}/train. Resume with: "
            f"{rep.resume_command}",
            file=sys.stderr,
        )
        return 130
    if args.json:
        print(json_dumps(rep.payload(), indent=2))
        print(f"report written to {out}/report.md and {out}/report.html", file=sys.stderr)
        return 0
    print(rep.markdown)
    print(f"report written to {out}/report.md and {out}/report.html")
    return 0


def _cmd_template(args: argparse.Namespace) -> int:
    from reftraj.errors import ReftrajError
    from reftraj.tasks.taskfile import TEMPLATE, write_template

    if args.path == "-":
        print(TEMPLATE, end="")
        return 0
    try:
        path = write_template(args.path, overwrite=args.force)
    except ReftrajError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"task file written to {path}; edit it, check it with `reftraj tasks {path}`, run it "
        f"with `reftraj run {path}`"
    )
    return 0


def _cmd_replay(args: argparse.Namespace) -> int:
    import webbrowser
    from pathlib import Path

    from reftraj.errors import ReftrajError
    from reftraj.run import is_run_folder

    run = Path(args.run_dir)
    if not is_run_folder(run):
        print(
            f"error: {run} is not a reftraj run folder (no config.json written by `reftraj run`)",
            file=sys.stderr,
        )
        return 2
    try:
        from reftraj.viz import replay_run

        path = replay_run(run, args.out)
    except ReftrajError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: cannot write {args.out or run / 'replay.html'}: {exc}", file=sys.stderr)
        return 2
    print(f"replay written to {path}")
    if args.open and not webbrowser.open(path.resolve().as_uri()):
        print(f"no browser could be started here; open {path} in one", file=sys.stderr)
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    import shlex

    from reftraj.errors import ReftrajError

    if args.suite == "results":
        from reftraj.bench.suite.results import write_results

        path = write_results(args.out, args.results_file)
        print(f"{path} written from the newest runs under {args.out}")
        return 0
    command = "reftraj " + " ".join(shlex.quote(a) for a in args.argv)
    try:
        from reftraj.bench.suite import run_suite
        from reftraj.bench.suite.runner import parse_only

        only = parse_only(args.only) if args.only else None

        def report(cell: object, output: object, done: int, total: int) -> None:
            from reftraj.bench.suite.executors import CellFailure

            what = f"failed: {output.error}" if isinstance(output, CellFailure) else "done"
            print(f"[{done}/{total}] {cell.key}: {what}", flush=True)  # type: ignore[attr-defined]

        run = run_suite(
            args.suite,
            quick=args.quick,
            seeds=args.seeds,
            executor=args.executor,
            workers=args.workers,
            address=args.address,
            out=args.out,
            resume=args.resume,
            new=args.new,
            command=command,
            only=only,
            on_cell=None if args.no_progress else report,
        )
    except ReftrajError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"interrupted; the finished cells are kept. Resume with the same command: {command}",
            file=sys.stderr,
        )
        return 130
    print(
        f"{run.folder}: {run.ran} cells run, {run.skipped} already finished"
        f"{f', {len(run.failed)} failed' if run.failed else ''}"
        f"{f', {run.left_out} left to do outside --only' if run.left_out else ''}"
        f", {run.total} in the suite; "
        f"summary in {run.folder / 'summary.md'}"
    )
    return 0 if not run.failed else 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``reftraj`` command."""
    from reftraj.run import DEFAULT_BUDGET, DEFAULT_BUDGET_DURATION, package_version

    parser = argparse.ArgumentParser(prog="reftraj", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"reftraj {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="plan, train, evaluate against the baselines, write a report")
    r.add_argument(
        "task",
        help="registered task name, e.g. bookshelf-1 (see `reftraj tasks`), or a task file "
        "(`reftraj template` writes one)",
    )
    r.add_argument(
        "--budget",
        type=_positive_int,
        default=None,
        help="training env steps (default: the task file's [training.train] total_steps, "
        f"else reftraj.run.DEFAULT_BUDGET = {DEFAULT_BUDGET:_}; {DEFAULT_BUDGET_DURATION})",
    )
    r.add_argument(
        "--seed",
        type=int,
        default=None,
        help="the one seed of the run, 0 <= seed < 2**64 (default: the task file's "
        "[training.train] seed, else 0)",
    )
    r.add_argument(
        "--episode-steps",
        type=_steps,
        default=None,
        metavar="N|auto",
        help="env steps per training episode, or auto (a multiple of the reference's Ruckig "
        "time) (default: the task file's [episode] steps; the paper's tasks: 300)",
    )
    r.add_argument(
        "--out",
        help="run folder (default runs/<task or file name>-seed<seed>): missing, empty, or a run "
        "folder "
        "(one whose config.json reftraj wrote) with --resume",
    )
    r.add_argument(
        "--resume",
        action="store_true",
        help="continue the interrupted run in --out, with its settings (the command printed when "
        "it stopped); progress, --max-time and the checkpoint cadence may differ",
    )
    r.add_argument(
        "--no-optimum",
        action="store_true",
        help="skip the time-optimal motion (reftraj.optimize) that the report on the "
        "acceleration and jerk plants measures every method against (seconds on BookShelf 1-3, "
        "tens of seconds on 4-6)",
    )
    r.add_argument(
        "--force",
        action="store_true",
        help="write into --out even if it holds other files (those named like the run's are "
        "overwritten) or a run (started afresh)",
    )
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
        "--set",
        action="append",
        default=[],
        metavar="SECTION.FIELD=VALUE",
        help="a training setting, as a task file's [training.SECTION] sets it (sections env, "
        "reward, curriculum, td3, train; VALUE a TOML value), applied over the task file's; "
        "repeatable, e.g. --set td3.gamma=0.9 --set env.action_repeat=2",
    )
    r.add_argument(
        "--plant",
        default=None,
        choices=["acceleration", "velocity", "jerk"],
        help="simulator plant (default: the task file's plant, else acceleration): "
        "acceleration (the velocity follows the command within "
        "the arm's acceleration limits), velocity (the paper's: commands applied exactly, not "
        "executable on the arm), jerk (also jerk-limited)",
    )
    r.add_argument(
        "--checkpoint-every",
        type=int,
        default=None,
        metavar="STEPS",
        help="checkpoint every STEPS env steps (default: TrainConfig.checkpoint_every; 0: by "
        "time and at the end only)",
    )
    r.add_argument(
        "--checkpoint-seconds",
        type=float,
        default=None,
        metavar="S",
        help="also checkpoint after S seconds of wall time since the last checkpoint (default: "
        "TrainConfig.checkpoint_seconds, about once a minute; 0: by steps only)",
    )
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument(
        "--json",
        action="store_true",
        help="print the results (the rows of results.json) as strict JSON on stdout instead of "
        "the report",
    )
    r.set_defaults(func=_cmd_run)
    v = sub.add_parser(
        "replay",
        help="write (and with --open open) the 3-D replay of a finished run",
        description="Write the 3-D replay of a folder made by `reftraj run`: one HTML file that "
        "opens offline in a browser (the scene, the goal, the reference path and every method's "
        "motion; needs the viz extra).",
    )
    v.add_argument("run_dir", metavar="RUN_DIR", help="the run folder (reftraj run --out)")
    v.add_argument(
        "--out", metavar="PATH", help="the HTML file to write (default RUN_DIR/replay.html)"
    )
    v.add_argument("--open", action="store_true", help="open it in the web browser")
    v.set_defaults(func=_cmd_replay)
    b = sub.add_parser(
        "bench",
        help="run a benchmark suite (table1, fig3, fig5, fig6, table2, frontier, perf)",
        description="Run a benchmark suite of benchmarks/suites/ (or a suite file): its grid "
        "of cells on a local process pool or a Ray cluster, each finished cell written to "
        "OUT/SUITE/<timestamp>/ (cells.csv, summary.md, plots). Running the same command again "
        "continues the newest unfinished run of the same configuration.",
    )
    b.add_argument(
        "suite",
        help="a suite name (benchmarks/suites/NAME.toml) or a .toml path; 'results': write "
        "benchmarks/RESULTS.md from the newest run of every suite under --out",
    )
    b.add_argument("--quick", action="store_true", help="the suite's [quick] values (minutes)")
    b.add_argument("--seeds", type=_positive_int, default=None, help="number of seeds")
    b.add_argument("--executor", choices=["local", "ray"], default="local")
    b.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
    b.add_argument(
        "--workers", type=_positive_int, default=None, help="parallel cells (default: the cores)"
    )
    b.add_argument("--out", default="bench", help="folder of the runs (default bench/)")
    b.add_argument("--resume", metavar="RUN_DIR", default=None, help="continue this run folder")
    b.add_argument(
        "--new", action="store_true", help="start a new run folder even if one can be continued"
    )
    b.add_argument(
        "--only",
        action="append",
        metavar="KEY=PATTERN[,PATTERN...]",
        default=[],
        help="run just the cells whose parameter KEY (task, method, plant, seed, variant, ...) "
        "matches one of the shell-style patterns; repeat for several keys. Same run folder: "
        "a later call without --only does the rest",
    )
    b.add_argument("--no-progress", action="store_true", help="no line per finished cell")
    b.add_argument(
        "--results-file",
        default="benchmarks/RESULTS.md",
        metavar="PATH",
        help="with SUITE 'results': the page to write (default benchmarks/RESULTS.md)",
    )
    b.set_defaults(func=_cmd_bench)
    p = sub.add_parser("tasks", help="list the registered tasks (or task files) and check them")
    p.add_argument("names", nargs="*", help="task names or task files (default: every registered)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=_cmd_tasks)
    t = sub.add_parser(
        "template",
        help="write a commented task file with every key",
        description="Write a task file with every key, its unit and its default, commented: a "
        "UR5 reaching over a box on its mounting table, ready for `reftraj run PATH`.",
    )
    t.add_argument(
        "path",
        nargs="?",
        default="task.toml",
        help="where to write it (default task.toml; - prints it)",
    )
    t.add_argument("--force", action="store_true", help="overwrite PATH if it exists")
    t.set_defaults(func=_cmd_template)
    return parser


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {v}")
    return v


def _steps(text: str) -> int | str:
    return "auto" if text == "auto" else _positive_int(text)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``reftraj`` command; returns the exit status."""
    args = build_parser().parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    return int(args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
