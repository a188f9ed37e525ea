"""Writing a benchmark's result files: stamped rows (``.jsonl``) and a markdown page (``.md``)."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

#: Where the committed result files live.
RESULTS = Path(__file__).resolve().parent / "results"


def write_results(
    name: str, tag: str, rows: Sequence[dict[str, Any]], stamp: dict[str, Any], md: list[str]
) -> Path:
    """Write ``results/<name>[_<tag>].jsonl`` (each row with ``stamp``) and ``.md``; print the page.

    Returns the files' common stem.
    """
    RESULTS.mkdir(parents=True, exist_ok=True)
    base = RESULTS / f"{name}{'_' + tag if tag else ''}"
    with base.with_suffix(".jsonl").open("w") as fh:
        for r in rows:
            fh.write(json.dumps({**r, **stamp}) + "\n")
    text = "\n".join([*md, ""])
    base.with_suffix(".md").write_text(text)
    print(text)
    return base
