"""The writer process of a recording (``recorder="process"``, the default).

The LAMMPS thread copies each frame into a slot of a shared-memory ring and posts it on a
pipe; a fresh Python process (``_writer_process``, started by :class:`ProcessSink` itself) assembles, checks and appends the
frames on the other core, never taking the recording process's GIL. See
:mod:`grandata.sim.recorder` for how it compares with the writer thread.
"""
from __future__ import annotations

import ctypes
import os
import signal
import sys
import time as _time
import traceback
from collections.abc import Callable
from typing import Any

import numpy as np

from grandata.sim.checks import (
    BATCH,
    NoWriterProcess,
    append_checked,
    new_or_resumed_writer,
    warnings_postfix,
)
from grandata.sim.frames import Slot

__all__ = ["ProcessSink", "RING_BYTES", "MAX_SLOTS"]

#: upper bound of the shared-memory ring of a ProcessSink (bytes); at least 16 slots
RING_BYTES = 64 * 2**20
#: most slots in a ProcessSink's ring
MAX_SLOTS = 4096
# control words at the start of the shared memory (int64), then the ring of slots
_APPENDED, _DONE, _ERROR, _WARNINGS = range(4)
_CTRL_BYTES = 64
#: bytes on the pipe to the writer process: a frame posted, close, abort
_FRAME, _CLOSE, _ABORT = b"f", b"c", b"a"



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
                 dt: float, what: str, bar: Any, maxsize: int, *,
                 shared_fd: Callable[[int], int]) -> None:
        import mmap
        import pickle
        import subprocess
        from multiprocessing.connection import Connection
        from pathlib import Path

        from grandata.io import parts_dir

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
            shm = shared_fd(nbytes)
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
                [sys.executable, "-c", "from grandata.sim.process_sink import _writer_process; "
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
        except Exception:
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
        import select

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
            # reset before the write: an interrupt (Ctrl-C, SIGTERM) raised between the two
            # must not post the same frames again when abort() posts what is left (the
            # writer would read a slot twice); os.write itself is never cut in two
            n, self._unposted = self._unposted, 0
            try:
                os.write(self._post, _FRAME * n)
            except BrokenPipeError:  # the process is gone: say why
                self._raise_child_error()
        appended = int(self.ctrl[_APPENDED])
        if appended != self._reported:
            warnings_postfix(self.bar, int(self.ctrl[_WARNINGS]))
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
            try:
                msg = self._reply()
            except BaseException as first:
                # the error of a frame the recording has not seen yet: the process still
                # appends the frames before it and says "aborted"; wait for that, so that
                # they are on disk before its pipes close, then raise the error
                if isinstance(first, RuntimeError) and "writer process died" in str(first):
                    raise
                try:
                    self._reply()
                except BaseException:
                    pass
                raise first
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
        except Exception:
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
    import mmap
    import pickle
    from multiprocessing.connection import Connection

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
        except Exception:
            conn.send(("error", RuntimeError("".join(traceback.format_exception_only(exc)))))

    error: BaseException | None = None
    try:
        writer = new_or_resumed_writer(init["writer_spec"])
        ctrl[_DONE] = writer.frames_done
    except BaseException as exc:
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
                ctrl[_APPENDED] += append_checked(assembler, writer, items, skip_below, dt,
                                                   what)
                ctrl[_DONE] = writer.frames_done
                ctrl[_WARNINGS] = getattr(writer, "n_warnings", 0)
            except BaseException as exc:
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
    except BaseException as exc:
        fail(exc)
