"""A real headless browser for the tests that look at HTML pages (Debian's chromium).

:func:`chromium` finds the browser, installing Debian's ``chromium`` package with apt-get where
it is missing and the tests run as root (CI); otherwise it returns None with the reason, and
the tests skip saying so. Set ``REFTRAJ_NO_BROWSER_INSTALL=1`` to forbid the install.
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")


def _find() -> str | None:
    for name in NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


@functools.cache
def chromium() -> tuple[str | None, str]:
    """(path of the browser or None, why there is none)."""
    found = _find()
    if found:
        return found, ""
    if os.environ.get("REFTRAJ_NO_BROWSER_INSTALL"):
        return None, "no chromium and REFTRAJ_NO_BROWSER_INSTALL is set"
    if not hasattr(os, "geteuid") or os.geteuid() != 0 or shutil.which("apt-get") is None:
        return None, "no chromium, and it cannot be installed here (needs root and apt-get)"
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    log = []
    for cmd in (
        ["apt-get", "install", "-y", "-qq", "chromium"],
        ["apt-get", "update", "-qq"],
        ["apt-get", "install", "-y", "-qq", "chromium"],
    ):
        try:
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return None, f"installing chromium failed: {' '.join(cmd)}: {exc}"
        log.append(res.stderr[-300:])
        if cmd[1] == "install" and res.returncode == 0 and _find():
            return _find(), ""
    return None, "apt-get install chromium failed: " + " | ".join(log)


def screenshot(
    html: Path, out: Path, fragment: str = "", size: tuple[int, int] = (800, 600)
) -> np.ndarray:
    """Open ``html`` (a local file, no server) in headless chromium with software WebGL and
    return the screenshot as an (H, W, 3) uint8 array."""
    browser, why = chromium()
    if browser is None:  # pragma: no cover - the callers skip first
        raise RuntimeError(why)
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-dev-shm-usage",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--hide-scrollbars",
        "--mute-audio",
        f"--user-data-dir={out.parent / ('profile-' + out.stem)}",
        f"--window-size={size[0]},{size[1]}",
        "--virtual-time-budget=4000",
        f"--screenshot={out}",
        html.resolve().as_uri() + fragment,
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if not out.is_file():
        raise RuntimeError(
            f"chromium wrote no screenshot (rc {res.returncode}): {res.stderr[-2000:]}"
        )
    from PIL import Image

    return np.asarray(Image.open(out).convert("RGB"))
