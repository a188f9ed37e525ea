"""The views of a finished ``reftraj run`` folder: the replay and the plots, written beside it.

:func:`write_run_views` is what the run's HTML report embeds: ``replay.html`` (every method's
motion in the scene), ``joint_profiles.png`` (per joint, against the limits) and
``learning_curves.png`` (the greedy evaluations during training, from ``train/eval.jsonl``).
"""

from __future__ import annotations

from pathlib import Path as FsPath

__all__ = ["write_run_views"]


def write_run_views(
    run_dir: str | FsPath, out_dir: str | FsPath | None = None, *, replay: bool = True
) -> dict[str, FsPath]:
    """Write the replay and the plots of a run folder.

    Args:
        run_dir: a folder made by ``reftraj run`` (``config.json``, ``trajectories/*.npz``,
            ``reference.npy``, ``train/eval.jsonl``).
        out_dir: where to write (default: ``run_dir``).
        replay: also write ``replay.html`` (needs meshcat, the ``viz`` extra).

    Returns:
        What was written: ``"replay"``, ``"joint_profiles"``, ``"learning_curves"`` (the last
        only where ``train/eval.jsonl`` has evaluations) -> path.

    Raises:
        ConfigError: the folder names no task or holds no trajectory.
    """
    from reftraj.run_folder import run_task_of
    from reftraj.viz.plots import plot_joint_profiles, plot_learning_curves, read_jsonl
    from reftraj.viz.replay import read_run, replay_html

    run = FsPath(run_dir)
    out = FsPath(out_dir) if out_dir is not None else run
    out.mkdir(parents=True, exist_ok=True)
    task_name, trajectories, reference = read_run(run)
    task = run_task_of(run)
    written: dict[str, FsPath] = {}
    if replay:
        written["replay"] = replay_html(
            task,
            trajectories,
            out / "replay.html",
            reference,
            title=f"{task_name}: {run.resolve().name}",
        )
    written["joint_profiles"] = out / "joint_profiles.png"
    plot_joint_profiles(
        trajectories,
        task.robot.limits,
        title=f"{task_name}: each method's joint profiles, limits dashed",
        path=written["joint_profiles"],
    )
    evals = run / "train" / "eval.jsonl"
    if evals.is_file() and any("step" in r for r in read_jsonl(evals)):
        plot_learning_curves(evals, path=out / "learning_curves.png")
        written["learning_curves"] = out / "learning_curves.png"
    return written
