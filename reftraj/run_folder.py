"""The rules of a run folder: what makes a folder a run, when a run may write there, resuming.

A folder is a reftraj *run folder* when its ``config.json`` is a JSON object whose ``"format"`` is
:data:`RUN_FORMAT`. :func:`reftraj.run.run_task` writes only into a missing or empty folder, or
into a run folder with ``resume`` or ``force``; every check here comes before anything is written.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import tempfile
from pathlib import Path as FsPath
from typing import TYPE_CHECKING, Any

from reftraj._diff import added_at_default, describe_differences, differences
from reftraj._io import json_dumps
from reftraj.errors import ConfigError

if TYPE_CHECKING:  # the learners import torch: loaded when a run starts, not for ``--help``
    from reftraj.learners.train import TrainConfig
    from reftraj.tasks import Task

__all__ = [
    "RUN_FORMAT",
    "RUN_FORMAT_VERSION",
    "is_run_folder",
    "package_version",
    "resume_command",
    "run_task_of",
]

#: The ``"format"`` of a run folder's ``config.json``: what marks a folder as a reftraj run.
RUN_FORMAT = "reftraj-run"
#: Version of the run folder layout (``config.json["format_version"]``); a resume needs the same.
RUN_FORMAT_VERSION = 1


def resume_command(
    task_name: str,
    out_dir: str | FsPath,
    *,
    seed: int,
    budget: int,
    variant_name: str,
    plant: str,
    progress: bool = True,
    max_wall_time: float | None = None,
    checkpoint_every: int | None = None,
    checkpoint_seconds: float | None = None,
    episode_steps: int | str | None = None,
) -> str:
    """The ``reftraj run`` command line that resumes the run with these settings.

    Every word shell-quoted (:func:`shlex.join`): the settings that change the numbers, and those
    given that cannot (progress, wall-time limit, checkpoint cadence) as they were.
    """
    words = ["reftraj", "run", task_name, f"--out={out_dir}", "--seed", str(seed)]
    words += ["--budget", str(budget), "--variant", variant_name, "--plant", plant]
    if not progress:
        words.append("--no-progress")
    if max_wall_time is not None:
        words += ["--max-time", repr(float(max_wall_time))]
    if checkpoint_every is not None:
        words += ["--checkpoint-every", str(checkpoint_every)]
    if checkpoint_seconds is not None:
        words += ["--checkpoint-seconds", repr(float(checkpoint_seconds))]
    if episode_steps is not None:
        words += ["--episode-steps", str(episode_steps)]
    return shlex.join([*words, "--resume"])


def is_run_folder(path: str | FsPath) -> bool:
    """Whether ``path`` is a reftraj run folder.

    Its ``config.json`` is a JSON object whose ``"format"`` is :data:`RUN_FORMAT`.
    """
    return _stored_config(FsPath(path)) is not None


def _stored_config(out: FsPath) -> dict[str, Any] | None:
    """The run configuration stored in ``out/config.json``, or None when ``out`` is no run."""
    try:
        data = json.loads((out / "config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):  # missing, unreadable, not UTF-8, not JSON
        return None
    if isinstance(data, dict) and data.get("format") == RUN_FORMAT:
        return data
    return None


def _run_config(
    task_name: str,
    seed: int,
    variant_name: str,
    plant: str,
    cfg: TrainConfig,
    task_file: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The content of ``config.json``, as it reads back (JSON types: lists, None).

    ``task_file``: the task file's path, SHA-256 and content
    (:meth:`reftraj.tasks.TaskFile.record`), or None for a task built in Python; a resume
    checks it like every other setting.
    """
    config = {
        "format": RUN_FORMAT,
        "format_version": RUN_FORMAT_VERSION,
        "reftraj_version": package_version(),
        "task": task_name,
        "task_file": task_file,
        "seed": seed,
        "variant": variant_name,
        "plant": plant,
        "train": cfg.to_dict(),
    }
    return dict(json.loads(json_dumps(config)))


def _accept_out_dir(out: FsPath, config: dict[str, Any], *, resume: bool, force: bool) -> None:
    """Refuse ``out`` (a ConfigError naming it) unless this run may write there; reads only."""
    if out.exists() and not out.is_dir():
        raise ConfigError(
            f"out_dir {out} is not a folder; choose a folder (missing, empty or a run folder)",
            input="out_dir",
            value=str(out),
        )
    try:
        entries = sorted(p.name for p in out.iterdir()) if out.is_dir() else []
    except OSError as exc:
        raise ConfigError(
            f"out_dir {out} cannot be read: {exc.strerror or exc}", input="out_dir", value=str(out)
        ) from exc
    stored = _stored_config(out) if entries else None
    if resume:
        if stored is None:
            raise ConfigError(
                f"out_dir {out} holds no reftraj run to resume (no config.json with format "
                f"{RUN_FORMAT!r}); drop --resume to start a run",
                input="out_dir",
                value=str(out),
            )
        keys = differences(stored, config, ignore=_resume_free_keys())
        # a setting added since the run was made, at its default here, is the same run
        from reftraj.learners.train import TrainConfig

        default = {"train": TrainConfig().to_dict()}
        keys = [k for k in keys if not added_at_default(stored, config, k, default)]
        if keys:
            raise ConfigError(
                f"cannot resume the run in {out}: its config.json differs from these settings "
                f"in {describe_differences(stored, config, keys)} (old -> new); resume with the "
                "run's settings (as printed when it stopped) or choose another folder",
                input="out_dir",
                value=keys,
            )
        return
    if not entries or force:
        return
    if stored is not None:
        raise ConfigError(
            f"out_dir {out} already holds a run; pass resume=True (--resume) to continue it, "
            "force=True (--force) to start afresh there, or choose another folder",
            input="out_dir",
            value=str(out),
        )
    shown = ", ".join(entries[:5]) + (f" and {len(entries) - 5} more" if len(entries) > 5 else "")
    raise ConfigError(
        f"out_dir {out} holds files that are not a reftraj run ({shown}); choose a new or "
        "empty folder, or pass force=True (--force) to write the run there (its files "
        "overwrite those of the same name)",
        input="out_dir",
        value=str(out),
    )


def run_task_of(run_dir: str | FsPath) -> Task:
    """The task of a run folder, rebuilt from its ``config.json``.

    From the task file's content recorded there (its relative paths resolved from where the
    file was), else the registered task of that name.

    Raises:
        ConfigError: the folder's ``config.json`` is missing or names no task.
        TaskError: the recorded task file no longer loads (e.g. a scene file it names moved).
        UnknownNameError: no task file recorded and the name is not registered.
    """
    from reftraj._io import tomllib
    from reftraj.tasks import make_task
    from reftraj.tasks.taskfile import task_file_from_dict

    run = FsPath(run_dir)
    try:
        stored = json.loads((run / "config.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        stored, why = None, f": {exc}"
    else:
        why = ""
    if not isinstance(stored, dict) or "task" not in stored:
        raise ConfigError(
            f"{run / 'config.json'} must exist and name the task ({{'task': ...}}){why}",
            input=str(run / "config.json"),
            value=str(run),
        )
    record = stored.get("task_file")
    if isinstance(record, dict) and isinstance(record.get("text"), str):
        path = FsPath(str(record.get("path") or run / "task.toml"))
        data = tomllib.loads(record["text"])
        return task_file_from_dict(
            data,
            base_dir=path.parent,
            source=f"task file {path} (as recorded in {run / 'config.json'})",
            default_name=path.stem,
            text=record["text"],
            path=path,
        ).task
    return make_task(str(stored.get("task")))


def _resume_free_keys() -> list[str]:
    """Dotted keys of ``config.json`` that may differ on resume (they cannot change numbers).

    The task file's path is one: its content (and SHA-256) is what is checked.
    """
    from reftraj.learners.train import RESUME_FREE_KEYS

    return ["reftraj_version", "task_file.path", *(f"train.{k}" for k in RESUME_FREE_KEYS)]


def _check_writable(out: FsPath) -> None:
    """Create ``out`` and a probe file in it (removed), or raise a ConfigError naming it."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".reftraj-probe.", dir=out)
        os.close(fd)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(probe)
    except OSError as exc:
        raise ConfigError(
            f"out_dir {out} is not a writable folder: {exc.strerror or exc}",
            input="out_dir",
            value=str(out),
        ) from exc


def package_version() -> str:
    """The installed reftraj's version (package metadata; else ``reftraj.__version__``)."""
    import importlib.metadata

    try:
        return importlib.metadata.version("reftraj")
    except importlib.metadata.PackageNotFoundError:
        import reftraj

        return str(getattr(reftraj, "__version__", "unknown"))
