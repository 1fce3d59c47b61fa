"""Open a report in headless Chromium: screenshot it and count the figures that loaded.

Used by the tests and by ``grandata report --check``. Chromium is Debian's ``chromium``
package (``apt-get install chromium``); it is started with the flags this machine needs
(no sandbox as root, no GPU, no background networking, a fresh profile).
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

__all__ = ["find_chromium", "check_report"]

_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
          "--disable-background-networking", "--disable-component-update", "--disable-sync",
          "--hide-scrollbars", "--allow-file-access-from-files"]


def find_chromium() -> str | None:
    """Path of a Chromium executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "chrome"):
        exe = shutil.which(name)
        if exe:
            return exe
    return None


def check_report(html: str | os.PathLike, screenshot: str | os.PathLike | None = None, *,
                 timeout: float = 120.0, width: int = 1200, height: int = 4000) -> dict:
    """Load ``html`` in headless Chromium; return ``{"total": n, "loaded": k, "screenshot": p}``.

    The counts come from the report's own on-load script (``data-images-total`` and
    ``data-images-loaded`` on ``<body>``), read back from the DOM Chromium dumps.
    """
    exe = find_chromium()
    if exe is None:
        raise FileNotFoundError("Chromium not found (apt-get install chromium)")
    url = Path(html).resolve().as_uri()
    with tempfile.TemporaryDirectory() as profile:
        base = [exe, *_FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=10000"]
        dom = subprocess.run(base + ["--dump-dom", url], capture_output=True, text=True,
                             timeout=timeout).stdout
        shot = None
        if screenshot is not None:
            shot = Path(screenshot).resolve()
            subprocess.run(base + [f"--screenshot={shot}", f"--window-size={width},{height}",
                                   url], capture_output=True, timeout=timeout)
    total = re.search(r'data-images-total="(\d+)"', dom)
    loaded = re.search(r'data-images-loaded="(\d+)"', dom)
    if not total or not loaded:
        raise RuntimeError(f"{html}: the report's image check did not run in Chromium "
                           f"(DOM of {len(dom)} characters)")
    return {"total": int(total.group(1)), "loaded": int(loaded.group(1)),
            "screenshot": str(shot) if shot else None}
