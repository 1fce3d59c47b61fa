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

import ctypes
import math
import os
import signal
import sys
import time as _time
import traceback
from dataclasses import dataclass
from typing import Any

import numpy as np

from grandata.sim.frames import Frame, FrameAssembler, RawFrame, Slot

__all__ = ["MAX_STEP_DISPLACEMENT", "SimulationError", "NoWriterProcess", "check_frame",
           "frames_ok", "ThreadSink", "ProcessSink", "open_sink", "RING_BYTES"]

#: a particle faster than this many d per time step means the integration exploded
MAX_STEP_DISPLACEMENT = 0.1
#: Python thread switch interval (s) while a ThreadSink records (see ThreadSink)
SWITCH_INTERVAL = 2e-4
#: upper bound of the shared-memory ring of a ProcessSink (bytes); at least 16 slots
RING_BYTES = 64 * 2**20
#: frames assembled and checked together by a sink (one vectorized pass)
BATCH = 16
#: most slots in a ProcessSink's ring
MAX_SLOTS = 4096


class SimulationError(RuntimeError):
    """The simulation stopped: the message says why and at which step."""


class NoWriterProcess(RuntimeError):
    """A writer process cannot be started here (no shared memory or semaphores)."""


# ---------------------------------------------------------------------- checks
def check_frame(fr: Frame, dt: float, what: str) -> None:
    """Raise SimulationError if a frame has a non-finite value or a particle too fast.

    Works on the extracted arrays only (no LAMMPS call), so it runs in the sink. One fused
    sum detects any NaN/inf; only then are the arrays scanned to name the culprit.
    """
    s2 = fr.vx * fr.vx + fr.vy * fr.vy
    vmax2 = float(s2.max())
    total = (vmax2 + float(fr.x.sum()) + float(fr.y.sum()) + float(fr.fn.sum())
             + float(fr.ft.sum()) + fr.wall_x + fr.wall_y)
    if not math.isfinite(total):
        for name in ("x", "y", "vx", "vy", "fn", "ft"):
            arr = np.asarray(getattr(fr, name))
            if not np.all(np.isfinite(arr)):
                bad = int(np.flatnonzero(~np.isfinite(arr))[0])
                raise SimulationError(f"{what}: non-finite {name} (entry {bad}) at step "
                                      f"{fr.step} (t = {fr.step * dt:g} tau_c)")
        raise SimulationError(f"{what}: non-finite top-wall position at step {fr.step}")
    vmax = math.sqrt(vmax2)
    if vmax * dt > MAX_STEP_DISPLACEMENT:
        raise SimulationError(
            f"{what}: exploding kinetic energy at step {fr.step} (t = {fr.step * dt:g} "
            f"tau_c): a particle moves {vmax * dt:.3g} d per step (speed {vmax:.3g} d/tau_c, "
            f"limit {MAX_STEP_DISPLACEMENT} d per step); lower dt or check the scene")


def frames_ok(frames: list[Frame], blocks: dict[str, np.ndarray], dt: float) -> bool:
    """True if every frame passes :func:`check_frame` (one vectorized test for them all).

    ``frames, blocks`` as returned by :meth:`FrameAssembler.assemble_many`. False means that
    at least one frame may fail: :func:`check_frame` then decides, frame by frame. A finite
    sum of every value :func:`check_frame` checks implies that each of them is finite.
    """
    if not frames:
        return True
    vx, vy = blocks["vx"], blocks["vy"]
    vmax2 = float((vx * vx + vy * vy).max())
    total = (vmax2 + float(blocks["x"].sum()) + float(blocks["y"].sum())
             + float(blocks["wall_x"].sum()) + float(blocks["wall_y"].sum())
             + float(np.concatenate([fr.fn for fr in frames]).sum())
             + float(np.concatenate([fr.ft for fr in frames]).sum()))
    if not math.isfinite(total):
        return False
    return math.sqrt(vmax2) * dt <= MAX_STEP_DISPLACEMENT


def _append_checked(assembler: FrameAssembler, writer: Any, items: list[tuple[int, RawFrame]],
                    skip_below: int, dt: float, what: str) -> int:
    """Assemble, check and append a batch of frames in order; return how many were appended.

    One vectorized check of the batch; if it flags anything, every frame is checked on its
    own, so the frames before a bad one are still appended before its error is raised.
    Frames numbered below ``skip_below`` (re-simulated after a resume: already on disk) are
    checked but not appended.
    """
    frs, blocks = assembler.assemble_many([raw for _, raw in items])
    ok = frames_ok(frs, blocks, dt)
    timed = bool(getattr(writer, "timed", False))  # a live writer measures its latency
    n = 0
    for (f, _), fr in zip(items, frs):
        if not ok:
            check_frame(fr, dt, what)
        if f < skip_below:
            continue
        writer.append(time=fr.step * dt, x=fr.x, y=fr.y, wall_x=fr.wall_x, wall_y=fr.wall_y,
                      wall_vx=fr.wall_vx, wall_vy=fr.wall_vy, spring_x=fr.spring_x,
                      contact_i=fr.contact_i, contact_j=fr.contact_j, fn=fr.fn, ft=fr.ft,
                      vx=fr.vx, vy=fr.vy, omega=fr.omega,
                      **({"extracted": fr.extracted} if timed else {}))
        n += 1
    return n


def _new_or_resumed_writer(spec: dict[str, Any]) -> Any:
    from grandata.io import RunWriter  # noqa: PLC0415 - lazy: imports netCDF4

    if spec.get("live") is not None:
        # a live run: the writer analyses every frame too. The live configuration (an
        # object of a higher layer, grandata.live) opens its own writer, so this module
        # needs no import of it
        return spec["live"].open_writer(spec)
    if spec.get("resume"):
        return RunWriter.resume(spec["path"])
    return RunWriter(**spec["kwargs"])


def _warnings_postfix(bar: Any, n: int) -> None:
    """Show a live run's warning count on the progress bar (nothing for a plain run)."""
    if n and getattr(bar, "_grandata_warnings", 0) != n:
        bar._grandata_warnings = n
        bar.set_postfix_str(f"{n} warning{'s' if n != 1 else ''}", refresh=False)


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
        import queue  # noqa: PLC0415
        import threading  # noqa: PLC0415

        self.layer, self.assembler = layer, layer.assembler
        self.writer = _new_or_resumed_writer(writer_spec)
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
                n = _append_checked(self.assembler, self.writer, raws, self.skip_below,
                                    self.dt, self.what)
                _warnings_postfix(self.bar, getattr(self.writer, "n_warnings", 0))
                self.bar.update(n)
            except BaseException as exc:  # noqa: BLE001 - re-raised in the main thread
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


# ---------------------------------------------------------------------- process sink
# control words at the start of the shared memory (int64), then the ring of slots
_APPENDED, _DONE, _ERROR, _WARNINGS = range(4)
_CTRL_BYTES = 64
#: bytes on the pipe to the writer process: a frame posted, close, abort
_FRAME, _CLOSE, _ABORT = b"f", b"c", b"a"


def _shared_fd(nbytes: int) -> int:
    """File descriptor of ``nbytes`` of zeroed shared memory (memfd, else an unlinked file)."""
    fd = -1
    if hasattr(os, "memfd_create"):
        try:
            fd = os.memfd_create("grandata-ring", os.MFD_CLOEXEC)
        except OSError:  # pragma: no cover - kernel without memfd
            fd = -1
    if fd < 0:  # pragma: no cover - not Linux
        import tempfile  # noqa: PLC0415

        folder = "/dev/shm" if os.path.isdir("/dev/shm") else None
        with tempfile.TemporaryFile(dir=folder) as fh:  # unlinked: freed with the last fd
            fd = os.dup(fh.fileno())
    os.ftruncate(fd, nbytes)
    return fd


class ProcessSink:
    """Assemble, check and append frames in a writer process (see the module's notes).

    Same parameters and methods as :class:`ThreadSink`. The process is a fresh Python
    (``python -c``, in its own session, so a Ctrl-C in the terminal reaches only the
    recording process, which then decides what to keep); it creates (or resumes) the
    :class:`grandata.io.RunWriter` from ``writer_spec`` itself. Frames travel through a
    ring of slots in shared memory (a ``memfd``); one byte per frame on a pipe posts a
    slot (written in batches of :data:`BATCH`), one byte back frees it, so the LAMMPS
    thread waits only if the ring is full. The recording does not wait for the process to start (~0.2 s of
    imports): the ring holds the first frames meanwhile. ``frames_done`` and the error
    flag are read from the shared memory; errors themselves come back pickled on a third
    pipe.
    """

    def __init__(self, layer: Any, writer_spec: dict[str, Any], first: int, skip_below: int,
                 dt: float, what: str, bar: Any, maxsize: int) -> None:
        import mmap  # noqa: PLC0415
        import pickle  # noqa: PLC0415
        import subprocess  # noqa: PLC0415
        from multiprocessing.connection import Connection  # noqa: PLC0415
        from pathlib import Path  # noqa: PLC0415

        from grandata.io import parts_dir  # noqa: PLC0415

        self.layer, self.bar, self.first = layer, bar, int(first)
        self._parts = parts_dir(writer_spec["path"])
        omega = "omega" in (writer_spec.get("optional") or ())
        self.layout = layer.slot_layout(writer_spec["max_contacts"], omega=omega)
        # at most MAX_SLOTS: every slot in flight is a byte in a pipe (64 KiB on Linux)
        self.nslots = int(max(BATCH, min(maxsize, RING_BYTES // self.layout.nbytes,
                                         MAX_SLOTS)))
        self.produced = 0
        self._unposted = 0
        self.credit = self.nslots
        self.finalize_s = 0.0
        self.finalize_cpu = 0.0  # the merge runs in the writer process
        self.child_cpu = 0.0  # CPU seconds of the writer process, up to the merge
        self._reported = 0
        self._ended = True  # until the process runs
        fds: list[int] = []  # the process's ends (closed here once it has them)
        ours: list[int] = []  # this process's ends
        try:
            nbytes = _CTRL_BYTES + self.nslots * self.layout.nbytes
            shm = _shared_fd(nbytes)
            fds.append(shm)
            self._mm = mmap.mmap(shm, nbytes)
            post_r, self._post = os.pipe()
            fds.append(post_r)
            ours.append(self._post)
            self._freed, free_w = os.pipe()
            fds.append(free_w)
            ours.append(self._freed)
            msg_r, msg_w = os.pipe()
            fds.append(msg_w)
            ours.append(msg_r)
            init = pickle.dumps({
                "parent": os.getpid(), "shm": shm, "nbytes": nbytes, "post": post_r,
                "free": free_w, "msg": msg_w, "layout": self.layout, "nslots": self.nslots,
                "writer_spec": writer_spec, "assembler": layer.assembler, "first": first,
                "skip_below": skip_below, "dt": dt, "what": what})
            # the process imports this grandata, whatever sys.path the caller has set up
            root = str(Path(__file__).resolve().parents[2])
            env = dict(os.environ)
            env["PYTHONPATH"] = os.pathsep.join([root] + [p for p in [env.get("PYTHONPATH")]
                                                          if p])
            self.proc = subprocess.Popen(
                [sys.executable, "-c", "from grandata.sim.recorder import _writer_process; "
                                       "_writer_process()"],
                stdin=subprocess.PIPE, pass_fds=tuple(fds), env=env, start_new_session=True)
        except (OSError, ValueError) as exc:  # no memfd/mmap/pipes, or no pass_fds (Windows)
            for fd in fds + ours:
                os.close(fd)
            raise NoWriterProcess(str(exc)) from exc
        for fd in fds:
            os.close(fd)  # the process holds its own copies
        self._ended = False
        self._msgs = Connection(msg_r, writable=False)
        self.proc.stdin.write(init)
        self.proc.stdin.close()
        buf = np.frombuffer(self._mm, dtype=np.uint8)
        self.ctrl = buf[:_CTRL_BYTES].view(np.int64)
        ring = buf[_CTRL_BYTES:]
        self.slots = [self.layout.views(ring, k) for k in range(self.nslots)]

    # ---------------------------------------------------------------- parent side
    @property
    def frames_done(self) -> int:
        """Frames safe on disk (complete part files), as the writer process last said."""
        return int(self.ctrl[_DONE])

    @property
    def parts(self) -> Any:
        return self._parts

    def _reply(self) -> tuple[Any, ...]:
        """The writer process's next message; raise its error, or if it died."""
        while True:
            if self._msgs.poll(0.25):
                try:
                    msg = self._msgs.recv()
                    break
                except EOFError:  # its end of the pipe closed: it is gone
                    self._died()
            if self.proc.poll() is not None and not self._msgs.poll(0):
                self._died()
        if msg[0] == "error":
            raise msg[1]
        return msg

    def _died(self) -> None:
        try:
            code = self.proc.wait(timeout=5)
        except Exception:  # noqa: BLE001 - still there: make sure it is not
            self.proc.kill()
            code = self.proc.wait()
        self._ended = True  # nobody left to talk to
        raise RuntimeError(f"the writer process died (exit code {code}) without saying why; "
                           f"the {self.frames_done} frames on disk are kept in {self._parts} "
                           f"(continue with --resume)")

    def _raise_child_error(self) -> None:
        msg = self._reply()
        raise RuntimeError(f"writer process: unexpected message {msg!r}")  # pragma: no cover

    def _wait_credit(self) -> None:
        """Block until the writer process frees at least one slot."""
        import select  # noqa: PLC0415

        while True:
            if self.ctrl[_ERROR]:
                self._raise_child_error()
            ready, _, _ = select.select([self._freed], [], [], 0.5)
            if ready:
                got = os.read(self._freed, 65536)
                if got:
                    self.credit += len(got)
                    return
            if self.proc.poll() is not None:
                self._raise_child_error()

    def put(self, f: int) -> None:
        """Copy the layer's current state into the next slot (frame ``f``) and post it."""
        if f != self.first + self.produced:  # pragma: no cover - guards the bookkeeping
            raise RuntimeError(f"frame {f} posted, expected {self.first + self.produced}")
        if self.ctrl[_ERROR]:
            self._raise_child_error()
        if self.credit == 0:
            self._wait_credit()
        self.layer.snapshot_into(self.slots[self.produced % self.nslots])
        self.produced += 1
        self.credit -= 1
        self._unposted += 1
        if self._unposted >= BATCH or self.credit == 0:
            self._post_frames()

    def _post_frames(self) -> None:
        """Post the frames copied since the last post (one write, one wake-up per batch)."""
        if self._unposted:
            try:
                os.write(self._post, _FRAME * self._unposted)
            except BrokenPipeError:  # the process is gone: say why
                self._raise_child_error()
            self._unposted = 0
        appended = int(self.ctrl[_APPENDED])
        if appended != self._reported:
            _warnings_postfix(self.bar, int(self.ctrl[_WARNINGS]))
            self.bar.update(appended - self._reported)
            self._reported = appended

    def _end(self, command: bytes) -> tuple[Any, ...]:
        try:
            try:
                self._post_frames()
                os.write(self._post, command)
            except BrokenPipeError:
                pass  # the process is gone: _reply says why
            self._ended = True
            msg = self._reply()
        finally:
            appended = int(self.ctrl[_APPENDED])
            self.bar.update(appended - self._reported)
            self._reported = appended
            self._release()
        self.child_cpu = float(msg[-1])
        return msg

    def _release(self) -> None:
        for fd in (self._post, self._freed):
            try:
                os.close(fd)
            except OSError:
                pass
        self._msgs.close()
        try:
            self.proc.wait(timeout=30)
        except Exception:  # noqa: BLE001 - never leave it behind
            self.proc.kill()
            self.proc.wait()

    def close(self) -> None:
        """Append every posted frame, then finalize RUN.nc; re-raise the first error."""
        if self._ended:
            raise RuntimeError("the writer process has already ended")
        msg = self._end(_CLOSE)
        self.finalize_s = float(msg[1])

    def abort(self) -> None:
        """Append every posted frame (up to a bad one), keep the parts; re-raise."""
        if self._ended:
            return
        self._end(_ABORT)

    def __del__(self) -> None:  # never leave a writer process behind
        proc = getattr(self, "proc", None)
        if proc is not None and proc.poll() is None and not getattr(self, "_ended", True):
            proc.kill()


def _die_with_parent(parent: int) -> None:
    """Ask Linux to SIGKILL this process when its parent dies."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):  # pragma: no cover - not glibc
            pass
    if os.getppid() != parent:  # the parent died before prctl
        os._exit(1)


def _writer_process() -> None:
    """Entry point of the writer process (``python -c``): read the set-up, then drain."""
    import mmap  # noqa: PLC0415
    import pickle  # noqa: PLC0415
    from multiprocessing.connection import Connection  # noqa: PLC0415

    init = pickle.loads(sys.stdin.buffer.read())
    _die_with_parent(init["parent"])
    mm = mmap.mmap(init["shm"], init["nbytes"])
    buf = np.frombuffer(mm, dtype=np.uint8)
    ctrl = buf[:_CTRL_BYTES].view(np.int64)
    layout, nslots = init["layout"], init["nslots"]
    ring = buf[_CTRL_BYTES:]
    slots = [layout.views(ring, k) for k in range(nslots)]
    conn = Connection(init["msg"], readable=False)
    _drain_ring(init, ctrl, slots, conn, init["post"], init["free"])
    conn.close()


def _drain_ring(init: dict[str, Any], ctrl: np.ndarray, slots: list[Slot], conn: Any,
                post: int, free: int) -> None:
    """Append the posted frames in order until told to close or abort (see ProcessSink)."""
    c0 = _time.process_time()
    nslots, first = len(slots), int(init["first"])
    skip_below, dt, what = int(init["skip_below"]), float(init["dt"]), init["what"]
    assembler = init["assembler"]

    def fail(exc: BaseException) -> None:
        ctrl[_ERROR] = 1
        try:
            conn.send(("error", exc))
        except Exception:  # noqa: BLE001 - unpicklable: send its text
            conn.send(("error", RuntimeError("".join(traceback.format_exception_only(exc)))))

    error: BaseException | None = None
    try:
        writer = _new_or_resumed_writer(init["writer_spec"])
        ctrl[_DONE] = writer.frames_done
    except BaseException as exc:  # noqa: BLE001 - sent to the parent
        writer, error = None, exc
        fail(exc)
    k = 0  # next frame to take from the ring
    command = _FRAME
    pending = b""
    while command == _FRAME:
        if not pending:
            pending = os.read(post, 4096)
            if not pending:  # the recording process is gone: write nothing more
                os._exit(1)
        take = len(pending) - len(pending.lstrip(_FRAME))
        if take == 0:
            command, pending = pending[:1], pending[1:]
            continue
        take = min(take, 4 * BATCH)
        pending = pending[take:]
        if error is None:
            items = [(first + k + i, slots[(k + i) % nslots].raw()) for i in range(take)]
            try:
                ctrl[_APPENDED] += _append_checked(assembler, writer, items, skip_below, dt,
                                                   what)
                ctrl[_DONE] = writer.frames_done
                ctrl[_WARNINGS] = getattr(writer, "n_warnings", 0)
            except BaseException as exc:  # noqa: BLE001 - sent to the parent
                error = exc
                fail(exc)
        k += take
        os.write(free, _FRAME * take)
    if writer is None:
        conn.send(("aborted", 0, _time.process_time() - c0))
        return
    try:
        if command == _CLOSE and error is None:
            t0, cpu = _time.perf_counter(), _time.process_time() - c0
            writer.close()
            ctrl[_DONE] = writer.frames_done
            conn.send(("closed", _time.perf_counter() - t0, cpu))
        else:
            writer.flush()
            ctrl[_DONE] = writer.frames_done
            conn.send(("aborted", writer.frames_done, _time.process_time() - c0))
    except BaseException as exc:  # noqa: BLE001 - sent to the parent
        fail(exc)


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
        return ProcessSink(*args)
    except NoWriterProcess as exc:  # pragma: no cover - platform without it
        import warnings  # noqa: PLC0415

        warnings.warn(f"grandata.sim: no writer process here ({exc}); recording with a "
                      f"writer thread instead (slower on small scenes)", RuntimeWarning,
                      stacklevel=2)
        return ThreadSink(*args)
