"""The benchmark suite (reftraj.bench.suite, ``reftraj bench``): suite files checked, every
shipped suite's ``--quick`` version run with sanity checks on its numbers, a run killed mid-way
resumed to the same numbers as an uninterrupted one, and the same numbers on Ray as locally."""

from __future__ import annotations

import csv
import importlib.metadata
import importlib.util
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from reftraj.bench.suite import (
    SUITES_DIR,
    TIMING_COLUMNS,
    expand,
    load_suite,
    read_rows,
    run_suite,
)
from reftraj.cli import main
from reftraj.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("table1", "fig3", "fig5", "fig6", "table2", "frontier", "perf")

# a small grid of quick cells (Ruckig and the bound: well under a second each)
TINY = """
kind = "frontier"
description = "tiny"
seeds = 1
[grid]
tasks = ["bookshelf-1"]
methods = ["bound", "ruckig-blend"]
caps = [0.5, 1.0, 2.0]
"""


def _write(tmp_path: Path, text: str, name: str = "tiny.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _numbers(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows without the timing columns (those differ between runs)."""
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


@pytest.fixture(scope="module")
def tiny_pool_numbers(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, Any]]:
    """TINY run uninterrupted on a local pool of two worker processes: the reference numbers
    that the resumed run and the Ray run must give (one run, read by both tests)."""
    tmp = tmp_path_factory.mktemp("tiny-pool")
    run = run_suite(_write(tmp, TINY), out=tmp / "out", workers=2, report=False)
    assert run.complete and not run.failed
    return _numbers(read_rows(run.folder))


# ---------------------------------------------------------------------------- suite files
@pytest.mark.parametrize(
    ("text", "named"),
    [
        ('kind = "methods"\nseedz = 2\n', "seedz"),
        (
            'kind = "frontier"\n[grid]\ntasks = ["a"]\nmethods = ["bound"]\ncaps = [1]\n'
            "kaps = [2]\n",
            "kaps",
        ),
        ('kind = "perf"\n[grid]\nmeasures = ["ruckig"]\n[settings]\nrepeat = 1\n', "repeat"),
        ('kind = "perf"\n[grid]\nmeasures = ["ruckig"]\n[quick.settings]\nnn = 1\n', "nn"),
        ('kind = "perf"\n[grid]\nmeasures = ["ruckig"]\n[quick]\nseed = 1\n', "seed"),
        ('kind = "perf"\n[grid]\nmeasures = "ruckig"\n', "grid.measures"),
        ('kind = "perf"\n[grid]\nmeasures = ["ruckig"]\n[settings]\nn = "many"\n', "settings.n"),
        ('kind = "perf"\n[grid]\nmeasures = ["ruckig"]\n[settings]\nn = 1.5\n', "settings.n"),
        ('kind = "tables"\n', "kind"),
        ('kind = "methods"\n[grid]\ntasks = ["bookshelf-1"]\n', "methods"),
        ('kind = "perf"\nseeds = 0\n[grid]\nmeasures = ["ruckig"]\n', "seeds"),
    ],
)
def test_suite_file_errors_name_the_key(tmp_path: Path, text: str, named: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as err:
        load_suite(path)
    assert named in str(err.value) and str(path) in str(err.value)


@pytest.mark.parametrize(
    ("old", "new", "named"),
    [
        ('tasks = ["bookshelf-1"]', 'tasks = ["bookshelf-9"]', "grid.tasks has 'bookshelf-9'"),
        ('"ruckig-blend"]', '"ruckig-blnd"]', "grid.methods has 'ruckig-blnd'"),
        ("caps = [0.5, 1.0, 2.0]", "caps = [0.5, -1.0]", "grid.caps"),
    ],
)
def test_grid_values_are_checked_before_anything_is_written(
    tmp_path: Path, old: str, new: str, named: str
) -> None:
    assert old in TINY
    suite = _write(tmp_path, TINY.replace(old, new))
    with pytest.raises(ConfigError, match=named):
        run_suite(suite, out=tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_unknown_suite_lists_the_shipped_ones(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "tabel1", "--out", "/nonexistent-never-written"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: unknown suite 'tabel1'") and "table1" in err


def test_shipped_suites_load_full_and_quick() -> None:
    assert sorted(p.stem for p in SUITES_DIR.glob("*.toml")) == sorted(SHIPPED)
    for name in SHIPPED:
        full, quick = load_suite(name), load_suite(name, quick=True)
        assert quick.quick and not full.quick
        n_full, n_quick = len(expand(full)), len(expand(quick))
        assert 0 < n_quick <= n_full
        keys = [c.key for c in expand(full)]
        assert len(set(keys)) == len(keys)  # every cell has its own key
    t1 = load_suite("table1")
    cells = expand(t1)
    assert len(cells) == 13 * 5 * (5 + 5)  # optimal: acceleration only; unlimited PID: velocity
    assert {c.params["plant"] for c in cells if c.params["method"] == "optimal"} == {"acceleration"}
    assert {c.params["plant"] for c in cells if c.params["method"] == "rrt-pid-unlimited"} == {
        "velocity"
    }
    assert load_suite("fig3", seeds=3).seeds == 3


# ---------------------------------------------------------------------------- quick suites
def _finite_positive(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _check_methods(rows: list[dict[str, Any]]) -> None:
    for r in rows:
        assert isinstance(r["success"], bool)
        if r["plant"] == "velocity":
            if r["reached_clean"]:
                assert _finite_positive(r["time_to_goal"])
                assert r["time_to_goal"] >= r["reach_bound"] - 1e-9
        elif r["success"]:  # verified: rest to rest within the limits, above the bound
            assert _finite_positive(r["time_to_rest"])
            assert r["time_to_rest"] >= r["rest_bound"] - 1e-9
            assert r["acceleration_ratio"] <= 1 + 1e-6 and r["velocity_ratio"] <= 1 + 1e-6
    assert any(r["success"] for r in rows)  # Ruckig is verified on BookShelf 1


def _check_learning(rows: list[dict[str, Any]]) -> None:
    curve = [r for r in rows if r["row"] == "curve"]
    assert curve and all(0 <= r["eval_success"] <= 1 for r in curve)
    for r in curve:
        assert math.isfinite(r["return_no_reference"]) and math.isfinite(r["return"])
        if r["variant"] == "no-reference":  # w7 = w8 = 0: the two returns agree
            assert r["return_no_reference"] == pytest.approx(r["return"], abs=1e-6)
    final = [r for r in rows if r["row"] == "final"]
    assert {(r["variant"], r["seed"]) for r in final} == {(r["variant"], r["seed"]) for r in curve}


def _check_table2(rows: list[dict[str, Any]]) -> None:
    for r in rows:
        for part in ("train", "test"):
            assert 0 <= r[f"{part}_reached"] <= r[f"{part}_goals"]
            assert 0 <= r[f"{part}_executable"] <= r[f"{part}_goals"]
        assert 0 <= r["test_outside_reached"] <= r["test_outside_ball"] <= r["test_goals"]
        assert r["test_goals"] + r["test_unreachable_ik"] == 3


def _check_frontier(rows: list[dict[str, Any]]) -> None:
    bound = {r["cap"]: r["time_to_rest"] for r in rows if r["method"] == "bound"}
    assert bound[0.5] > bound[1.0]  # a lower acceleration cap: a slower bound
    for r in rows:
        if r["method"] != "bound" and r["verified"]:
            assert r["time_to_rest"] >= bound[r["cap"]] - 1e-9


def _check_perf(rows: list[dict[str, Any]]) -> None:
    assert {r["measure"] for r in rows} == set(load_suite("perf").grid["measures"])
    for r in rows:
        assert _finite_positive(r["ours"])
        if r["reference"] is not None:
            assert _finite_positive(r["reference"]) and _finite_positive(r["ratio"])
    # each installed peer is measured, and named with its version
    measured = {r["reference_name"] for r in rows if r["reference"] is not None}
    for module, dist, label in (
        ("ompl", "ompl", "OMPL"),
        ("stable_baselines3", "stable-baselines3", "Stable-Baselines3"),
    ):
        if importlib.util.find_spec(module) is not None:
            named = f"{label} {importlib.metadata.version(dist)} "
            assert any(n.startswith(named) for n in measured), (label, measured)


def _check_profiles(rows: list[dict[str, Any]]) -> None:
    assert {r["method"] for r in rows} == {"rl", "rrt-ruckig-blend"}
    for r in rows:
        if r["method"] == "rrt-ruckig-blend" or r["success"]:  # a motion was played
            per = json.loads(r["max_acceleration_ratio_per_joint"])
            assert len(per) == 6 and max(per) <= 1 + 1e-6


CHECKS = {
    "table1": (_check_methods, []),
    "fig3": (_check_learning, ["curves_bookshelf-2.png"]),
    "fig5": (_check_profiles, ["accelerations_bookshelf-1.png"]),
    "fig6": (_check_learning, ["curves_bookshelf-1.png"]),
    "table2": (_check_table2, []),
    "frontier": (_check_frontier, ["frontier_bookshelf-1.png"]),
    "perf": (_check_perf, []),
}


@pytest.mark.parametrize("name", SHIPPED)
def test_quick_suite_runs_and_is_sane(tmp_path: Path, name: str) -> None:
    run = run_suite(name, quick=True, out=tmp_path, workers=1, command="test")
    assert run.complete and not run.failed and run.ran == run.total
    folder = run.folder
    assert folder.parent == tmp_path / name
    head = json.loads((folder / "run.json").read_text())
    assert head["command"] == "test" and head["config"]["quick"] is True
    assert head["machine"]["cores"] >= 1 and head["date"] and "commit" in head
    rows = read_rows(folder)
    assert rows
    with (folder / "cells.csv").open() as fh:
        lines = list(csv.DictReader(fh))
    assert len(lines) == len(rows)  # one CSV row per cell and evaluation
    assert {r["cell"] for r in lines} == set(head["cells"])
    check, plots = CHECKS[name]
    check(rows)
    summary = (folder / "summary.md").read_text()
    assert "**Quick run**" in summary and f"cells finished: {run.total} of {run.total}" in summary
    for p in plots:
        assert (folder / p).stat().st_size > 5000 and p in summary
    if name == "table1":
        assert "| 0.56 |" in summary and "| 0.34 |" in summary  # the paper's Table I beside ours


# ---------------------------------------------------------------------------- resume
def test_killed_run_resumes_to_the_uninterrupted_numbers(
    tmp_path: Path, tiny_pool_numbers: list[dict[str, Any]]
) -> None:
    suite = _write(tmp_path, TINY)
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [sys.executable, "-m", "reftraj.cli", "bench", str(suite), "--out", str(out)]
    proc = subprocess.Popen([*cmd, "--workers", "1"], env=env, stdout=subprocess.DEVNULL)
    cells_dir = None
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            found = list(out.glob("tiny/*/cells/*.json"))
            if found:
                cells_dir = found[0].parent
                break
            assert proc.poll() is None, "the run ended before a cell finished"
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert cells_dir is not None
    folder = cells_dir.parent
    n_before = len(list(cells_dir.glob("*.json")))
    assert 1 <= n_before < 6, "killed mid-run"
    # what was written is whole: every cell file parses, the CSV (if any) has whole rows
    for p in cells_dir.glob("*.json"):
        json.loads(p.read_text())
    # the same command continues the newest unfinished run, skipping the finished cells
    again = run_suite(suite, out=out, workers=1)
    assert again.resumed and again.folder == folder
    assert again.skipped == n_before and again.ran == 6 - n_before and again.complete
    assert not list(folder.rglob("*.tmp"))
    # uninterrupted, on a pool of two worker processes: the same numbers
    assert _numbers(read_rows(folder)) == tiny_pool_numbers
    # a finished run is not continued: the same command starts a new folder
    third = run_suite(suite, out=out, workers=1, report=False)
    assert third.folder != folder and not third.resumed
    # resuming a folder under another configuration is refused, naming the key
    with pytest.raises(ConfigError, match="seeds"):
        run_suite(suite, out=out, seeds=2, resume=folder)


def test_only_runs_a_slice_in_the_same_folder_and_the_rest_later(
    tmp_path: Path, tiny_pool_numbers: list[dict[str, Any]], capsys: pytest.CaptureFixture[str]
) -> None:
    suite = _write(tmp_path, TINY)
    out = tmp_path / "out"
    # the CLI: one key, two patterns; the slice is the 2 Ruckig cells of caps 0.5 and 2
    rc = main(["bench", str(suite), "--out", str(out), "--workers", "1", "--no-progress",
               "--only", "method=ruckig-*", "--only", "cap=0.5,2*"])  # fmt: skip
    assert rc == 0
    assert "4 left to do outside --only" in capsys.readouterr().out
    (folder,) = (out / "tiny").iterdir()
    rows = read_rows(folder)
    assert sorted((r["method"], r["cap"]) for r in rows) == [("ruckig-blend", 0.5),
                                                             ("ruckig-blend", 2.0)]  # fmt: skip
    # without --only the same folder is continued with the other 4 cells
    rest = run_suite(suite, out=out, workers=1, report=False, command="reftraj bench the-rest")
    assert rest.folder == folder and rest.skipped == 2 and rest.ran == 4 and rest.complete
    assert _numbers(read_rows(folder)) == tiny_pool_numbers
    # run.json names both parts, and the summary says the run was continued by the second
    parts = json.loads((folder / "run.json").read_text())["parts"]
    assert len(parts) == 2 and "--only" in parts[0]["command"]
    assert parts[1]["command"] == "reftraj bench the-rest"
    from reftraj.bench.suite import write_report

    summary = write_report(folder).read_text()
    assert "continued by `reftraj bench the-rest`" in summary


@pytest.mark.parametrize(
    ("only", "named"),
    [
        ({"metod": ["bound"]}, "no cell of this suite has the parameter 'metod'"),
        ({"method": ["rrt-*"]}, "method=rrt-\\*: matches none"),
    ],
)
def test_only_with_a_typo_is_refused_before_anything_runs(
    tmp_path: Path, only: dict[str, list[str]], named: str
) -> None:
    with pytest.raises(ConfigError, match=named):
        run_suite(_write(tmp_path, TINY), out=tmp_path / "out", only=only)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("item", ["task", "task=", "=ur5", "task=,"])
def test_only_items_need_a_key_and_a_pattern(item: str) -> None:
    from reftraj.bench.suite.runner import parse_only

    with pytest.raises(ConfigError, match="KEY=PATTERN"):
        parse_only([item])


def test_a_resumed_run_takes_the_codes_expansion_of_its_grid(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import reftraj.bench.suite.cells as cells_mod

    suite = _write(tmp_path, TINY)
    out = tmp_path / "out"
    applies = cells_mod._applies

    def without_cap_2(kind: str, p: dict[str, Any]) -> bool:
        return applies(kind, p) and p.get("cap") != 2.0

    # an older code's expansion: no cap-2 cells; the run is whole for it
    monkeypatch.setattr(cells_mod, "_applies", without_cap_2)
    first = run_suite(suite, out=out, workers=1, report=False)
    assert first.complete and first.total == 4
    monkeypatch.setattr(cells_mod, "_applies", applies)
    # this code's expansion has 2 more cells: the same command continues the run with them
    again = run_suite(suite, out=out, workers=1, report=False)
    assert again.folder == first.folder and again.ran == 2 and again.complete
    head = json.loads((first.folder / "run.json").read_text())
    assert len(head["cells"]) == len(head["keys"]) == 6
    assert [(e["added"], e["removed"]) for e in head["expansions"]] == [(2, 0)]
    # and back: a cell no longer in the grid leaves the tables, its file kept aside
    monkeypatch.setattr(cells_mod, "_applies", without_cap_2)
    third = run_suite(suite, out=out, workers=1, report=False, resume=first.folder)
    assert third.ran == 0 and third.complete and third.total == 4
    assert len(read_rows(first.folder)) == 4
    assert len(list((first.folder / "superseded").glob("*.json"))) == 2
    assert (
        "no longer in the suite's grid" in (first.folder / "superseded" / "README.txt").read_text()
    )
    head = json.loads((first.folder / "run.json").read_text())
    assert [(e["added"], e["removed"]) for e in head["expansions"]] == [(2, 0), (0, 2)]


# ---------------------------------------------------------------------------- executors
@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed")
def test_ray_gives_the_local_numbers(
    tmp_path: Path, tiny_pool_numbers: list[dict[str, Any]], monkeypatch: pytest.MonkeyPatch
) -> None:
    if "PYTHONPATH" not in os.environ:  # the Ray workers import reftraj from this checkout
        monkeypatch.setenv("PYTHONPATH", str(ROOT))
    # one Ray worker (a process apart from this one): starting fewer is most of the saving
    ray = run_suite(_write(tmp_path, TINY), out=tmp_path / "ray", executor="ray", workers=1,
                    report=False)  # fmt: skip
    assert ray.complete and not ray.failed and ray.ran == len(tiny_pool_numbers)
    assert _numbers(read_rows(ray.folder)) == tiny_pool_numbers


def test_ray_executor_without_ray_says_how_to_install_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ConfigError, match=r"pip install 'reftraj\[ray\]'") as err:
        run_suite(_write(tmp_path, TINY), out=tmp_path / "bench", executor="ray", workers=1)
    assert err.value.input == "executor"
    assert not list((tmp_path / "bench").rglob("cells/*.json"))  # no cell was written


def test_bad_executor_is_refused(tmp_path: Path) -> None:
    suite = _write(tmp_path, TINY)
    with pytest.raises(ConfigError, match="executor"):
        run_suite(suite, out=tmp_path, executor="dask")


def test_results_page_from_the_newest_runs(tmp_path: Path) -> None:
    suite = _write(
        tmp_path, TINY.replace("caps = [0.5, 1.0, 2.0]", "caps = [1.0]"), "frontier.toml"
    )
    run = run_suite(suite, out=tmp_path / "bench", workers=1)
    dest = tmp_path / "benchmarks" / "RESULTS.md"
    assert (
        main(["bench", "results", "--out", str(tmp_path / "bench"), "--results-file", str(dest)])
        == 0
    )
    text = dest.read_text()
    assert "## frontier: tiny (full, finished)" in text and "## table1\n\nNot run yet" in text
    assert "](results/suites/frontier-frontier_bookshelf-1.png)" in text
    assert (dest.parent / "results" / "suites" / "frontier-frontier_bookshelf-1.png").is_file()
    assert str(run.folder.name) not in text  # the page links its own copies of the plots
    # the hand-written judgement of the claims survives a rewrite
    dest.write_text(text.replace("not comparable here", "not comparable here (checked)"))
    assert (
        main(["bench", "results", "--out", str(tmp_path / "bench"), "--results-file", str(dest)])
        == 0
    )
    assert "not comparable here (checked)" in dest.read_text()
    # a stopped run (a cell missing, no plots written yet): the page draws its plots
    cells = sorted((run.folder / "cells").glob("*.json"))
    cells[-1].unlink()
    for png in run.folder.glob("*.png"):
        png.unlink()
    assert (
        main(["bench", "results", "--out", str(tmp_path / "bench"), "--results-file", str(dest)])
        == 0
    )
    text = dest.read_text()
    assert f"{len(cells) - 1} of {len(cells)} cells finished" in text
    assert (run.folder / "frontier_bookshelf-1.png").is_file()
    # each cell names the commit that ran it; a run resumed on other code says so
    from reftraj.bench.suite.reporting import cell_commits, write_report

    head = json.loads((run.folder / "run.json").read_text())
    assert cell_commits(run.folder) == {head["commit"]: len(cells) - 1}
    first = cells[0]
    record = json.loads(first.read_text())
    first.write_text(json.dumps({**record, "commit": "0123456789abcdef"}))
    summary = write_report(run.folder).read_text()
    assert "0123456789 (1 cells)" in summary and "resumed on newer code" in summary


def test_ctrl_c_during_training_records_no_cell_and_resumes_the_training(tmp_path: Path) -> None:
    """Training turns Ctrl-C into a stop at the next episode (with a checkpoint): that cell is
    not finished, and it continues from the checkpoint when the run resumes."""
    import threading

    suite = _write(
        tmp_path,
        'kind = "learning"\n[grid]\ntasks = ["bookshelf-1"]\nvariants = ["full"]\n'
        "[settings]\ntrain_steps = 6000\neval_every = 6000\n",
    )
    import reftraj.learners.train  # noqa: F401  (imported: the signal lands in the training)

    expand(load_suite(suite))
    stop = threading.Event()

    def interrupt() -> None:
        # once the cell's work folder exists its training is being set up; a second later it
        # trains (6000 steps take several seconds on a free core), whatever the machine's load
        while not stop.is_set() and not list((tmp_path / "out").glob("tiny/*/work/*")):
            time.sleep(0.05)
        if not stop.wait(1.0):
            os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Thread(target=interrupt, daemon=True)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_suite(suite, out=tmp_path / "out", workers=1)
    finally:
        stop.set()
        timer.join()
    (folder,) = (tmp_path / "out" / "tiny").iterdir()
    assert not list(folder.glob("cells/*.json"))
    # the training left its checkpoint in the cell's work folder: the cell continues from it
    (work,) = (folder / "work").iterdir()
    assert (work / "checkpoint.pt").is_file()
    again = run_suite(suite, out=tmp_path / "out", workers=1, report=False)
    assert again.resumed and again.complete and again.folder == folder
    final = [r for r in read_rows(folder) if r["row"] == "final"]
    assert final[0]["resumed_training"] is True and final[0]["step"] >= 6000
    assert not work.exists()  # removed once the cell is done


def _alive(proc: Any) -> bool:
    import psutil

    try:
        return bool(proc.is_running() and proc.status() != psutil.STATUS_ZOMBIE)
    except psutil.NoSuchProcess:
        return False


def test_an_interrupted_pool_leaves_no_worker_running(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C sent to the suite's process alone (the workers do not see it): no queued cell
    starts afterwards, and the workers still training are killed after the grace period
    (before, a worker went on with the next queued cell in the background, for hours)."""
    import threading

    import psutil

    import reftraj.bench.suite.executors as executors

    monkeypatch.setattr(executors, "STOP_GRACE", 1.0)
    # Ctrl-C as Python delivers it by default, whatever handler an earlier test left behind
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    suite = _write(
        tmp_path,
        'kind = "learning"\nseeds = 4\n[grid]\ntasks = ["bookshelf-1"]\nvariants = ["full"]\n'
        "[settings]\ntrain_steps = 200000\neval_every = 100000\n",
    )

    def workers() -> list[psutil.Process]:
        """The pool's live workers: the fork server's children (not its zombies)."""
        out = []
        for child in psutil.Process().children():
            try:
                if "forkserver" in " ".join(child.cmdline()):
                    out += [w for w in child.children() if _alive(w)]
            except psutil.NoSuchProcess:
                continue
        return out

    seen: list[int] = []

    def interrupt() -> None:
        try:
            for _ in range(600):  # until both workers train
                time.sleep(0.1)
                if len(workers()) >= 2:
                    break
            seen.append(len(workers()))
        finally:  # whatever happened here, the run is interrupted
            os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Thread(target=interrupt, daemon=True)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            run_suite(suite, out=tmp_path / "out", workers=2, report=False)
    finally:
        timer.join()
        signal.signal(signal.SIGINT, previous)
    assert seen == [2]
    deadline = time.monotonic() + 10.0
    while workers() and time.monotonic() < deadline:
        time.sleep(0.2)
    assert workers() == []
    (folder,) = (tmp_path / "out" / "tiny").iterdir()
    assert not list(folder.glob("cells/*.json"))  # none finished
    work = folder / "work"  # the two queued cells never started
    assert not work.exists() or len(list(work.iterdir())) <= 2


def test_paper_table1_is_beside_its_counterparts_only(tmp_path: Path) -> None:
    """The paper's PID (not held to the acceleration limits) is beside the unlimited PID, not
    beside our limited one; its RL beside ours; nothing beside the methods it did not run."""
    from reftraj.bench.suite.reporting import _KIND

    def row(method: str, t: float) -> dict[str, Any]:
        return {"task": "bookshelf-1", "plant": "velocity", "method": method, "seed": 0,
                "reached_clean": True, "time_to_goal": t, "acceleration_ratio": 1.0,
                "reach_bound": 0.1, "reach_bound_acc": 0.2}  # fmt: skip

    methods = ("rrt-pid", "rrt-pid-unlimited", "rl", "rrt-ruckig-blend")
    text = _KIND["methods"]([row(m, 0.5) for m in methods], tmp_path)
    text = text[: text.index("## RL against the PID")]  # the velocity table alone
    paper = {line.split(" | ")[1]: line.split(" | ")[4] for line in text.splitlines()
             if line.startswith("| bookshelf-1 |")}  # fmt: skip
    assert paper == {"rrt-pid": "-", "rrt-pid-unlimited": "0.56", "rl": "0.34",
                     "rrt-ruckig-blend": "-"}  # fmt: skip


def test_bounds_in_the_table_survive_a_failed_first_seed(tmp_path: Path) -> None:
    """A failed run's row (no metrics, e.g. a planning error on seed 0) does not blank the
    task's obstacle-free bounds in the Table I summary."""
    from reftraj.bench.suite.reporting import _KIND

    failed = {"task": "bookshelf-1", "method": "rrt-pid", "seed": 0, "success": False}
    ok = {**failed, "seed": 1, "success": True, "reached_clean": True, "time_to_goal": 0.5,
          "time_to_rest": 0.9, "acceleration_ratio": 1.0, "rest_bound": 0.25,
          "reach_bound": 0.125, "reach_bound_acc": 0.375}  # fmt: skip
    rows = [{**r, "plant": plant} for plant in ("acceleration", "velocity") for r in (failed, ok)]
    text = _KIND["methods"](rows, tmp_path)
    lines = [line for line in text.splitlines() if line.startswith("| bookshelf-1 |")]
    assert len(lines) == 2
    assert lines[0].endswith("| 0.250 |")  # the rest bound (acceleration plant)
    assert lines[1].endswith("| 0.125 / 0.375 |")  # the reach bounds (velocity plant)


def test_rl_is_paired_with_the_pid_of_its_own_seed(tmp_path: Path) -> None:
    """Table I seed by seed: RL against the limited PID on the acceleration plant (time to
    rest, verified) and against the unlimited PID on the velocity plant (time to the goal
    radius, reached clean); a seed where only one of them counts is not a time comparison."""
    from reftraj.bench.suite.reporting import _KIND

    def row(method: str, plant: str, seed: int, t: float | None) -> dict[str, Any]:
        key, ok = ("time_to_rest", "success") if plant == "acceleration" else \
            ("time_to_goal", "reached_clean")  # fmt: skip
        return {"task": "bookshelf-1", "plant": plant, "method": method, "seed": seed,
                ok: t is not None, key: t}  # fmt: skip

    rows = [row("rl", "acceleration", 0, 0.3), row("rrt-pid", "acceleration", 0, 0.4),
            row("rl", "acceleration", 1, 0.5), row("rrt-pid", "acceleration", 1, 0.4),
            row("rl", "acceleration", 2, None), row("rrt-pid", "acceleration", 2, 0.4),
            row("rl", "acceleration", 3, 0.2),  # its PID cell has not finished: no pair
            row("rl", "velocity", 0, 0.2), row("rrt-pid", "velocity", 0, 0.1),
            row("rrt-pid-unlimited", "velocity", 0, 0.25)]  # fmt: skip
    text = _KIND["methods"](rows, tmp_path)
    paired = text[text.index("seed by seed") :]
    acc = [ln for ln in paired.splitlines() if ln.startswith("| bookshelf-1 | acceleration")]
    vel = [ln for ln in paired.splitlines() if ln.startswith("| bookshelf-1 | velocity")]
    # 3 pairs: faster on 0, slower on 1, only the PID on 2; median of 0.75 and 1.25
    assert acc == ["| bookshelf-1 | acceleration | rrt-pid | 3 | 1 | 1 | 0 / 1 | 1.00 |"]
    assert vel == ["| bookshelf-1 | velocity | rrt-pid-unlimited | 1 | 1 | 0 | 0 / 0 | 0.80 |"]


def test_left_to_do_names_the_unfinished_cells_by_group_task_and_seed() -> None:
    from reftraj.bench.suite.reporting import left_to_do

    keys = [
        f"method={m},plant=acceleration,seed={sd},task={t}"
        for m in ("pid", "rl")
        for t in ("bookshelf-1", "bookshelf-2")
        for sd in range(3)
    ]
    cells = [f"c{i}" for i in range(len(keys))]  # fmt: skip
    head = {"cells": cells, "keys": keys}
    done = {c for c, k in zip(cells, keys, strict=True) if "pid" in k or "seed=0" in k}
    done.add("c11")  # rl, bookshelf-2, seed 2
    assert left_to_do(head, done) == (
        "not finished yet (3 cells): method=rl, plant=acceleration: bookshelf-1 (seeds 1, 2), "
        "bookshelf-2 (seed 1)"
    )
    assert left_to_do(head, set(cells)) == ""
    # a grid without a task key (fig6's variants on one task would have one; perf has none)
    head = {"cells": ["a", "b"], "keys": ["measure=collision,seed=0", "measure=ruckig,seed=0"]}
    assert left_to_do(head, {"a"}) == "not finished yet (1 cell): measure=ruckig: seed 0"
    # a list value's commas stay in the value (table2's cases)
    head = {"cells": ["a"], "keys": ["case=[100,100,10],seed=0"]}
    assert left_to_do(head, set()) == "not finished yet (1 cell): case=[100,100,10]: seed 0"


def test_learning_speed_is_the_mean_return_and_the_first_verified_step(tmp_path: Path) -> None:
    """Per seed: the mean over its evaluations of the return without the reference terms, and
    the step of its first verified greedy evaluation; a seed that never verified is counted
    apart, not given a step."""
    from reftraj.bench.suite.reporting import _KIND

    def curve(seed: int, step: int, ret: float, verified: float) -> dict[str, Any]:
        return {"row": "curve", "task": "bookshelf-2", "variant": "full", "seed": seed,
                "step": step, "return_no_reference": ret, "eval_verified": verified}  # fmt: skip

    rows = [curve(0, 200, -300.0, 0.0), curve(0, 100, -500.0, 0.0), curve(0, 300, -100.0, 1.0),
            curve(1, 100, -600.0, 1.0), curve(1, 200, -200.0, 0.0),
            curve(2, 100, -700.0, 0.0), curve(2, 200, -500.0, 0.0)]  # fmt: skip
    text = _KIND["learning"](rows, tmp_path)
    (line,) = [ln for ln in text.splitlines() if ln.startswith("| bookshelf-2 | full |")]
    cols = line.split(" | ")
    # seed means -300, -400, -600: mean -433.3, median -400; firsts 300 and 100 (seed 2 none)
    assert cols[2] == "-433.3 ± 152.8 (median -400.0)"
    assert cols[3] == "2/3"
    assert cols[4] == "200 ± 141 (median 200) |"


def test_run_order_puts_motions_first_then_training_seed_by_seed() -> None:
    from reftraj.bench.suite.runner import run_order, trains

    cells = expand(load_suite("table1"))
    order = run_order(cells)
    assert sorted(c.id for c in order) == sorted(c.id for c in cells)
    flags = [trains(c) for c in order]
    first_training = flags.index(True)
    assert not any(flags[:first_training]) and all(flags[first_training:])
    assert any(c.params["method"] == "rl" for c in order[first_training:])
    seeds = [c.params["seed"] for c in order[first_training:]]
    assert seeds == sorted(seeds) and seeds[0] == 0 and seeds[-1] == 4
    # within a seed, the suite's order: every task's seed-0 training before any seed 1
    tasks0 = [c.params["task"] for c in order[first_training:] if c.params["seed"] == 0]
    assert len(set(tasks0)) == 13


def test_the_optimal_rows_say_how_many_seeds_were_optimized(tmp_path: Path) -> None:
    from reftraj.bench.suite.reporting import _methods

    def row(method: str, seed: int, t: float, **kw: Any) -> dict[str, Any]:
        base = {"task": "t", "plant": "acceleration", "method": method, "seed": seed}
        return {**base, "success": True, "time_to_rest": t, "rest_bound": 0.2, **kw}

    rows = [
        row("rrt-ruckig-blend", 0, 0.5),
        row("rrt-ruckig-blend", 1, 0.5),
        row("rrt-ruckig-blend", 2, 0.6),
        row("optimal", 0, 0.3, optimized=True),
        row("optimal", 1, 0.5),  # no record: its time is its start's, so not optimized
        row("optimal", 2, 0.4),  # no record, faster than its start: optimized
    ]
    text = _methods(rows, tmp_path)
    assert "| t | acceleration | optimal | 3/3 (optimized 2/3) |" in text
    rows[3]["optimized"] = False  # a record wins over the times
    assert "optimal | 3/3 (optimized 1/3) |" in _methods(rows, tmp_path)
    rows[3].update(optimized=True, time_to_rest=0.2, optimum_at_bound=True)
    assert "optimal | 3/3 (optimized 2/3, at the bound 1/3) |" in _methods(rows, tmp_path)
    rows[4].update(time_to_rest=0.2)  # no record: at its rest bound by the times
    assert "(optimized 3/3, at the bound 2/3) |" in _methods(rows, tmp_path)


def test_the_page_shows_a_full_run_before_a_quick_one(tmp_path: Path) -> None:
    from reftraj.bench.suite.results import newest_run

    def fake(name: str, quick: bool, done: int, cells: int = 2) -> Path:
        folder = tmp_path / "table1" / name
        (folder / "cells").mkdir(parents=True)
        head = {"format": "reftraj-bench", "config": {"quick": quick},
                "cells": [f"c{i}" for i in range(cells)]}  # fmt: skip
        (folder / "run.json").write_text(json.dumps(head))
        for i in range(done):
            (folder / "cells" / f"c{i}.json").write_text("{}")
        return folder

    assert newest_run(tmp_path, "table1") is None
    quick = fake("20260101T000000Z", True, 2)
    assert newest_run(tmp_path, "table1") == quick
    partial = fake("20250101T000000Z", False, 1)  # older, unfinished, but a full run
    assert newest_run(tmp_path, "table1") == partial
    finished = fake("20240101T000000Z", False, 2)  # a finished full run wins over it
    assert newest_run(tmp_path, "table1") == finished
    newer = fake("20240601T000000Z", False, 2)
    assert newest_run(tmp_path, "table1") == newer
