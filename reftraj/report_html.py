"""A run folder's ``report.html``: its ``report.md`` as one standalone HTML page.

:func:`write_report_html` converts the markdown that :func:`reftraj.run.run_task` writes (its
headings, paragraphs, tables, inline code, links and images; no other markdown) and embeds
every image the report shows (``joint_profiles.png``, ``learning_curves.png``) as base64 PNG,
so the file stands alone. A link to an HTML file of the folder (``replay.html``, the 3-D replay)
is also shown in place, in an iframe: that file must stay beside ``report.html``.

The page needs no server, no network and no script of its own.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path as FsPath

from reftraj._io import atomic_write_text

__all__ = ["markdown_html", "write_report_html"]

_IMAGE = re.compile(r"^!\[(?P<alt>[^\]]*)\]\((?P<src>[^)\s]+)\)$")
_LINK = re.compile(r"\[(?P<text>[^\]]+)\]\((?P<href>[^)\s]+)\)")
_CODE = re.compile(r"`([^`]+)`")
_NUMBER = re.compile(r"^[-+]?\d[\d.,_ /x%e+-]*$")

_STYLE = """
body { font: 15px/1.5 system-ui, -apple-system, "Segoe UI", sans-serif; color: #1d2530;
       margin: 0 auto; padding: 1.5em 2em 4em; max-width: 1400px; }
h1 { font-size: 1.6em; margin: 0.2em 0 0.6em; }
h2 { font-size: 1.25em; margin: 1.6em 0 0.5em; padding-bottom: 0.2em;
     border-bottom: 1px solid #d6dbe1; }
p { margin: 0.5em 0; max-width: 75em; }
code { font: 0.9em ui-monospace, Menlo, Consolas, monospace; background: #eef1f4;
       padding: 0 0.25em; border-radius: 3px; }
.table { overflow-x: auto; }
table { border-collapse: collapse; font-size: 0.88em; margin: 0.6em 0; }
th, td { border: 1px solid #c3ccd6; padding: 0.25em 0.55em; vertical-align: top; }
td { white-space: nowrap; }
th { background: #eef1f4; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
td.failed { color: #9a2b1c; white-space: normal; }
tbody tr:nth-child(even) { background: #f8f9fb; }
figure { margin: 1em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #e3e7eb; }
figcaption { color: #56606b; font-size: 0.9em; }
iframe { width: 100%; height: 640px; border: 1px solid #d6dbe1; margin: 0.5em 0; }
.missing { color: #9a2b1c; }
"""


def _inline(text: str) -> str:
    """Escaped text with ``code`` and [links](href)."""
    out = html.escape(text, quote=False)
    out = _CODE.sub(lambda m: f"<code>{m.group(1)}</code>", out)
    return _LINK.sub(
        lambda m: f'<a href="{html.escape(m.group("href"))}">{m.group("text")}</a>', out
    )


def _cells(line: str) -> list[str]:
    inner = line.strip()
    inner = inner[1:] if inner.startswith("|") else inner
    inner = inner[:-1] if inner.endswith("|") else inner
    return [c.strip() for c in inner.split("|")]


def _table(lines: list[str]) -> str:
    """A markdown table (header, separator, rows).

    A row's trailing empty cells widen its last non-empty one (a failed method's message spans the
    columns it has no number for).
    """
    head = _cells(lines[0])
    rows = [_cells(line) for line in lines[2:]]
    parts = ['<div class="table"><table><thead><tr>']
    parts += [f"<th>{_inline(c)}</th>" for c in head]
    parts.append("</tr></thead><tbody>")
    for row in rows:
        row = row + [""] * (len(head) - len(row))
        while len(row) > 1 and row[-1] == "":
            row.pop()
        parts.append("<tr>")
        for i, cell in enumerate(row):
            span = len(head) - i if i == len(row) - 1 else 1
            cls = "num" if _NUMBER.match(cell) else "failed" if cell.startswith("failed") else ""
            attrs = (f' class="{cls}"' if cls else "") + (f' colspan="{span}"' if span > 1 else "")
            parts.append(f"<td{attrs}>{_inline(cell)}</td>")
        parts.append("</tr>")
    parts.append("</tbody></table></div>")
    return "".join(parts)


def _image(alt: str, src: str, folder: FsPath) -> str:
    """An image of the folder embedded as base64, or a note that it is missing.

    ``src`` is relative to ``folder``; ``.png``, ``.svg`` and ``.jpg`` files are embedded, any
    other suffix counts as missing. ``alt`` is the caption.
    """
    file = folder / src
    kinds = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg"}
    if not file.is_file() or file.suffix.lower() not in kinds:
        return f'<p class="missing">[{html.escape(alt)}: {html.escape(src)} is missing]</p>'
    data = base64.b64encode(file.read_bytes()).decode("ascii")
    return (
        f'<figure><img alt="{html.escape(alt)}" '
        f'src="data:{kinds[file.suffix.lower()]};base64,{data}">'
        f"<figcaption>{_inline(alt)}</figcaption></figure>"
    )


def _frames(paragraph: str, folder: FsPath) -> str:
    """Iframes of the folder's HTML files that the paragraph links to."""
    out = []
    for m in _LINK.finditer(paragraph):
        href = m.group("href")
        if href.endswith(".html") and "/" not in href and (folder / href).is_file():
            out.append(f'<iframe src="{html.escape(href)}" title="{html.escape(href)}"></iframe>')
    return "".join(out)


def markdown_html(text: str, folder: str | FsPath = ".") -> str:
    """The HTML body of a report's markdown.

    ``#``/``##`` headings, paragraphs, tables (``| a | b |`` rows, the second a separator), inline
    code, links, and images alone on a line (embedded from ``folder``); links to HTML files of
    ``folder`` also get an iframe.
    """
    folder = FsPath(folder)
    blocks: list[str] = []
    para: list[str] = []
    table: list[str] = []

    def flush() -> None:
        if para:
            joined = " ".join(para)
            blocks.append(f"<p>{_inline(joined)}</p>{_frames(joined, folder)}")
            para.clear()
        if table:
            blocks.append(_table(table))
            table.clear()

    for raw in text.splitlines():
        line = raw.rstrip()
        if line.startswith("|"):
            if para:
                flush()
            table.append(line)
            continue
        if table:
            flush()
        image = _IMAGE.match(line.strip())
        if not line.strip():
            flush()
        elif line.startswith("## "):
            flush()
            blocks.append(f"<h2>{_inline(line[3:])}</h2>")
        elif line.startswith("# "):
            flush()
            blocks.append(f"<h1>{_inline(line[2:])}</h1>")
        elif image:
            flush()
            blocks.append(_image(image.group("alt"), image.group("src"), folder))
        else:
            para.append(line.strip())
    flush()
    return "\n".join(blocks)


def write_report_html(run_dir: str | FsPath, path: str | FsPath | None = None) -> FsPath:
    """Write ``report.html`` of a run folder from its ``report.md`` (see the module docstring).

    Args:
        run_dir: the run folder (its ``report.md`` and the files it shows).
        path: where to write (default ``run_dir/report.html``; the iframe's file is looked up
            beside ``report.md`` and linked relative to it, so keep them together).

    Returns:
        The path written.
    """
    folder = FsPath(run_dir)
    text = (folder / "report.md").read_text(encoding="utf-8")
    first = next((line for line in text.splitlines() if line.startswith("# ")), "# reftraj run")
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{html.escape(first[2:])}</title>\n<style>{_STYLE}</style>\n</head>\n<body>\n"
        f"{markdown_html(text, folder)}\n</body>\n</html>\n"
    )
    out = FsPath(path) if path is not None else folder / "report.html"
    atomic_write_text(out, page)
    return out
