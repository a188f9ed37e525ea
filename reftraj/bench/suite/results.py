"""``benchmarks/RESULTS.md``: the newest run of every suite, assembled into one page.

``reftraj bench results --out bench`` (or :func:`write_results`) takes, for each shipped suite,
a run folder under ``bench/<suite>/`` (:func:`newest_run`: a full run before a quick one, a
finished one before an unfinished one, then the newest),
writes its tables (:mod:`.reporting`; the plots of an unfinished run are drawn from its finished
cells first) under a heading that says whether it is a quick run or a full one, how many cells
finished (and which are left), the command, the commit, the machine and the date, copies its
plots to ``benchmarks/results/suites/`` and keeps the hand-written judgement of the paper's
claims (the part of the page from :data:`CLAIMS_MARK` on) as it was.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from reftraj._io import atomic_write_text
from reftraj.bench.suite.reporting import _KIND, continued_by, left_to_do, write_report
from reftraj.bench.suite.runner import _done_ids, _is_run, read_rows

__all__ = ["CLAIMS_MARK", "SUITE_ORDER", "newest_run", "write_results"]

#: The suites in the page's order.
SUITE_ORDER = ("table1", "fig3", "fig5", "fig6", "table2", "frontier", "perf")
#: The heading from which the page is written by hand (kept when the page is rewritten).
CLAIMS_MARK = "## The paper's claims"

_JUDGE = "to be judged on the full {} run"
_CLAIM_ROWS = (
    ("RL beats RRT + shortcut + PID on every task (Table I)", _JUDGE.format("table1"), ""),
    ("the reference (and its updates) speed learning up (Fig. 3)", _JUDGE.format("fig3"), ""),
    (
        "the policy's accelerations are much lower than the RRT + PID baseline's in all joints "
        "(Fig. 5)",
        _JUDGE.format("fig5"),
        "",
    ),
    ("curriculum and self-imitation are needed (Fig. 6)", _JUDGE.format("fig6"), ""),
    (
        "the policy generalizes to nearby goals (Table II)",
        _JUDGE.format("table2"),
        "test goals inside the nominal goal's success ball are counted apart",
    ),
    (
        "0.22 s on OpenComputer (Table I)",
        "not comparable here",
        "below this arm's velocity-only bound for the task, 0.333 s (`reftraj tasks`)",
    ),
)
_CLAIMS = (
    f"{CLAIMS_MARK}\n\nEach claim is judged on the full runs above: holds / fails / not "
    "comparable here, with why.\n\n| claim (the paper) | verdict | why |\n|---|---|---|\n"
    + "".join(f"| {a} | {b} | {c} |\n" for a, b, c in _CLAIM_ROWS)
)


def newest_run(root: Path, suite: str) -> Path | None:
    """The run of ``suite`` under ``root`` the page shows.

    A full run before a ``--quick`` one (a stopped full run holds results, a quick one checks
    the machinery), then a finished run before an unfinished one, then the newest.
    """
    base = root / suite
    if not base.is_dir():
        return None

    def rank(p: Path) -> tuple[bool, bool, str]:
        head = _is_run(p) or {}
        full = not (head.get("config") or {}).get("quick")
        finished = len(_done_ids(p)) == len(head.get("cells", []))
        return full, finished, p.name

    runs = [p for p in base.iterdir() if _is_run(p) is not None]
    return max(runs, key=rank) if runs else None


def write_results(root: str | Path, dest: str | Path) -> Path:
    """Assemble ``dest`` (RESULTS.md) from the newest run of each suite under ``root``."""
    root, dest = Path(root), Path(dest)
    plots = dest.parent / "results" / "suites"
    claims = _CLAIMS
    if dest.is_file():
        text = dest.read_text()
        if CLAIMS_MARK in text:
            claims = text[text.index(CLAIMS_MARK) :]
    parts = [
        "# Results\n",
        "Made by `reftraj bench SUITE` (docs/benchmarks.md) and assembled by `reftraj bench "
        "results`. A section marked **quick** holds the `--quick` run of its suite: tiny budgets "
        "that check the machinery, not results; the full runs replace them.\n",
    ]
    for suite in SUITE_ORDER:
        folder = newest_run(root, suite)
        if folder is None:
            parts.append(f"## {suite}\n\nNot run yet: `reftraj bench {suite}`.\n")
            continue
        head = json.loads((folder / "run.json").read_text())
        cfg = head["config"]
        done = _done_ids(folder)
        n_done, n_all = len(done), len(head.get("cells", []))
        label = "**quick**" if cfg.get("quick") else "full"
        state = "finished" if n_done == n_all else f"{n_done} of {n_all} cells finished"
        m = head.get("machine", {})
        if n_done and n_done < n_all:
            write_report(folder)  # a stopped run wrote no plots: draw them from what finished
        body = _KIND[cfg["kind"]](read_rows(folder), folder) if n_done else "No cell finished."
        for png in sorted(folder.glob("*.png")):
            plots.mkdir(parents=True, exist_ok=True)
            target = plots / f"{suite}-{png.name}"
            shutil.copyfile(png, target)
            body = body.replace(f"]({png.name})", f"](results/suites/{target.name})")
        body = body.replace("\n## ", "\n### ")
        if body.startswith("## "):
            body = "#" + body
        left = left_to_do(head, done)
        parts.append(
            f"## {suite}: {head.get('description', '')} ({label}, {state})\n\n"
            f"`{head.get('command')}` (commit {str(head.get('commit'))[:10]}"
            f"{', with local changes' if head.get('local_changes') else ''}, {head.get('date')})"
            f"{continued_by(head)}; "
            f"{m.get('cores')} cores ({m.get('processor')}).\n\n"
            + (f"{left[0].upper()}{left[1:]}.\n\n" if left else "")
            + f"{body}\n"
        )
    parts.append(claims)
    atomic_write_text(dest, "\n".join(parts))
    return dest
