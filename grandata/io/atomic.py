"""Writing outputs safely: one lock per output, a unique temporary name, an atomic rename,
and plain sentences for a full disk or a folder that cannot be written.

Every file or folder grandata writes goes through :func:`atomic_output`:

* **a lock on the output** (:func:`output_lock`): an exclusive ``flock`` (through
  ``filelock``, which falls back to a soft lock where ``flock`` is not supported) on a hidden
  file beside it (``.NAME.lock``, holding the owner's pid and command). A second process
  writing the same output is refused at once (:class:`OutputBusy`: "another grandata
  process (pid N, ...) is writing it"); the kernel releases the lock when its holder dies,
  even by ``kill -9``, so a crash never leaves a stale lock. Locks are re-entrant within a
  process. The lock file is opened with ``O_NOFOLLOW`` and must be a regular file with one
  link: a planted symbolic (or hard) link ``.NAME.lock`` is refused, never written through;
* **a unique temporary name** beside the output (``NAME.tmp-<pid>-<random>``, created by
  :func:`tempfile.mkstemp` / :func:`tempfile.mkdtemp`: ``O_CREAT|O_EXCL``, so never a name
  someone planted): two writers never share one, and the holder of the lock removes what a
  killed writer left;
* **an atomic rename**: the temporary file is fsync'ed, renamed over the output and its
  folder fsync'ed (:func:`atomic_replace`), so the output is either the old file or the new
  one, never half of one; on any error the temporary is removed;
* **plain sentences** (:func:`write_errors`): a full disk (``ENOSPC``, or netCDF's bare
  "NetCDF: HDF error" on a disk that has no space left), a permission error or a read-only
  file system become an :class:`OutputError` naming the output, the folder, the free space
  and what to do.

:func:`check_free_space` refuses a run whose estimated output does not fit on the disk.

Outputs made of several files (a simulation: ``RUN.nc`` and, for a live run,
``RUN.measures.nc``, ...) are built in a fresh hidden folder beside them
(:func:`staged_output`) and moved into place when complete, so that ``--force`` keeps the
old output until the new one exists. :func:`refuse_inputs` refuses an output that is one of
the inputs (the same file after resolving links, or a hard link of it) before anything is
touched.
"""
from __future__ import annotations

import errno
import os
import shutil
import stat
import sys
import tempfile
import time
from collections.abc import Iterable, Iterator
from typing import Any
from contextlib import contextmanager, nullcontext
from pathlib import Path

from grandata.io.failures import (OutputBusy, OutputError, check_free_space,
                                  disk_free, human_bytes, plain_write_error, refuse_inputs,
                                  same_file, unstage_error, write_errors)

try:  # POSIX; elsewhere outputs are written without a lock
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["fsync_file", "fsync_dir", "atomic_replace", "atomic_output", "output_lock",
           "write_errors", "plain_write_error", "check_free_space", "temp_path", "lock_path",
           "OutputError", "OutputBusy", "disk_free", "human_bytes", "refuse_inputs",
           "same_file", "staged_output", "remove_path", "remove_leftovers", "file_sha256"]

# ---------------------------------------------------------------------------- fsync
def fsync_file(path: Path) -> None:
    """Flush a file's data to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_dir(path: Path) -> None:
    """Flush a folder's entries (a rename inside it) to disk, where the platform can."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover - file systems that cannot fsync a folder
        pass
    finally:
        os.close(fd)


def atomic_replace(tmp: Path, final: Path) -> None:
    """fsync ``tmp``, rename it to ``final`` and fsync the folder."""
    fsync_file(tmp)
    os.replace(tmp, final)
    fsync_dir(final.parent)


# ---------------------------------------------------------------------------- names
def temp_path(path: str | os.PathLike, tag: str = "tmp", *, folder: bool = False) -> Path:
    """Create a fresh temporary file (``folder=True``: folder) beside ``path`` and return it:
    ``NAME.tmp-<pid>-<random>``.

    Created with ``O_CREAT|O_EXCL`` (:func:`tempfile.mkstemp`, mode 0600;
    :func:`tempfile.mkdtemp`, mode 0700): the name is new, never a link someone planted, and
    the writer that fills it (netCDF, matplotlib, LAMMPS) opens a file that is ours.
    """
    p = Path(path)
    prefix = f"{p.name}.{tag}-{os.getpid()}-"
    if folder:
        made = Path(tempfile.mkdtemp(prefix=prefix, dir=p.parent))
        os.chmod(made, 0o777 & ~_UMASK)  # the output's mode, as mkdir would give it
        return made
    fd, name = tempfile.mkstemp(prefix=prefix, dir=p.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # the output's mode, as open(..., "w") would give it
    finally:
        os.close(fd)
    return Path(name)


def _read_umask() -> int:
    """This process's umask, read once at import (setting it to read it is not thread-safe)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):  # not Linux: set it to read it (still single-threaded)
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def lock_path(path: str | os.PathLike, *, folder: bool = False) -> Path:
    """The lock file of an output: ``.NAME.lock`` beside it, or, for an output folder (the
    pipeline's, a report's; possibly ``.``), ``.grandata.lock`` inside it."""
    p = Path(path).absolute()
    return p / ".grandata.lock" if folder else p.with_name(f".{p.name}.lock")


def remove_path(p: Path) -> None:
    """Remove a file or folder grandata wrote (a link itself, never what it points to)."""
    try:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
            return
        if p.is_file() and not p.is_symlink() and os.stat(p).st_nlink == 1:
            # emptied first (never a file with another name: a planted hard link): a library that failed to close it (HDF5 after a full disk
            # keeps its file open) would otherwise hold its blocks until the process ends
            os.truncate(p, 0)
        p.unlink(missing_ok=True)
    except OSError:
        pass


def remove_leftovers(path: Path) -> None:
    """Remove what killed writers of ``path`` left (call with the lock held)."""
    folder = path.parent
    if not folder.is_dir():
        return
    for p in folder.glob(f"{_glob_escape(path.name)}.tmp-*"):
        remove_path(p)
    for p in folder.glob(f".{_glob_escape(path.name)}.new-*"):  # a killed staged_output
        remove_path(p)
    if path.exists():  # a folder moved aside while it was replaced, if killed right then
        for p in folder.glob(f"{_glob_escape(path.name)}.old-*"):
            remove_path(p)
    legacy = path.with_name(path.name + ".tmp")  # the single name of grandata < 0.2
    if legacy.exists():
        remove_path(legacy)


def _glob_escape(name: str) -> str:
    return "".join(f"[{c}]" if c in "*?[]" else c for c in name)


# ---------------------------------------------------------------------------- locks
_HELD: dict[str, list[Any]] = {}  # lock file -> [filelock, depth]


def _owner() -> str:
    prog = Path(sys.argv[0]).name if sys.argv else "python"
    prog = "grandata" if prog in ("__main__.py", "grandata") else prog
    cmd = " ".join([prog] + sys.argv[1:])
    return " ".join(cmd.split())[:200]


def _checked_lock_file(fd: int, lock: Path, path: Path) -> None:
    """Refuse a lock file that is not a regular file with one link (a planted hard link)."""
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
        raise OutputError(errno.EEXIST, f"{path}: its lock file {lock} is not a plain file of "
                                        f"its own (a link to another file?); grandata does not "
                                        f"write through it: remove {lock}, or write elsewhere "
                                        f"(-o)")


def _busy(lock: Path, path: Path) -> OutputBusy:
    try:
        fd = os.open(lock, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
        try:
            who = os.read(fd, 1024).decode("utf-8", "replace").strip()
        finally:
            os.close(fd)
    except OSError:  # pragma: no cover
        who = ""
    pid, _, rest = who.partition(" ")
    since, _, cmd = rest.partition(" ")
    whom = (f"pid {pid}, '{cmd}', since {since}" if pid.isdigit() else "pid unknown")
    return OutputBusy(errno.EBUSY, f"{path}: another grandata process is writing it "
                                   f"({whom}); wait for it to finish, or write elsewhere (-o)")


def _acquire(lock: Path, path: Path) -> Any:
    """Take the lock file ``lock`` of ``path`` (a ``filelock.UnixFileLock``, which opens it
    with ``O_NOFOLLOW``: a planted symbolic link is refused with ``ELOOP``)."""
    import filelock

    if lock.is_symlink():
        raise OutputError(errno.ELOOP, f"{path}: its lock file {lock} is a symbolic link; "
                                       f"grandata does not follow it: remove {lock}, or write "
                                       f"elsewhere (-o)")
    while True:
        fl = filelock.UnixFileLock(str(lock), timeout=0, mode=0o644, thread_local=False)
        try:
            with write_errors(path):
                fl.acquire()
        except filelock.Timeout:
            raise _busy(lock, path) from None
        except OSError as exc:
            if exc.errno == errno.ELOOP:  # planted between the check above and the open
                raise OutputError(errno.ELOOP, f"{path}: its lock file {lock} is a symbolic "
                                               f"link; grandata does not follow it: remove "
                                               f"{lock}, or write elsewhere (-o)") from None
            raise
        # its previous holder may have removed the file between our open and flock
        try:
            same = os.stat(lock, follow_symlinks=False).st_ino == _lock_inode(fl)
        except FileNotFoundError:
            same = False
        if same:
            try:
                _write_holder(lock, path)
            except BaseException:
                fl.release(force=True)
                raise
            return fl
        fl.release(force=True)


def _write_holder(lock: Path, path: Path) -> None:
    """Write who holds the lock into it (for the message of a second writer), through a
    descriptor opened with ``O_NOFOLLOW`` and checked to be a plain file of its own."""
    fd = os.open(lock, os.O_WRONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        _checked_lock_file(fd, lock, path)
        stamp = time.strftime("%Y-%m-%dT%H:%M:%S")
        try:
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()} {stamp} {_owner()}\n".encode())
        except OSError:  # pragma: no cover - not needed for the lock
            pass
    finally:
        os.close(fd)


def _lock_inode(fl: Any) -> int | None:
    fd = getattr(getattr(fl, "_context", None), "lock_file_fd", None)
    if fd is None:  # pragma: no cover - a soft lock (no descriptor kept)
        return os.stat(fl.lock_file, follow_symlinks=False).st_ino
    return os.fstat(fd).st_ino


@contextmanager
def output_lock(path: str | os.PathLike, *, folder: bool = False) -> Iterator[Path]:
    """Hold the exclusive lock of an output for the duration of the block.

    Raises :class:`OutputBusy` at once if another process holds it (a second run into the
    same place), and :class:`OutputError` if the folder cannot be written. Re-entrant within
    a process. ``folder=True``: the output is a folder (created if need be), locked from
    inside. Yields the lock file.
    """
    p = Path(path)
    lock = lock_path(p, folder=folder)
    if fcntl is None:  # pragma: no cover - Windows
        yield lock
        return
    if not lock.parent.exists():
        with write_errors(p):
            lock.parent.mkdir(parents=True, exist_ok=True)
    _check_folder_free(p)  # a file of, or a folder inside, a folder being written
    key = str(lock.absolute())
    entry = _HELD.get(key)
    if entry is None:
        entry = _HELD[key] = [_acquire(lock, p), 0]
        if folder:  # the processes this one starts (the recorder's writer) write inside it
            _FOLDERS_ENV.append(key)
    entry[1] += 1
    try:
        yield lock
    finally:
        entry[1] -= 1
        if entry[1] == 0 and _HELD.get(key) is entry:  # the last holder in this process
            del _HELD[key]
            if key in _FOLDERS_ENV:
                _FOLDERS_ENV.remove(key)
            try:
                os.unlink(lock)  # never follows a link; removed while still held
            except OSError:
                pass
            entry[0].release(force=True)


class _HeldFolders:
    """The folder locks this process holds, in ``$GRANDATA_FOLDER_LOCKS`` (inherited by the
    processes it starts, which write inside those folders on its behalf)."""
    VAR = "GRANDATA_FOLDER_LOCKS"

    def _get(self) -> list[str]:
        return [k for k in os.environ.get(self.VAR, "").split(os.pathsep) if k]

    def __contains__(self, key: str) -> bool:
        return key in self._get()

    def append(self, key: str) -> None:
        os.environ[self.VAR] = os.pathsep.join(self._get() + [key])

    def remove(self, key: str) -> None:
        keys = self._get()
        keys.remove(key)
        os.environ[self.VAR] = os.pathsep.join(keys)


_FOLDERS_ENV = _HeldFolders()


def _check_folder_free(path: Path) -> None:
    """Refuse to write ``path`` while another process holds the lock of its folder (a
    pipeline, ``grandata demo``, a report writing that folder: :func:`output_lock` with
    ``folder=True``). The folder's lock is only probed, never created."""
    folder_lock = lock_path(path.absolute().parent, folder=True)
    if not os.path.lexists(folder_lock) or any(  # this process's, or its parent's
            same_file(k, folder_lock) for k in [*_HELD, *_FOLDERS_ENV._get()]):
        return
    try:
        fd = os.open(folder_lock, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0)
                     | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NONBLOCK", 0))
    except OSError:  # a link, or gone since: not a lock of a grandata process
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        busy = _busy(folder_lock, path.absolute().parent)
        raise OutputBusy(errno.EBUSY, f"{path}: its folder is being written: {busy}") from None
    except OSError:  # pragma: no cover - a file system without flock
        return
    finally:
        os.close(fd)  # releases the probe


# ---------------------------------------------------------------------------- writing
@contextmanager
def atomic_output(path: str | os.PathLike, *, overwrite: bool = False, lock: bool = True,
                  folder: bool = False, inputs: Iterable[str | os.PathLike] = (),
                  clean: bool | None = None) -> Iterator[Path]:
    """Write an output through a unique temporary name; rename it into place on success.

    Parameters
    ----------
    path
        The output (a file, or a folder with ``folder=True``).
    overwrite
        Replace an existing output (``--force``); else an existing one raises
        ``FileExistsError``. The old output stays in place until the new one is complete.
    lock
        Hold the output's lock while writing (:func:`output_lock`); ``False`` when the
        caller holds it already, or holds a lock that covers it (its folder's), possibly in
        another process (the recorder's writer process).
    clean
        Remove what killed writers of ``path`` left (default: ``lock``); only safe under a
        lock that covers ``path``.
    folder
        The output is a folder: the temporary is created as an empty folder and renamed
        into place whole (an existing one is moved aside and removed after the rename).
    inputs
        Files the output must not be (grandata never writes over an input).

    Yields
    ------
    Path
        The temporary path to write to.
    """
    p = Path(path)
    refuse_inputs([p], inputs)
    with output_lock(p) if lock else nullcontext():
        if p.exists() and not overwrite:
            raise FileExistsError(f"{p}: exists (use --force to replace it)")
        if lock if clean is None else clean:
            remove_leftovers(p)
        tmp = None
        try:
            with write_errors(p):
                if folder:
                    p.parent.mkdir(parents=True, exist_ok=True)
                tmp = temp_path(p, folder=folder)
                yield tmp
                if folder:
                    _replace_folder(tmp, p)
                else:
                    atomic_replace(tmp, p)
        except BaseException:
            if tmp is not None:
                remove_path(tmp)
            raise


def _replace_folder(tmp: Path, final: Path) -> None:
    if final.exists() and not final.is_symlink():
        old = temp_path(final, "old", folder=True)  # an empty folder: renamed over
        os.rename(final, old)
        os.rename(tmp, final)
        remove_path(old)
    else:
        os.rename(tmp, final)
    fsync_dir(final.parent)


# ---------------------------------------------------------------------------- staged outputs
@contextmanager
def staged_output(path: str | os.PathLike, *, overwrite: bool = False,
                  inputs: Iterable[str | os.PathLike] = (), lock: bool = True,
                  stale: Iterable[str] = (".parts", ".lammps", ".live")) -> Iterator[Path]:
    """Build ``path`` and the files named after it in a fresh folder beside it; move them
    into place only when the block completes.

    The block gets ``STAGE/NAME`` where ``STAGE`` is a new hidden folder ``.NAME.new-...``
    in the output's folder (same file system: every move is a rename). Whatever the block
    writes in ``STAGE`` (``NAME``, ``NAME.parts/``, ``STEM.measures.nc``, ...) is renamed
    into the output's folder when it returns, ``NAME`` last; the old files of those names
    stay in place until then. On an error, a refused run or Ctrl-C the stage is removed and
    the old output is untouched. After a successful replacement the side folders of an
    unfinished run of the old output (``NAME`` + each of ``stale``) are removed: they were
    grandata's own and belong to a run that no longer exists.

    Parameters
    ----------
    path
        The output.
    overwrite
        Replace an existing output (``--force``); else an existing one raises
        ``FileExistsError`` before anything is written.
    inputs
        Files the output must not be (:func:`refuse_inputs`).
    lock
        Hold the output's lock for the whole block (:func:`output_lock`).
    """
    p = Path(path)
    refuse_inputs([p], inputs)
    with output_lock(p) if lock else nullcontext():
        if p.exists() and not overwrite:
            raise FileExistsError(f"{p}: exists (use --force to replace it)")
        if lock:
            remove_leftovers(p)
        with write_errors(p):
            stage = Path(tempfile.mkdtemp(prefix=f".{p.name}.new-{os.getpid()}-", dir=p.parent))
        try:
            try:
                yield stage / p.name
            except BaseException as exc:  # the user's path in the message, not the stage's
                unstage_error(exc, stage, p.parent)
                raise
            with write_errors(p):
                # hidden entries (the locks of the stage's own writers) stay in the stage
                made = sorted((q for q in stage.iterdir() if not q.name.startswith(".")),
                              key=lambda q: (q.name == p.name, q.name))
                if not any(q.name == p.name for q in made):
                    raise FileNotFoundError(f"{p}: was not written (nothing to move into place)")
                for q in made:
                    dest = p.parent / q.name
                    if q.is_dir() and not q.is_symlink():
                        _replace_folder(q, dest)
                    else:
                        os.replace(q, dest)
                fsync_dir(p.parent)
                for suffix in stale:
                    side = p.with_name(p.name + suffix)
                    if side.exists() and not any(q.name == side.name for q in made):
                        remove_path(side)
        finally:
            remove_path(stage)


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes (hex), read in blocks: names an input in the outputs
    (a model file, a LAMMPS restart) and tells whether it changed."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
