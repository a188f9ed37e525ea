"""The documentation site builds with warnings as errors, and its code runs.

The site build needs the ``docs`` extra (mkdocs, mkdocs-material, mkdocstrings[python]; the
``dev`` extra holds them, so CI runs it); without it that test is skipped with the reason. The
code blocks of the hand-written pages run in any case.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import reftraj

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"

#: The subpackages with an API page (docs/api/<name>.md); reftraj itself is docs/api/index.md.
API_PAGES = ("bench", "env", "learners", "optimize", "plants", "verify", "viz")


def _missing_docs_packages() -> list[str]:
    need = {"mkdocs": "mkdocs", "material": "mkdocs-material", "mkdocstrings": "mkdocstrings"}
    need["mkdocstrings_handlers.python"] = "mkdocstrings[python]"
    missing = []
    for module, dist in need.items():
        try:
            found = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            found = False
        if not found:
            missing.append(dist)
    return missing


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The site, built once with ``mkdocs build --strict`` (tutorial runs shared with
    tests/test_tutorials.py through this session's cache)."""
    missing = _missing_docs_packages()
    if missing:
        pytest.skip(f"the docs build needs {', '.join(missing)} (pip install -e '.[docs]')")
    out = tmp_path_factory.mktemp("site")
    env = dict(
        os.environ,
        REFTRAJ_DOCS_CACHE=str(tmp_path_factory.getbasetemp() / "tutorial-cache"),
        NO_MKDOCS_2_WARNING="1",
    )
    cmd = [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml")]
    res = subprocess.run(
        [*cmd, "-d", str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600
    )
    assert res.returncode == 0, f"mkdocs build --strict failed:\n{res.stdout}\n{res.stderr}"
    return out


def _ids(html: Path) -> set[str]:
    return set(re.findall(r'id="(reftraj[\w.]*)"', html.read_text(encoding="utf-8")))


def test_api_pages_document_every_public_name(site: Path) -> None:
    ids = set().union(*(_ids(p) for p in (site / "api").glob("*.html")))
    # a function that shares its module's name (reftraj.verify, reftraj.learners.train) is
    # documented under its module: reftraj.verify.verify
    missing = [
        n for n in reftraj.__all__ if f"reftraj.{n}" not in ids and f"reftraj.{n}.{n}" not in ids
    ]
    assert not missing, f"docs/api/index.md does not document reftraj.{missing}"
    for sub in API_PAGES:
        module = importlib.import_module(f"reftraj.{sub}")
        page = _ids(site / "api" / f"{sub}.html")
        pre = f"reftraj.{sub}."
        missing = [n for n in module.__all__ if pre + n not in page and f"{pre}{n}.{n}" not in page]
        assert not missing, f"docs/api/{sub}.md does not document {pre}{missing}"


def test_site_has_every_page_and_tutorial(site: Path) -> None:
    for page in ("index", "getting-started", "concepts", "architecture", "visualization"):
        assert (site / f"{page}.html").is_file(), page
    tutorials = sorted((DOCS / "tutorials").glob("[0-9][0-9]_*.py"))
    assert len(tutorials) >= 8
    for script in tutorials:
        html = (site / "tutorials" / f"{script.stem}.html").read_text(encoding="utf-8")
        assert "What it prints" in html, script.name
    viz = (site / "tutorials" / "07_visualize.html").read_text(encoding="utf-8")
    for name in ("joint_profiles.png", "learning_curves.png", "frontier.png", "replay.html"):
        assert f'"07_visualize_{name}"' in viz, name
        assert (site / "tutorials" / f"07_visualize_{name}").stat().st_size > 1000, name


def test_site_fetches_nothing_from_the_network(site: Path) -> None:
    """It reads offline: no web fonts, no CDN scripts or styles."""
    for page in (site / "index.html", site / "api" / "index.html"):
        html = page.read_text(encoding="utf-8")
        assert "fonts.googleapis.com" not in html and "fonts.gstatic.com" not in html
        remote = re.findall(r'<(?:script|link)[^>]+(?:src|href)="(https?://[^"]+)"', html)
        assert not remote, remote


@pytest.mark.parametrize("page", ["concepts.md", "getting-started.md", "index.md"])
def test_page_code_runs(page: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The python blocks of a page run, in order, in one namespace (as a reader pastes them)."""
    monkeypatch.chdir(tmp_path)
    text = (DOCS / page).read_text(encoding="utf-8")
    blocks = re.findall(r"^```python\n(.*?)^```", text, flags=re.S | re.M)
    assert blocks, page
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for k, block in enumerate(blocks):
        exec(compile(block, f"{page} block {k + 1}", "exec"), namespace)
