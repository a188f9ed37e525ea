"""``reftraj run``'s report.html: the tables, the optimum line, the embedded plots and the
replay, standing alone, rendered in a real headless browser; and the report without the viz
extra."""

from __future__ import annotations

import importlib.util
import re
import shutil
import sys
from pathlib import Path

import _browser  # tests/_browser.py, beside this file
import numpy as np
import pytest
from _tiny_run import tiny_run  # tests/_tiny_run.py, beside this file

from reftraj.report_html import markdown_html, write_report_html
from reftraj.run import RunReport, _write_views

HAS_VIZ = all(importlib.util.find_spec(m) is not None for m in ("matplotlib", "meshcat"))
needs_viz = pytest.mark.skipif(not HAS_VIZ, reason="the viz extra (matplotlib, meshcat) is missing")


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, RunReport]:
    return tiny_run(tmp_path_factory)


@needs_viz
def test_report_html_stands_alone(run: tuple[Path, RunReport]) -> None:
    out, rep = run
    for name in ("report.html", "replay.html", "joint_profiles.png", "learning_curves.png"):
        assert (out / name).is_file(), name
    md = (out / "report.md").read_text()
    assert "## Plots and 3-D replay" in md and "![" in md
    assert "Shown: rrt-ruckig-stop, rrt-pid, optimal. Not shown: rl-full" in md
    assert "nan" not in md.split("## Executable")[0]  # no "time to rest nan s"
    page = (out / "report.html").read_text()
    assert page.count("<table>") == 2  # the executable table and the paper's
    tables = page.split("<table>")
    for r in rep.results:
        assert f"<td>{r.method}</td>" in tables[1]
    assert "<td>rrt-pid-unlimited</td>" in tables[2]
    assert re.search(r'<td class="failed" colspan="\d+">failed: ', tables[1])  # rl-full's row
    assert "<p>Against the optimum (" in page  # its own paragraph
    images = re.findall(r'<img alt="[^"]+" src="data:image/png;base64,([^"]+)"', page)
    assert len(images) == 2  # joint profiles and learning curves, embedded
    srcs = re.findall(r'(?:src|href)="([^"]+)"', page)
    local = {s for s in srcs if not s.startswith("data:")}
    assert local == {"replay.html"}  # the iframe and its link: the only file outside
    assert '<iframe src="replay.html"' in page


@needs_viz
def test_report_html_renders_in_a_headless_browser(
    run: tuple[Path, RunReport], tmp_path: Path
) -> None:
    browser, why = _browser.chromium()
    if browser is None:
        pytest.skip(f"no headless browser: {why}")
    out, _rep = run
    shot = _browser.screenshot(out / "report.html", tmp_path / "report.png", size=(1200, 2600))
    assert shot.shape == (2600, 1200, 3)
    rows = shot.reshape(-1, 3)
    assert len(np.unique(rows, axis=0)) > 500  # text, tables, plots, the 3-D view: not blank
    light = (shot.astype(int).sum(axis=2) > 700).mean()
    assert 0.3 < light < 0.95  # a page on a white background, with things on it
    # the tables are drawn: their horizontal borders (#c3ccd6) across the top of the page
    border = (np.abs(shot.astype(int) - (0xC3, 0xCC, 0xD6)).max(axis=2) <= 2).mean(axis=1)
    assert (border[:1300] > 0.5).sum() >= 10, "fewer table rows drawn than the report has"
    # the replay in its iframe draws the scene: the frame's area is not the page's white
    frame = shot[1300:1900, 100:1100]
    assert (frame.astype(int).sum(axis=2) < 600).mean() > 0.2


def test_report_without_the_viz_extra(
    run: tuple[Path, RunReport], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """matplotlib and meshcat missing: no plot, no replay, and the report says why."""
    out, rep = run
    copy = tmp_path / "run"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("*.png", "*.html"))
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import and find_spec: missing
    monkeypatch.setitem(sys.modules, "meshcat", None)
    lines = _write_views(copy, rep.results)
    text = "\n".join(lines)
    assert "the plots need matplotlib and the 3-D replay needs meshcat" in text
    assert "pip install 'reftraj[viz]'" in text and "reftraj replay" in text
    assert not list(copy.glob("*.png")) and not (copy / "replay.html").exists()
    page = markdown_html(text, copy)
    assert "<img" not in page and "<iframe" not in page and "Not drawn:" in page


def test_markdown_html_subset(tmp_path: Path) -> None:
    (tmp_path / "a.png").write_bytes(b"\x89PNG fake")
    (tmp_path / "r.html").write_text("<p>r</p>")
    md = (
        "# Title <x>\n\nline one\nline `two`\n\n| a | b | c |\n|---|---|---|\n"
        "| 1.5 | x | y |\n| failed: why | | |\n\n![cap](a.png)\n\n![gone](b.png)\n\n"
        "see [r.html](r.html) and [out](https://example.org/x.html)\n"
    )
    page = markdown_html(md, tmp_path)
    assert "<h1>Title &lt;x&gt;</h1>" in page
    assert "<p>line one line <code>two</code></p>" in page
    assert '<td class="num">1.5</td><td>x</td><td>y</td>' in page
    assert '<td class="failed" colspan="3">failed: why</td>' in page
    assert 'src="data:image/png;base64,iVBORyBmYWtl"' in page
    assert "b.png is missing" in page
    assert page.count("<iframe") == 1 and '<iframe src="r.html"' in page
    (tmp_path / "report.md").write_text(md)
    written = write_report_html(tmp_path)
    html = written.read_text()
    assert html.startswith("<!DOCTYPE html>") and "<title>Title &lt;x&gt;</title>" in html
