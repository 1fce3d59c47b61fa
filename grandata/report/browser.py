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
from html.parser import HTMLParser
from pathlib import Path

__all__ = ["find_chromium", "check_report", "page_facts"]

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


class _Facts(HTMLParser):
    """Captions, table headers and header rows of a rendered page."""

    def __init__(self) -> None:
        super().__init__()
        self.captions: list[str] = []
        self.tables: list[dict] = []
        self._in: list[str] = []
        self._text: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append({"header_rows": 0, "headers": []})
        elif tag == "tr" and "thead" in self._in and self.tables:
            self.tables[-1]["header_rows"] += 1
        if tag in ("figcaption", "th"):
            self._text = []
        self._in.append(tag)

    def handle_endtag(self, tag):
        if tag == "figcaption":
            self.captions.append(" ".join("".join(self._text).split()))
        elif tag == "th" and "thead" in self._in and self.tables:
            self.tables[-1]["headers"].append(" ".join("".join(self._text).split()))
        while self._in and self._in.pop() != tag:
            pass

    def handle_data(self, data):
        self._text.append(data)


def page_facts(dom: str) -> dict:
    """``captions`` (figcaption texts) and ``tables`` (their header cells and number of
    header rows) of a page's DOM."""
    f = _Facts()
    f.feed(dom)
    return {"captions": f.captions, "tables": f.tables}


def check_report(html: str | os.PathLike, screenshot: str | os.PathLike | None = None, *,
                 timeout: float = 120.0, width: int = 1200, height: int = 4000) -> dict:
    """Load ``html`` in headless Chromium; return what it shows.

    Keys: ``total`` and ``loaded`` (figures; from the report's own on-load script,
    ``data-images-total`` and ``data-images-loaded`` on ``<body>``, read back from the DOM
    Chromium dumps), ``screenshot`` (path or None), ``dom`` (the rendered DOM) and, from
    it, ``captions`` and ``tables`` (:func:`page_facts`).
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
            "screenshot": str(shot) if shot else None, "dom": dom, **page_facts(dom)}
