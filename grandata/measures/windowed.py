"""The measures of a whole run computed into memory, window by window: :func:`evaluate`.

One dask graph over a long run lets dask read input chunks far ahead of the (slower)
kernels, so its memory grows with the run (917 / 1,110 / 1,318 MB at 10k / 25k / 50k
frames of the demo); :func:`evaluate` builds and computes one window of chunks at a time on
the scheduler asked for (:mod:`grandata.scheduler`), so its memory is that of a window.
"""
from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

import numpy as np
import xarray as xr
from dask.callbacks import Callback

from grandata.measures.core import build_measures, compute

__all__ = ["evaluate", "chunk_measures"]


class _WindowProgress(Callback):
    """A dask callback drawing one progress bar over all the windows of :func:`evaluate`."""

    def __init__(self, total_frames: int) -> None:
        super().__init__()
        from grandata.progress import tqdm

        self.bar = tqdm(total=total_frames, unit="frame", desc="measures", smoothing=0.1)
        self.base = 0
        self.frames = 0
        self.state: dict[str, Any] | None = None

    def window(self, done: int, frames: int) -> None:
        self.base, self.frames = done, frames

    def _start_state(self, dsk, state) -> None:
        self.state = state

    def _posttask(self, key, result, dsk, state, worker_id) -> None:
        ndone = len(state["finished"])
        ntotal = ndone + len(state["ready"]) + len(state["waiting"]) + len(state["running"])
        frac = ndone / ntotal if ntotal else 1.0
        self._advance(self.base + int(frac * self.frames))

    def _advance(self, n: int) -> None:
        n = min(n, self.bar.total)
        if n > self.bar.n:
            self.bar.update(n - self.bar.n)  # tqdm throttles the redraws

    def _finish(self, dsk, state, errored) -> None:
        if not errored:
            self._advance(self.base + self.frames)

    def close(self) -> None:
        self.bar.close()


def evaluate(
    ds: xr.Dataset,
    names: str | Iterable[str] | None = None,
    *,
    chunks: int | None = None,
    window_chunks: int | None = None,
    progress: bool = False,
    scheduler: Any = None,
    workers: int | None = None,
) -> xr.Dataset:
    """Compute the measures of a whole run into memory, with memory bounded by a window.

    The same values as ``compute(ds, names, chunks=chunks).load()``, but evaluated window
    by window: each window is ``window_chunks`` time chunks (plus the one frame pair
    measures need after it), built into its own small dask graph and computed on the
    scheduler before the next one is read. Peak memory therefore depends on the chunk and
    window sizes, not on the length of the run -- one big graph lets dask read input chunks
    far ahead of the (slower) kernels. The results weigh 8 bytes per frame and measure.
    On process pools and clusters (``"processes"``, ``"local"``, an address, a Client) each
    chunk is one task, :func:`chunk_measures`, that reads its frames from the file in the
    worker and returns only the measures, so that no frame data crosses processes; a window
    is then ``window_chunks`` such tasks in flight. The values do not depend on the
    scheduler: every chunk is computed by the same kernel call wherever it runs
    (tests/test_scheduler.py compares a LocalCluster with the synchronous scheduler).

    Parameters
    ----------
    ds, names, chunks
        As :func:`compute`.
    window_chunks : int, optional
        Time chunks per window (default: 3 per worker of the scheduler, at least 4).
    progress : bool, default False
        Draw one progress bar (tqdm) over the whole run (fed by a dask callback, or chunk
        by chunk on process pools and clusters).
    scheduler, workers
        Where the windows are computed (:func:`grandata.scheduler.use_scheduler`): None
        uses the current dask scheduler (``dask.config``; the threaded one unless set),
        else ``"threads"``, ``"synchronous"``, ``"processes"``, ``"local"``, an address
        ``"tcp://HOST:PORT"``, a :class:`dask.distributed.Client` or a
        :class:`~grandata.scheduler.Scheduler` in use. The run's file must be readable at
        the same path by every worker.

    Returns
    -------
    xarray.Dataset
        The measures dataset, numpy-backed, with the attributes of :func:`compute`.

    Raises
    ------
    As :func:`compute`; frame-level faults name the frame's position in ``ds``.
    """
    if scheduler is None and workers is None:
        return _evaluate(ds, names, chunks, window_chunks, progress, None)
    from grandata.scheduler import use_scheduler

    with use_scheduler(scheduler, workers) as sch:
        return _evaluate(ds, names, chunks, window_chunks, progress, sch)


def _evaluate(ds: xr.Dataset, names: str | Iterable[str] | None, chunks: int | None,
              window_chunks: int | None, progress: bool, sch: Any) -> xr.Dataset:
    """:func:`evaluate` on the scheduler ``sch`` (None: the current dask scheduler)."""
    import dask

    lazy = compute(ds, names, chunks=chunks)
    sel = tuple(lazy.data_vars)
    tchunks = lazy[sel[0]].data.chunks[0]
    if window_chunks is None:
        if sch is not None:
            workers = sch.workers
        else:
            workers = dask.config.get("num_workers", None) or os.cpu_count() or 1
        window_chunks = max(4, 3 * int(workers))
    if window_chunks < 1:
        raise ValueError(f"window_chunks must be >= 1, got {window_chunks}")
    nt = ds.sizes["time"]
    starts = np.concatenate([[0], np.cumsum(tchunks)])
    values = {n: np.empty(nt, np.float64) for n in sel}
    if progress:
        # compile the numba kernels (first run on a machine: tens of seconds) on two frames
        # before the bar starts, so that its rate and ETA are those of the computation
        from grandata.progress import ticker

        with ticker("measures: compiling the kernels (first run only)"):
            warm = compute(ds.isel(time=slice(0, min(2, nt))), sel)
            dask.compute(*[warm[n].data for n in sel], scheduler="synchronous")
    bar = _WindowProgress(nt) if progress else None
    tasks = sch is not None and sch.kind in ("processes", "distributed")
    try:
        for w in range(0, len(tchunks), window_chunks):
            a = int(starts[w])
            b = int(starts[min(w + window_chunks, len(tchunks))])
            if tasks:
                _window_as_tasks(ds, sel, starts, w, min(w + window_chunks, len(tchunks)),
                                 values, sch, bar)
                continue
            stop = min(b + 1, nt)  # one more frame for the pair measures at b - 1
            wchunks = tuple(int(c) for c in tchunks[w:w + window_chunks])
            if stop > b:
                wchunks = wchunks[:-1] + (wchunks[-1] + 1,)
            part = build_measures(ds.isel(time=slice(a, stop)), sel, wchunks, frame_offset=a)
            arrays = [part[n].data for n in sel]
            if bar is not None:
                bar.window(a, b - a)
                with bar:
                    res = dask.compute(*arrays)
            else:
                res = dask.compute(*arrays)
            for n, r in zip(sel, res):
                values[n][a:b] = r[: b - a]
    finally:
        if bar is not None:
            bar.close()
    out = lazy.copy()
    for n in sel:
        out[n] = xr.Variable(("time",), values[n], attrs=lazy[n].attrs)
    return out


def chunk_measures(job: tuple[xr.Dataset, tuple[str, ...], int, int]) -> list[np.ndarray]:
    """The measures ``sel`` of the frames ``[a, b)`` of a run, in the calling process.

    ``job = (part, sel, a, b)`` where ``part`` is the run's frames ``[a, b]`` (one more
    frame than the chunk, when there is one, for the pair measures at ``b - 1``). A task of
    :func:`evaluate` on process pools and clusters: the worker reads its chunk from the file
    itself and sends back only the measures (8 bytes per frame and measure), so no frame
    data moves between processes. The kernel call is the one of the threaded path
    (:func:`grandata.measures.core.run_block` on the same chunk), hence the same values.
    """
    import dask

    part, sel, a, b = job
    lazy = build_measures(part, sel, (part.sizes["time"],), frame_offset=a)
    res = dask.compute(*[lazy[n].data for n in sel], scheduler="synchronous")
    return [np.asarray(r[: b - a]) for r in res]


def _window_as_tasks(ds: xr.Dataset, sel: tuple[str, ...], starts: np.ndarray, w0: int,
                     w1: int, values: dict[str, np.ndarray], sch: Any, bar: Any) -> None:
    """Chunks ``w0 .. w1 - 1`` as :func:`chunk_measures` tasks on ``sch``; fill ``values``."""
    nt = ds.sizes["time"]
    jobs = []
    for k in range(w0, w1):
        a, b = int(starts[k]), int(starts[k + 1])
        jobs.append((ds.isel(time=slice(a, min(b + 1, nt))), sel, a, b))

    def done(i: int, res: list[np.ndarray]) -> None:
        if bar is not None:
            bar._advance(bar.bar.n + jobs[i][3] - jobs[i][2])

    results = sch.map(chunk_measures, jobs, on_done=done)
    for (_, _, a, b), res in zip(jobs, results):
        for n, r in zip(sel, res):
            values[n][a:b] = r
