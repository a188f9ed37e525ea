"""Run folders and the ``reftraj run`` command line: what ``--out`` accepts, refused resumes
that change nothing, the printed resume command, strict JSON, exit status 2 on bad input.

Every run here is tiny (a few hundred env steps; the API runs without baselines)."""

from __future__ import annotations

import contextlib
import io
import json
import os
import shlex
import shutil
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from reftraj.cli import build_parser, main
from reftraj.errors import ConfigError
from reftraj.learners.checkpoint import load_checkpoint, save_checkpoint
from reftraj.learners.train import CHECKPOINT_KIND, RESUME_FREE_KEYS
from reftraj.run import (
    DEFAULT_BUDGET,
    DEFAULT_BUDGET_DURATION,
    RUN_FORMAT,
    is_run_folder,
    package_version,
    resume_command,
    run_task,
)

TINY: dict[str, Any] = {"budget": 300, "progress": False, "baselines": (), "paper_table": False}


def _snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file below ``folder``: its bytes and modification time [ns]."""
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _strict(text: str) -> Any:
    """``json.loads`` that refuses bare NaN / Infinity."""

    def refuse(name: str) -> Any:
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished tiny run (seed 0, 300 steps); copy it before changing it."""
    out = tmp_path_factory.mktemp("runs") / "done"
    run_task("bookshelf-1", out, **TINY)
    return out


def _copy(run: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(run, dst)
    return dst


# ------------------------------------------------------------------ what marks a run folder
def test_a_run_folder_is_marked_by_its_config(finished_run: Path, tmp_path: Path) -> None:
    config = json.loads((finished_run / "config.json").read_text())
    assert config["format"] == RUN_FORMAT and config["reftraj_version"] == package_version()
    assert is_run_folder(finished_run)
    (tmp_path / "config.json").write_text(json.dumps({"task": "bookshelf-1"}))
    assert not is_run_folder(tmp_path)
    assert not is_run_folder(tmp_path / "missing")


def test_out_refuses_a_folder_of_other_files(tmp_path: Path) -> None:
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "report.md").write_text("my notes\n")
    (mine / "config.json").write_text('{"lr": 0.1}\n')
    before = _snapshot(mine)
    with pytest.raises(ConfigError, match="not a reftraj run") as exc:
        run_task("bookshelf-1", mine, **TINY)
    assert "report.md" in str(exc.value) and "--force" in str(exc.value)
    assert _snapshot(mine) == before
    # --force writes the run there: the run's files replace those of the same name
    run_task("bookshelf-1", mine, force=True, **TINY)
    assert is_run_folder(mine)
    assert "my notes" not in (mine / "report.md").read_text()


def test_an_existing_run_is_refused_without_resume(finished_run: Path, tmp_path: Path) -> None:
    run = _copy(finished_run, tmp_path)
    before = _snapshot(run)
    with pytest.raises(ConfigError, match="already holds a run"):
        run_task("bookshelf-1", run, **TINY)
    assert _snapshot(run) == before
    with pytest.raises(ConfigError, match="holds no reftraj run to resume"):
        run_task("bookshelf-1", tmp_path / "empty", resume=True, **TINY)


# ------------------------------------------------------------------ refused resumes
@pytest.mark.parametrize(
    ("change", "named"),
    [({"seed": 1}, "seed: 0 -> 1"), ({"budget": 400}, "train.total_steps: 300 -> 400")],
)
def test_a_refused_resume_leaves_every_file_untouched(
    finished_run: Path, tmp_path: Path, change: dict[str, Any], named: str
) -> None:
    run = _copy(finished_run, tmp_path)
    before = _snapshot(run)
    with pytest.raises(ConfigError, match="differs") as exc:
        run_task("bookshelf-1", run, resume=True, **{**TINY, **change})
    assert named in str(exc.value)
    assert _snapshot(run) == before


def test_a_run_of_an_older_reftraj_resumes_with_the_settings_added_since_at_default(
    finished_run: Path, tmp_path: Path
) -> None:
    run = _copy(finished_run, tmp_path)
    cfg = json.loads((run / "config.json").read_text())
    # what a run made before these settings existed stored: no key for them
    for key in ("demonstrations", "demo_speeds"):
        del cfg["train"][key]
    del cfg["train"]["env"]["reward"]["goal_distance"]
    (run / "config.json").write_text(json.dumps(cfg))
    run_task("bookshelf-1", run, resume=True, **TINY)  # the same run: accepted
    # a key missing from the old run whose value now is not its default is still refused
    del cfg["train"]["total_steps"]  # TINY's budget (300) is not the default
    (run / "config.json").write_text(json.dumps(cfg))
    with pytest.raises(ConfigError, match=r"train\.total_steps"):
        run_task("bookshelf-1", run, resume=True, **TINY)


def test_resume_ignores_exactly_the_free_keys() -> None:
    from reftraj.run import _resume_free_keys

    # the task file's path may change (its content and SHA-256 are checked)
    free = ["reftraj_version", "task_file.path", *(f"train.{k}" for k in RESUME_FREE_KEYS)]
    assert _resume_free_keys() == free


# ------------------------------------------------------------------ the printed resume command
@contextlib.contextmanager
def _interrupt_once_training_starts() -> Iterator[None]:
    """Send SIGINT (Ctrl-C) to this process as soon as training has installed its handler
    (within the block; the watcher stops when the block ends)."""
    default = signal.getsignal(signal.SIGINT)
    done = threading.Event()

    def fire() -> None:
        while signal.getsignal(signal.SIGINT) is default:
            if done.wait(0.002):
                return
        os.kill(os.getpid(), signal.SIGINT)

    thread = threading.Thread(target=fire, daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


def test_the_printed_resume_command_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "it's a run"  # quoting matters
    argv = ["run", "bookshelf-1", "--out", str(out), "--budget", "900", "--seed", "3"]
    argv += ["--variant", "reference", "--no-progress", "--max-time", "120"]
    with _interrupt_once_training_starts():
        assert main(argv) == 130
    err = capsys.readouterr().err
    printed = err.split("Resume with: ", 1)[1].strip()
    assert f"`{printed}`" in (out / "report.md").read_text()  # the report says the same
    words = shlex.split(printed)
    assert words[:2] == ["reftraj", "run"] and "--resume" in words
    steps_before = sum(1 for _ in (out / "train" / "log.jsonl").open())
    assert main(words[1:]) == 0, capsys.readouterr().err
    log = [json.loads(line) for line in (out / "train" / "log.jsonl").open()]
    assert len(log) > steps_before and log[-1]["step"] >= 900
    config = json.loads((out / "config.json").read_text())
    assert (config["seed"], config["variant"], config["train"]["total_steps"]) == (
        3,
        "reference",
        900,
    )


def test_resume_command_round_trips_through_the_parser() -> None:
    out = 'runs/my run\'s "folder"'
    cmd = resume_command(
        "bookshelf-2",
        out,
        seed=7,
        budget=1234,
        variant_name="plain-td3",
        plant="jerk",
        progress=False,
        max_wall_time=0.1,
        checkpoint_every=500,
        checkpoint_seconds=2.5,
    )
    words = shlex.split(cmd)
    assert words[:2] == ["reftraj", "run"]
    a = build_parser().parse_args(words[1:])
    assert (a.task, a.out, a.seed, a.budget, a.variant, a.plant) == (
        "bookshelf-2",
        out,
        7,
        1234,
        "plain-td3",
        "jerk",
    )
    assert a.no_progress and a.resume and not a.force
    assert (a.max_time, a.checkpoint_every, a.checkpoint_seconds) == (0.1, 500, 2.5)


# ------------------------------------------------------------------ options
@pytest.fixture(scope="module")
def cli_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """A tiny ``reftraj run --json`` (every baseline and the paper's table): folder, stdout."""
    out = tmp_path_factory.mktemp("cli") / "r"
    argv = ["run", "bookshelf-1", "--out", str(out), "--budget", "300", "--no-progress"]
    argv += ["--json", "--checkpoint-every", "100", "--checkpoint-seconds", "7.5"]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):  # capsys is function-scoped
        assert main(argv) == 0
    return out, buf.getvalue()


def test_cli_options_reach_the_run(cli_run: tuple[Path, str], tmp_path: Path) -> None:
    out, stdout = cli_run
    rows = _strict(stdout)  # stdout holds the JSON alone
    assert rows == _strict((out / "results.json").read_text())
    assert rows[0]["method"] == "rl-full" and len(rows) > 1
    train = json.loads((out / "config.json").read_text())["train"]
    assert (train["checkpoint_every"], train["checkpoint_seconds"]) == (100, 7.5)
    # checkpoint_seconds=0 (--checkpoint-seconds 0): by steps only
    run_task("bookshelf-1", tmp_path / "s", checkpoint_seconds=0, **TINY)
    assert (
        json.loads((tmp_path / "s" / "config.json").read_text())["train"]["checkpoint_seconds"]
        is None
    )


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"reftraj {package_version()}"
    assert package_version() != "unknown"


def test_help_quotes_the_one_statement_of_the_duration(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert DEFAULT_BUDGET_DURATION in text and f"{DEFAULT_BUDGET:_}" in text


# ------------------------------------------------------------------ strict JSON
def test_json_files_are_strict(cli_run: tuple[Path, str]) -> None:
    out, _ = cli_run
    results = _strict((out / "results.json").read_text())
    # the paper's yardstick does not stop at the goal: no time to rest, null
    assert any(row.get("yardstick") == "paper" and row["time_to_rest"] is None for row in results)
    _strict((out / "config.json").read_text())
    verdicts = list((out / "trajectories").glob("*.verdict.json"))
    assert len(verdicts) >= 3
    for path in verdicts:
        _strict(path.read_text())


# ------------------------------------------------------------------ exit status 2
def _unwritable(tmp_path: Path) -> Path:
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o500)
        return locked / "out"
    probe = Path("/sys/reftraj-probe")  # root writes anywhere but in sysfs
    try:
        probe.mkdir()
    except OSError:
        return probe
    probe.rmdir()
    pytest.skip("no unwritable folder available")


def _crafted_checkpoint(finished_run: Path, tmp_path: Path) -> Path:
    run = _copy(finished_run, tmp_path)
    state = load_checkpoint(run / "train" / "checkpoint.pt", CHECKPOINT_KIND)
    state["steps"] = "many"
    save_checkpoint(run / "train" / "checkpoint.pt", CHECKPOINT_KIND, state)
    return run


def _bad_out(case: str, tmp_path: Path, finished_run: Path) -> tuple[str, list[str]]:
    if case == "file":
        (tmp_path / "a-file").write_text("x")
        return str(tmp_path / "a-file"), []
    if case == "devnull":
        return "/dev/null", []
    if case == "unwritable":
        return str(_unwritable(tmp_path)), []
    if case == "train-is-a-file":  # an OSError while writing the folder
        (tmp_path / "f").mkdir()
        (tmp_path / "f" / "train").write_text("not a folder")
        return str(tmp_path / "f"), ["--force"]
    assert case == "crafted-checkpoint"
    return str(_crafted_checkpoint(finished_run, tmp_path)), ["--resume"]


@pytest.mark.parametrize(
    "case",
    [
        "file",
        "devnull",
        "unwritable",
        "train-is-a-file",
        "crafted-checkpoint",
    ],
)
def test_bad_out_exits_2_with_one_line(
    case: str, tmp_path: Path, finished_run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, extra = _bad_out(case, tmp_path, finished_run)
    argv = ["run", "bookshelf-1", "--out", out, "--budget", "300", "--no-progress", *extra]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err
    assert out in err or str(Path(out) / "train") in err


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["--seed", "-1"], "seed"),
        (["--seed", str(2**64)], "seed"),
        (["--max-time", "nan"], "max_wall_time"),
        (["--checkpoint-every", "-5"], "checkpoint_every"),
        (["--checkpoint-seconds", "-1"], "checkpoint_seconds"),
        (["--variant", "best"], "variant"),
        (["--set", "td3.gamma=2"], "training.td3.gamma"),
        (["--set", "td3.no_such_field=1"], "training.td3.no_such_field"),
        (["--set", "gamma=0.9"], "SECTION.FIELD=VALUE"),
    ],
)
def test_bad_settings_exit_2_before_anything_is_written(
    argv: list[str], named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert main(["run", "bookshelf-1", "--out", str(out), "--budget", "300", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and named in err
    assert not out.exists()


def test_unknown_task_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "no-such-task", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "no-such-task" in err and "bookshelf-1" in err
    assert not (tmp_path / "o").exists()
