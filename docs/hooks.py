"""mkdocs hook: run the tutorials and add their rendered pages to the site.

For every ``docs/tutorials/NN_name.py`` the build gets ``tutorials/NN_name.md`` (the script,
what it printed in quick mode, the figures it saved) and the files it saved beside it; and
``tutorials/index.md`` lists them. A tutorial that fails fails the build. Runs are cached (see
``docs/_tutorials.py``), so a rebuild with unchanged code takes seconds.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from mkdocs.exceptions import PluginError
from mkdocs.structure.files import File, Files

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _tutorials as tut  # docs/_tutorials.py, beside this file


def on_pre_build(config: Any) -> None:
    tut._library_key.cache_clear()  # mkdocs serve: pick up edits of the library


def on_files(files: Files, config: Any) -> Files:
    rows = []
    for script in tut.tutorials():
        run = tut.run_tutorial(script)
        try:
            run.check()
        except RuntimeError as exc:
            raise PluginError(str(exc)) from exc
        stem = script.stem
        files.append(
            File.generated(config, f"tutorials/{stem}.md", content=tut.render_markdown(run))
        )
        for art in run.artifacts:
            files.append(
                File.generated(
                    config,
                    f"tutorials/{tut.artifact_name(run, art)}",
                    content=art.read_bytes(),
                )
            )
        title = tut.split_script(script.read_text(encoding="utf-8"))[0].partition(":")[2].strip()
        rows.append(f"| {stem[:2]} | [{title[:1].upper() + title[1:]}]({stem}.md) |")
    index = "\n".join(
        [
            "# Tutorials",
            "",
            "Each tutorial is a script under `docs/tutorials/`: read it here with what it prints",
            "and the figures it saves, or run it yourself from the repository root "
            "(`python docs/tutorials/01_core.py`). The tests run every tutorial in quick mode "
            "(`REFTRAJ_TUTORIAL_QUICK=1`: small training budgets) and check what it prints; "
            "the pages here show that quick run.",
            "",
            "| | tutorial |",
            "|---|---|",
            *rows,
            "",
        ]
    )
    files.append(File.generated(config, "tutorials/index.md", content=index))
    return files
