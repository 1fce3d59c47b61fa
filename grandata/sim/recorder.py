"""The recording sinks: frames copied out of LAMMPS, assembled, checked and written.

While LAMMPS runs the next ``output_every`` steps, the frames already copied out are
turned into frames indexed by particle (:class:`grandata.sim.layer.FrameAssembler`),
checked (:func:`check_frame`) and appended to a :class:`grandata.io.RunWriter`. Two sinks
do this beside the LAMMPS thread:

* :class:`ProcessSink` (the default): a writer **process**. The LAMMPS thread copies each
  frame straight into a slot of a shared-memory ring
  (:class:`~grandata.sim.frames.SlotLayout`: no allocation, no pickling) and posts it on a
  pipe; the process does everything else, on the other core, without ever taking the
  recording process's GIL. Measured (benchmarks/results/sim.md, medians of interleaved
  repeats): recording / bare LAMMPS 1.24 on the demo scene (220 atoms, 10 steps = 0.3 ms
  per frame) against 1.34 with a thread, 1.23 against 1.34 at paper size; the LAMMPS
  thread's own floor (a ``run`` command per frame and the copies) is ~1.2.
* :class:`ThreadSink`: a writer thread in the same process (``recorder="thread"``, and the
  fallback where a process cannot be started), with the same ring of slots in its own
  memory. It needs no second process, but its numpy calls hold the GIL that the LAMMPS
  thread needs between runs.

Both append frames strictly in order, stop at the first bad frame (everything before it is
appended), and re-raise its error in the recording thread. The writer process dies with
its parent: a ``SIGKILL`` of the recording process kills it too (Linux
``PR_SET_PDEATHSIG``, and a liveness check of the parent every half second elsewhere), so
that ``--resume`` never races an orphan writing part files; it ignores ``SIGINT`` (a
Ctrl-C in the terminal reaches the whole process group) and lets its parent decide what to
keep.
"""
from __future__ import annotations

import os
import sys
import time as _time
from typing import Any

import numpy as np

from grandata.sim.checks import (
    BATCH,
    MAX_STEP_DISPLACEMENT,
    NoWriterProcess,
    SimulationError,
    append_checked,
    check_frame,
    frames_ok,
    new_or_resumed_writer,
    warnings_postfix,
)
from grandata.sim.frames import Slot
from grandata.sim.process_sink import RING_BYTES, ProcessSink

__all__ = ["MAX_STEP_DISPLACEMENT", "SimulationError", "NoWriterProcess", "check_frame",
           "frames_ok", "ThreadSink", "ProcessSink", "open_sink", "RING_BYTES"]

#: Python thread switch interval (s) while a ThreadSink records (see ThreadSink)
SWITCH_INTERVAL = 2e-4


# ---------------------------------------------------------------------- thread sink
class ThreadSink:
    """Assemble, check and append frames in a background thread.

    The recording thread only runs LAMMPS and copies each state out into a ring of slots
    (:meth:`Layer.snapshot_into`); while LAMMPS runs the next frames (ctypes releases the
    GIL), this thread turns the copies into frames (a batch of :data:`BATCH` at once),
    checks them and appends them. Slots are handed over through a bounded queue, so memory
    stays flat. Python's thread
    switch interval is lowered to :data:`SWITCH_INTERVAL` while it runs (with the default
    5 ms the LAMMPS thread, back from a run, waits behind this thread's numpy calls:
    +20 % per step at paper scale).

    Parameters
    ----------
    layer
        The layer (snapshots come from it).
    writer_spec
        ``path`` (RUN.nc), ``max_contacts``, ``optional`` and either ``resume: True`` or
        ``kwargs`` (the :class:`grandata.io.RunWriter` keyword arguments).
    first
        Number of the first frame :meth:`put` will be given (the checkpoint restarted from).
    skip_below, dt, what, bar, maxsize
        Frames already on disk, time step, name of the run in messages, tqdm bar, frames
        in flight at most.
    """

    def __init__(self, layer: Any, writer_spec: dict[str, Any], first: int, skip_below: int,
                 dt: float, what: str, bar: Any, maxsize: int) -> None:
        import queue
        import threading

        self.layer, self.assembler = layer, layer.assembler
        self.writer = new_or_resumed_writer(writer_spec)
        self.skip_below, self.dt, self.what, self.bar = skip_below, dt, what, bar
        self.pending: list[tuple[int, Slot]] = []
        self.error: BaseException | None = None
        self.finalize_s = 0.0
        self.finalize_cpu = 0.0  # CPU seconds of this process spent merging the parts
        self.child_cpu = 0.0  # CPU seconds of another process spent recording
        batches = max(1, maxsize // BATCH)
        self.q: Any = queue.Queue(maxsize=batches)
        # a ring of slots, as a ProcessSink's but in this process: the frames pending, the
        # queued batches and the batch being written never exceed it, so a slot is reused
        # only once its frame is appended (put blocks on the full queue before that)
        layout = layer.slot_layout(writer_spec["max_contacts"],
                                   omega="omega" in (writer_spec.get("optional") or ()))
        ring = np.empty((batches + 2) * BATCH * layout.nbytes, dtype=np.uint8)
        self.slots = [layout.views(ring, k) for k in range((batches + 2) * BATCH)]
        self.produced = 0
        self._switch = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL)
        self.thread = threading.Thread(target=self._work, name="grandata-writer", daemon=True)
        self.thread.start()

    @property
    def frames_done(self) -> int:
        """Frames safe on disk (complete part files)."""
        return int(self.writer.frames_done)

    @property
    def parts(self) -> Any:
        return self.writer.parts

    def _work(self) -> None:
        while True:
            items = self.q.get()
            if items is None:
                return
            if self.error is not None:
                continue  # drain after an error, append nothing more
            try:
                raws = [(f, slot.raw()) for f, slot in items]
                n = append_checked(self.assembler, self.writer, raws, self.skip_below,
                                    self.dt, self.what)
                warnings_postfix(self.bar, getattr(self.writer, "n_warnings", 0))
                self.bar.update(n)
            except BaseException as exc:
                self.error = exc

    def put(self, f: int) -> None:
        """Copy the layer's current state out as frame ``f`` and queue it."""
        if self.error is not None:
            raise self.error
        slot = self.slots[self.produced % len(self.slots)]
        self.layer.snapshot_into(slot)
        self.produced += 1
        self.pending.append((f, slot))
        if len(self.pending) >= BATCH:
            self.q.put(self.pending)
            self.pending = []

    def _drain(self) -> None:
        if self.thread.is_alive():
            if self.pending:
                self.q.put(self.pending)
                self.pending = []
            self.q.put(None)
            self.thread.join()
        sys.setswitchinterval(self._switch)

    def close(self) -> None:
        """Append every queued frame, then finalize RUN.nc; re-raise the first error."""
        self._drain()
        if self.error is not None:
            self.writer.flush()
            raise self.error
        t0, c0 = _time.perf_counter(), _time.process_time()
        self.writer.close()
        self.finalize_s = _time.perf_counter() - t0
        self.finalize_cpu = _time.process_time() - c0

    def abort(self) -> None:
        """Append every frame copied out (up to a bad one), keep the parts; re-raise."""
        self._drain()
        self.writer.flush()
        if self.error is not None:
            raise self.error


def _shared_fd(nbytes: int) -> int:
    """File descriptor of ``nbytes`` of zeroed shared memory (memfd, else an unlinked file)."""
    fd = -1
    if hasattr(os, "memfd_create"):
        try:
            fd = os.memfd_create("grandata-ring", os.MFD_CLOEXEC)
        except OSError:  # pragma: no cover - kernel without memfd
            fd = -1
    if fd < 0:  # pragma: no cover - not Linux
        import tempfile

        folder = "/dev/shm" if os.path.isdir("/dev/shm") else None
        with tempfile.TemporaryFile(dir=folder) as fh:  # unlinked: freed with the last fd
            fd = os.dup(fh.fileno())
    os.ftruncate(fd, nbytes)
    return fd


def open_sink(kind: str, layer: Any, writer_spec: dict[str, Any], first: int, skip_below: int,
              dt: float, what: str, bar: Any, maxsize: int) -> ThreadSink | ProcessSink:
    """The sink ``kind`` (``"process"`` or ``"thread"``) for a recording.

    ``"process"`` falls back to ``"thread"`` with a warning if the writer process cannot be
    started here (no shared memory, no ``fork``); errors of the writer itself (e.g. the
    output exists) are raised either way.
    """
    args = (layer, writer_spec, first, skip_below, dt, what, bar, maxsize)
    if kind == "thread":
        return ThreadSink(*args)
    if kind != "process":
        raise ValueError(f"recorder: {kind!r}; choose 'process' or 'thread'")
    try:
        return ProcessSink(*args, shared_fd=_shared_fd)
    except NoWriterProcess as exc:  # pragma: no cover - platform without it
        import warnings

        warnings.warn(f"grandata.sim: no writer process here ({exc}); recording with a "
                      f"writer thread instead (slower on small scenes)", RuntimeWarning,
                      stacklevel=2)
        return ThreadSink(*args)
