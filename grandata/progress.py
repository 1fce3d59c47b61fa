"""Progress bars of every stage: one factory, widgets in Jupyter only when they can draw.

``tqdm.auto`` picks the notebook (widget) bar inside Jupyter, and warns "IProgress not
found" there when ipywidgets is missing; :func:`tqdm` picks the widget bar only when
ipywidgets is importable and falls back to the text bar otherwise, silently. Bars that
wait on something without a known total (a merge, a compilation) use :func:`ticker`, which
shows the elapsed time live instead of a stalled count or an invented ETA.

As command-line tools do, a text bar is drawn only on a terminal: when its stream (stderr)
is not one (a pipe, a log file, a batch job's output) it is off, and ``TQDM_DISABLE=1``
(tqdm's own switch) turns every bar off, in Jupyter too.
"""
from __future__ import annotations

import os
import sys
import threading
from contextlib import contextmanager
from typing import Any
from collections.abc import Iterator

__all__ = ["tqdm", "ticker"]


def _in_notebook() -> bool:
    try:
        from IPython import get_ipython  # noqa: PLC0415

        shell = get_ipython()
    except ImportError:
        return False
    return shell is not None and shell.__class__.__name__ == "ZMQInteractiveShell"


def _disabled(kwargs: dict[str, Any], notebook: bool) -> bool:
    """Off when asked, when ``TQDM_DISABLE`` says so, or (text bars) off a terminal."""
    if kwargs.get("disable"):
        return True
    if os.environ.get("TQDM_DISABLE", "").strip().lower() not in ("", "0", "false", "no"):
        return True
    if notebook:
        return False
    stream = kwargs.get("file") or sys.stderr
    try:
        return not stream.isatty()
    except (AttributeError, ValueError):  # a closed or unusual stream
        return True


def tqdm(*args: Any, **kwargs: Any) -> Any:
    """A tqdm bar: the notebook widget where it can be drawn, else the text bar (drawn on
    a terminal only; ``TQDM_DISABLE`` honoured)."""
    notebook = _in_notebook()
    kwargs["disable"] = _disabled(kwargs, notebook)
    if notebook:
        try:
            import ipywidgets  # noqa: F401, PLC0415

            from tqdm.notebook import tqdm as bar  # noqa: PLC0415

            return bar(*args, **kwargs)
        except ImportError:
            pass
    from tqdm.std import tqdm as bar  # noqa: PLC0415

    return bar(*args, **kwargs)


@contextmanager
def ticker(desc: str, *, enabled: bool = True, interval: float = 0.5) -> Iterator[Any]:
    """A live "DESC [elapsed]" line while the block runs (no count, no ETA)."""
    bar = tqdm(total=None, desc=desc, bar_format="{desc} [{elapsed}]", disable=not enabled)
    stop = threading.Event()

    def tick() -> None:
        while not stop.wait(interval):
            bar.refresh()

    th = threading.Thread(target=tick, daemon=True)
    if enabled:
        th.start()
    try:
        yield bar
    finally:
        stop.set()
        if enabled:
            th.join()
        bar.close()
