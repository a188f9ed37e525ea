"""Run the tutorial scripts of ``docs/tutorials`` and render each as a markdown page.

Used by the docs build (``docs/hooks.py``) and by ``tests/test_tutorials.py``; imports nothing
outside the standard library, so the tests run it without mkdocs.

A tutorial runs as ``python docs/tutorials/NN_name.py`` in a fresh working folder, in quick mode
(``REFTRAJ_TUTORIAL_QUICK=1``: small budgets), with the worktree's ``reftraj`` first on the
path. Its standard output, its exit status and the figures it saves in its working folder
(``*.png``; ``*.html`` replays too) make a :class:`TutorialRun`. Runs are cached in a folder
(default ``build/docs-cache/tutorials``; ``REFTRAJ_DOCS_CACHE`` overrides it), keyed by the
script, the source of the ``reftraj`` package and the robot files, so a rebuild reruns only the
tutorials whose inputs changed.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS_DIR = ROOT / "docs" / "tutorials"
DEFAULT_CACHE = ROOT / "build" / "docs-cache" / "tutorials"
QUICK_ENV = "REFTRAJ_TUTORIAL_QUICK"
ARTIFACT_SUFFIXES = (".png", ".html")
TIMEOUT_S = 600


@dataclass
class TutorialRun:
    """One tutorial's run: what it printed and the files it saved.

    Attributes:
        script: the tutorial script.
        returncode: the script's exit status (0: it ran to the end).
        stdout: what it printed.
        stderr: what it wrote to standard error.
        seconds: wall time of the run [s] (of the run that filled the cache).
        artifacts: the figures and replays it saved, as paths in the cache folder.
        cached: True when this run came from the cache.
    """

    script: Path
    returncode: int
    stdout: str
    stderr: str
    seconds: float
    artifacts: list[Path] = field(default_factory=list)
    cached: bool = False

    def check(self) -> None:
        """Raise RuntimeError with the tail of the output when the script failed."""
        if self.returncode != 0:
            raise RuntimeError(
                f"tutorial {self.script.name} exited with {self.returncode}:\n"
                f"{self.stdout[-2000:]}\n{self.stderr[-4000:]}"
            )


def tutorials() -> list[Path]:
    """The tutorial scripts, in reading order (their file names start with a number)."""
    return sorted(TUTORIALS_DIR.glob("[0-9][0-9]_*.py"))


def cache_dir() -> Path:
    """The cache folder: ``REFTRAJ_DOCS_CACHE`` or ``build/docs-cache/tutorials``."""
    env = os.environ.get("REFTRAJ_DOCS_CACHE")
    return Path(env) if env else DEFAULT_CACHE


@functools.lru_cache(maxsize=1)
def _library_key() -> str:
    """A digest of the library, the robot files and the benchmark scripts (what every
    tutorial's output depends on besides its own script)."""
    h = hashlib.sha256(sys.version.encode())
    for top in ("reftraj", "robots", "benchmarks"):
        for p in sorted((ROOT / top).rglob("*")):
            if p.is_file() and "__pycache__" not in p.parts:
                h.update(str(p.relative_to(ROOT)).encode())
                h.update(p.read_bytes())
    return h.hexdigest()


def _inputs_key(script: Path) -> str:
    """A digest of everything a tutorial's output depends on in this repository."""
    h = hashlib.sha256(_library_key().encode())
    h.update(script.read_bytes())
    return h.hexdigest()[:20]


def run_tutorial(script: Path, cache: Path | None = None, *, quick: bool = True) -> TutorialRun:
    """Run one tutorial (or take its cached run) and return what it printed and saved.

    Args:
        script: a script of ``docs/tutorials``.
        cache: the cache folder; None: :func:`cache_dir`.
        quick: run in quick mode (``REFTRAJ_TUTORIAL_QUICK=1``), as the docs and the tests do.
    """
    script = Path(script).resolve()
    cache = Path(cache) if cache is not None else cache_dir()
    entry = cache / f"{script.stem}-{'quick' if quick else 'full'}-{_inputs_key(script)}"
    meta_path = entry / "run.json"
    if meta_path.is_file():
        meta = json.loads(meta_path.read_text(encoding="utf-8"))
        return TutorialRun(
            script,
            meta["returncode"],
            meta["stdout"],
            meta["stderr"],
            meta["seconds"],
            [entry / name for name in meta["artifacts"]],
            cached=True,
        )
    env = dict(os.environ)
    env.pop(QUICK_ENV, None)
    if quick:
        env[QUICK_ENV] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    env.setdefault("MPLBACKEND", "Agg")
    with tempfile.TemporaryDirectory(prefix=f"tutorial-{script.stem}-") as work:
        t0 = time.perf_counter()
        res = subprocess.run(
            [sys.executable, str(script)],
            cwd=work,
            env=env,
            capture_output=True,
            text=True,
            timeout=TIMEOUT_S,
        )
        seconds = time.perf_counter() - t0
        made = sorted(p for p in Path(work).rglob("*") if p.suffix in ARTIFACT_SUFFIXES)
        run = TutorialRun(script, res.returncode, res.stdout, res.stderr, seconds)
        if res.returncode != 0:
            return run  # failures are not cached
        tmp = Path(tempfile.mkdtemp(prefix=entry.name + ".", dir=_mkdir(cache)))
        names = []
        for p in made:
            name = str(p.relative_to(work)).replace(os.sep, "_")
            shutil.copy2(p, tmp / name)
            names.append(name)
        meta = {
            "returncode": res.returncode,
            "stdout": res.stdout,
            "stderr": res.stderr,
            "seconds": seconds,
            "artifacts": names,
        }
        (tmp / "run.json").write_text(json.dumps(meta), encoding="utf-8")
        try:
            tmp.rename(entry)  # atomic: a concurrent run of the same inputs keeps its own
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
    run.artifacts = [entry / name for name in names]
    return run


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    return path


def split_script(source: str) -> tuple[str, str, str]:
    """(title, introduction, code) of a tutorial script: its docstring's first line, the rest
    of the docstring, and the code after the docstring."""
    tree = ast.parse(source)
    doc = ast.get_docstring(tree) or ""
    first, _, rest = doc.partition("\n")
    title = first.strip().rstrip(".")
    body = source
    if tree.body and isinstance(tree.body[0], ast.Expr) and doc:
        end = tree.body[0].end_lineno or 0
        body = "\n".join(source.splitlines()[end:])
    return title, rest.strip(), body.strip("\n")


def render_markdown(run: TutorialRun) -> str:
    """The tutorial's page: title, introduction, the code, what it printed, the figures."""
    source = run.script.read_text(encoding="utf-8")
    title, intro, code = split_script(source)
    head, sep, tail = title.partition(":")
    heading = f"{head}: {tail.strip()}" if sep else title
    lines = [f"# {heading}", ""]
    if intro:
        lines += [intro, ""]
    lines += [
        f"[Download the script]({run.script.name}) and run it from the repository root with "
        f"`python docs/tutorials/{run.script.name}`. This page shows its output in quick mode "
        f"(`{QUICK_ENV}=1`, small budgets: the tests run it so), made when the site was built "
        f"(the run took {run.seconds:.1f} s).",
        "",
        "## The script",
        "",
        "```python",
        code,
        "```",
        "",
        "## What it prints",
        "",
        "```text",
        run.stdout.rstrip("\n") or "(nothing)",
        "```",
        "",
    ]
    pngs = [p for p in run.artifacts if p.suffix == ".png"]
    htmls = [p for p in run.artifacts if p.suffix == ".html"]
    if pngs or htmls:
        lines += ["## What it saves", ""]
        for p in pngs:
            lines += [f"![{p.name}]({artifact_name(run, p)})", "", f"*{p.name}*", ""]
        for p in htmls:
            name = artifact_name(run, p)
            lines += [
                f'<iframe src="{name}" title="{p.name}" width="100%" height="520" '
                'loading="lazy"></iframe>',
                "",
                f"[Open {p.name}]({name}) on its own (a standalone page: it opens offline in any "
                "browser).",
                "",
            ]
    return "\n".join(lines)


def artifact_name(run: TutorialRun, path: Path) -> str:
    """The file name of an artifact in the site, beside the tutorial's page."""
    return f"{run.script.stem}_{path.name}"
