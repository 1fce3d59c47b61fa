"""Where the heavy work runs: one scheduler for the dask graphs and the independent tasks.

Every heavy verb (``grandata measures``, ``models``, ``demo``, ``sweep``) and its Python
function (:func:`grandata.measures.evaluate`, :func:`grandata.measures.stage.measure_file`,
:func:`grandata.models.model_file`, :func:`grandata.pipeline.run`, :func:`grandata.sweep.sweep`)
takes a ``scheduler`` and a number of ``workers``:

=================== ===================================================================
``scheduler``       where the work runs
=================== ===================================================================
``"threads"``       dask's threaded scheduler in this process, ``workers`` threads (one per
                    core by default); the default of the measures, as fast as before
``"synchronous"``   this process, one task at a time (debugging; the models' default)
``"processes"``     a pool of ``workers`` fresh Python processes on this machine (the
                    numba kernels and statsmodels fits that hold the GIL run side by side)
``"local"``         a ``dask.distributed.LocalCluster`` of ``workers`` processes with one
                    thread each, started here and stopped at the end (its dashboard off)
``"tcp://HOST:PORT"`` a dask.distributed scheduler started elsewhere (``dask scheduler``,
                    ``dask-jobqueue`` on SLURM/PBS, ``dask-mpi``, Coiled, ...)
a ``Client``        an existing :class:`dask.distributed.Client` (left open at the end)
=================== ===================================================================

:func:`use_scheduler` turns any of these into a :class:`Scheduler` for the duration of a
``with`` block: dask graphs computed inside it (``dask.compute``, ``.load()``) run there,
and :meth:`Scheduler.map` runs independent tasks (one model fit, one sweep point) there.

The settings that bound the memory of a worker (:class:`WorkerSettings`: the HDF5 chunk cache
of the netCDF variables it reads) travel to every worker: applied by the initializer of a
process pool, by a worker plugin on a distributed cluster (also on workers that join
later), and in this process. The window size of :func:`grandata.measures.evaluate` is
enforced by the client, which never submits more than one window of chunks at a time, and it
follows :attr:`Scheduler.workers` (the cluster's threads, counted when the block starts).

A cluster started elsewhere must see the same files at the same paths (a shared file
system) and have the same grandata installed; see docs/guide/scaling.md.
"""
from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

__all__ = ["Scheduler", "WorkerSettings", "use_scheduler", "SCHEDULERS", "bound_chunk_cache",
           "die_with_parent",
           "DEFAULT_CHUNK_CACHE_MB", "describe_choices", "chunk_cache_bytes",
           "SchedulerNotice", "scheduler_from_env"]

#: the scheduler names (besides an address ``tcp://...`` or a Client)
SCHEDULERS: tuple[str, ...] = ("threads", "synchronous", "processes", "local")
#: address schemes of a dask.distributed scheduler
_ADDRESS_SCHEMES: tuple[str, ...] = ("tcp://", "tls://", "ws://", "wss://", "ucx://", "inproc://")
#: HDF5 chunk cache per netCDF variable read (MB); the library's default is 64 MB
DEFAULT_CHUNK_CACHE_MB = 8.0


def describe_choices() -> str:
    """The accepted values, for help texts and error messages."""
    return "threads, synchronous, processes, local or the address tcp://HOST:PORT of a scheduler"


def bound_chunk_cache(mb: float = DEFAULT_CHUNK_CACHE_MB) -> None:
    """Cap the HDF5 chunk cache of the netCDF variables opened from now on (this process).

    netCDF-C gives every variable a 64 MB chunk cache by default: reading a long run it
    fills up, so the peak memory would grow with the number of frames (to ~6 x 64 MB for
    the variables the measures read). The computation reads whole file chunks, so a cache
    of a few file chunks loses nothing. It is a per-process setting: :class:`WorkerSettings`
    carries it to the workers.
    """
    import netCDF4

    if not (mb > 0):
        raise ValueError(f"chunk cache: must be > 0 MB, got {mb}")
    _, nelems, preemption = netCDF4.get_chunk_cache()
    netCDF4.set_chunk_cache(int(mb * 2**20), nelems, preemption)


@dataclass(frozen=True)
class WorkerSettings:
    """Per-process settings that every worker applies before it reads a file.

    Attributes
    ----------
    chunk_cache_mb
        HDF5 chunk cache per netCDF variable (MB, :func:`bound_chunk_cache`); None leaves
        the library's default.
    """

    chunk_cache_mb: float | None = DEFAULT_CHUNK_CACHE_MB

    def __post_init__(self) -> None:
        if self.chunk_cache_mb is not None and not (self.chunk_cache_mb > 0):
            raise ValueError(f"chunk cache: must be > 0 MB, got {self.chunk_cache_mb}")

    def apply(self) -> None:
        """Apply the settings in the calling process."""
        if self.chunk_cache_mb is not None:
            bound_chunk_cache(self.chunk_cache_mb)


def die_with_parent() -> None:
    """Ask Linux to SIGKILL the calling process when the thread that started it ends.

    The workers of a pool or a LocalCluster started here run simulations (a LAMMPS run and
    its writer process, :mod:`grandata.sim.recorder`); if the process that started them is
    killed (``kill -9`` of a sweep), they must not go on writing beside the resumed run.
    Elsewhere than Linux this does nothing (the point locks of a sweep still hold).
    """
    import sys

    if not sys.platform.startswith("linux"):
        return
    import ctypes
    import signal

    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not glibc
        pass


def _pool_worker_setup(settings: WorkerSettings) -> None:
    die_with_parent()
    settings.apply()


def _init_pool_worker(settings: WorkerSettings) -> None:
    from dask.multiprocessing import initialize_worker_process

    initialize_worker_process(user_initializer=lambda: _pool_worker_setup(settings))


def chunk_cache_bytes() -> int:
    """The HDF5 chunk cache (bytes) in force in this process (tests and benchmarks ask the
    workers with :meth:`Scheduler.run_on_workers`)."""
    import netCDF4

    return int(netCDF4.get_chunk_cache()[0])


def _plugin(settings: WorkerSettings, *, die_with_client: bool = False) -> Any:
    from distributed.diagnostics.plugin import WorkerPlugin

    class GrandataSettings(WorkerPlugin):
        """Applies grandata's WorkerSettings in every worker, also in those joining later
        (and, for a LocalCluster started by grandata, makes the worker die with it)."""

        name = "grandata-settings"

        def __init__(self, s: WorkerSettings, die: bool) -> None:
            self.settings, self.die = s, die

        def setup(self, worker: Any) -> None:
            if self.die:
                die_with_parent()
            self.settings.apply()

    return GrandataSettings(settings, die_with_client)


@dataclass
class Scheduler:
    """A scheduler in use (see :func:`use_scheduler`).

    Attributes
    ----------
    kind
        ``"threads"``, ``"synchronous"``, ``"processes"`` or ``"distributed"``.
    workers
        Tasks that run at once: threads, processes, or the cluster's worker threads.
    settings
        The :class:`WorkerSettings` every worker applied.
    client
        The :class:`dask.distributed.Client` (distributed only).
    pool
        The process pool (``"processes"`` only).
    """

    kind: str
    workers: int
    settings: WorkerSettings
    client: Any = None
    pool: Any = None
    label: str = ""

    def dask_config(self) -> dict[str, Any]:
        """The ``dask.config`` under which graphs run on this scheduler."""
        if self.kind == "distributed":
            return {"scheduler": self.client}
        if self.kind == "processes":
            return {"scheduler": "processes", "pool": self.pool, "num_workers": self.workers}
        if self.kind == "threads":
            return {"scheduler": "threads", "num_workers": self.workers}
        return {"scheduler": "synchronous"}

    @property
    def parallel(self) -> bool:
        """True when tasks can run side by side."""
        return self.kind != "synchronous" and self.workers > 1

    def describe(self) -> str:
        """One line: what runs where (for notes and logs)."""
        return self.label or f"{self.kind} ({self.workers} worker{'s' if self.workers != 1 else ''})"

    def map(self, func: Callable[..., Any], items: Sequence[Any], *,
            on_done: Callable[[int, Any], None] | None = None) -> list[Any]:
        """``[func(x) for x in items]`` on this scheduler, results in the order of ``items``.

        ``func`` must be a module-level function (it is pickled for processes and
        clusters). ``on_done(i, result)`` is called in this process as each task finishes
        (in completion order). The first task that raises stops the map: the tasks not yet
        started are cancelled and its exception is raised here.
        """
        items = list(items)
        out: list[Any] = [None] * len(items)
        if not items:
            return out
        if self.kind == "synchronous" or (self.kind == "threads" and self.workers == 1):
            for i, x in enumerate(items):
                out[i] = func(x)
                if on_done is not None:
                    on_done(i, out[i])
            return out
        if self.kind == "distributed":
            return self._map_distributed(func, items, out, on_done)
        return self._map_pool(func, items, out, on_done)

    def _map_distributed(self, func: Callable[..., Any], items: list[Any], out: list[Any],
                         on_done: Callable[[int, Any], None] | None) -> list[Any]:
        """:meth:`map` on a dask.distributed cluster."""
        from distributed import as_completed

        futures = self.client.map(func, items, pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in as_completed(futures, loop=self.client.loop):
                i = index[fut.key]
                out[i] = fut.result()  # raises the task's error
                if on_done is not None:
                    on_done(i, out[i])
        except BaseException:
            self.client.cancel(futures)
            raise
        return out

    def _map_pool(self, func: Callable[..., Any], items: list[Any], out: list[Any],
                  on_done: Callable[[int, Any], None] | None) -> list[Any]:
        """:meth:`map` on the process pool, or on a thread pool of its own."""
        from concurrent.futures import FIRST_EXCEPTION, ThreadPoolExecutor, wait

        own = None
        ex = self.pool
        if self.kind == "threads":
            ex = own = ThreadPoolExecutor(self.workers)
        try:
            futs = {ex.submit(func, x): i for i, x in enumerate(items)}
            pending = set(futs)
            while pending:
                done, pending = wait(pending, return_when=FIRST_EXCEPTION)
                for f in done:
                    i = futs[f]
                    if f.exception() is not None:
                        for p in pending:
                            p.cancel()
                        raise f.exception()
                    out[i] = f.result()
                    if on_done is not None:
                        on_done(i, out[i])
        finally:
            if own is not None:
                own.shutdown(wait=True, cancel_futures=True)
        return out

    def run_on_workers(self, func: Callable[[], Any]) -> list[Any]:
        """``func()`` in this process and in every worker process (diagnostics, tests)."""
        if self.kind == "distributed":
            return list(self.client.run(func).values())
        if self.kind == "processes":
            return [f.result() for f in [self.pool.submit(func) for _ in range(self.workers)]]
        return [func()]


def _is_client(obj: Any) -> bool:
    return type(obj).__name__ == "Client" and hasattr(obj, "scheduler_info")


def _cluster_threads(client: Any) -> int:
    try:
        n = sum(int(v) for v in client.nthreads().values())
    except Exception:
        n = 0
    return max(n, 1)


def _check_workers(workers: int | None) -> None:
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ValueError(f"workers: must be a whole number >= 1, got {workers!r}")


class SchedulerNotice(UserWarning):
    """Where the work runs, said once per cluster: its address and dashboard (the CLI shows
    it as a note; ``-q`` hides it)."""


def scheduler_from_env() -> str | None:
    """The scheduler named by the environment: ``GRANDATA_SCHEDULER`` (any name or address
    ``--scheduler`` takes), else dask's own ``scheduler-address`` config
    (``DASK_SCHEDULER_ADDRESS``, or dask's YAML config), else None."""
    env = os.environ.get("GRANDATA_SCHEDULER", "").strip()
    if env:
        return env
    import dask

    addr = dask.config.get("scheduler-address", None)
    return str(addr) if addr else None


def _announce(client: Any, label: str) -> None:
    """Warn (SchedulerNotice) where the cluster is and where its dashboard is, if it has one."""
    import warnings

    link = None
    try:
        if "dashboard" in client.scheduler_info().get("services", {}):
            link = client.dashboard_link
    except Exception:
        link = None
    warnings.warn(f"{label}: dashboard {link}" if link else
                  f"{label}: no dashboard (install bokeh where the scheduler runs for one)",
                  SchedulerNotice, stacklevel=3)


@contextmanager
def use_scheduler(scheduler: Any = None, workers: int | None = None, *,
                  settings: WorkerSettings | None = None,
                  default: str = "threads") -> Iterator[Scheduler]:
    """Run the block's dask graphs and :meth:`Scheduler.map` tasks on ``scheduler``.

    Parameters
    ----------
    scheduler
        ``"threads"``, ``"synchronous"``, ``"processes"``, ``"local"``, an address
        ``"tcp://HOST:PORT"``, a :class:`dask.distributed.Client`, a :class:`Scheduler`
        already in use (reused as it is: nested stages share it), or None for ``default``.
    workers
        Threads (``threads``), processes (``processes``, ``local``); default one per core.
        Ignored for a cluster, whose size is its own (counted when the block starts).
    settings
        Applied in this process and in every worker (default :class:`WorkerSettings`).
    default
        The scheduler when ``scheduler`` is None.

    Yields
    ------
    Scheduler

    Raises
    ------
    ValueError
        On an unknown scheduler name or a bad number of workers.
    OSError
        If no scheduler answers at the address (dask's own message, naming it).
    """
    import dask

    _check_workers(workers)
    if isinstance(scheduler, Scheduler):
        with dask.config.set(scheduler.dask_config()):
            yield scheduler
        return
    settings = settings if settings is not None else WorkerSettings()
    settings.apply()
    spec = scheduler if scheduler is not None else (scheduler_from_env() or default)
    ncpu = os.cpu_count() or 1
    if _is_client(spec):
        block = _on_client(spec, settings)
    elif not isinstance(spec, str):
        raise ValueError(f"scheduler: expected a name ({describe_choices()}) or a "
                         f"dask.distributed.Client, got {type(spec).__name__}")
    elif spec.startswith(_ADDRESS_SCHEMES):
        block = _at_address(spec, settings)
    elif spec == "local":
        block = _local_cluster(workers or ncpu, settings)
    elif spec == "processes":
        block = _process_pool(workers or ncpu, settings)
    elif spec == "threads":
        block = _in_process(Scheduler("threads", workers or ncpu, settings))
    elif spec == "synchronous":
        block = _in_process(Scheduler("synchronous", 1, settings))
    else:
        raise ValueError(f"scheduler: {spec!r} is not one of {describe_choices()}")
    with block as sch:
        yield sch


@contextmanager
def _in_process(sch: Scheduler) -> Iterator[Scheduler]:
    """A scheduler of this process (threads, synchronous, or a pool already made)."""
    import dask

    with dask.config.set(sch.dask_config()):
        yield sch


@contextmanager
def _on_client(client: Any, settings: WorkerSettings) -> Iterator[Scheduler]:
    """A dask.distributed client's cluster, the settings registered on its workers."""
    own = getattr(client, "_grandata_own", False)
    client.register_plugin(_plugin(settings, die_with_client=own), name="grandata-settings")
    sch = Scheduler("distributed", _cluster_threads(client), settings, client=client,
                    label=f"dask.distributed at {client.scheduler.address}")
    if not own:  # grandata's LocalCluster: announced by _local_cluster
        _announce(client, sch.label)
    with _in_process(sch) as sch:
        yield sch


@contextmanager
def _at_address(address: str, settings: WorkerSettings) -> Iterator[Scheduler]:
    """The dask scheduler at ``address``; the connection closed at the end."""
    from distributed import Client

    try:
        client = Client(address, timeout="20s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise OSError(f"scheduler {address}: no dask scheduler answered ({exc})") from exc
    try:
        with _on_client(client, settings) as sch:
            yield sch
    finally:
        client.close()


@contextmanager
def _local_cluster(n: int, settings: WorkerSettings) -> Iterator[Scheduler]:
    """A LocalCluster of ``n`` worker processes for the block."""
    import importlib.util

    import dask
    from distributed import Client, LocalCluster

    # the workers' statistical profiler samples the task threads every 10 ms; with the
    # numba kernels holding the GIL it made each chunk of the measures ~1.3x slower
    # (measured: 0.21 vs 0.30 s per chunk): off, for the cluster grandata starts
    board = ":0" if importlib.util.find_spec("bokeh") is not None else None  # a free port
    with dask.config.set({"distributed.worker.profile.enabled": False}):
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=board, silence_logs=40)
    client = Client(cluster, set_as_default=False)
    client._grandata_own = True  # its workers die with this process (die_with_parent)
    try:
        with _on_client(client, settings) as sch:
            sch.label = f"dask.distributed LocalCluster ({n} worker processes)"
            _announce(client, sch.label)
            yield sch
    finally:
        client.close()
        cluster.close()


@contextmanager
def _process_pool(n: int, settings: WorkerSettings) -> Iterator[Scheduler]:
    """A pool of ``n`` spawned processes for the block."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    if os.environ.get("PYTHONHASHSEED") in (None, "0"):
        os.environ["PYTHONHASHSEED"] = "6640"  # as dask's own pool: stable hashing
    pool = ProcessPoolExecutor(n, mp_context=multiprocessing.get_context("spawn"),
                               initializer=_init_pool_worker, initargs=(settings,))
    try:
        with _in_process(Scheduler("processes", n, settings, pool=pool)) as sch:
            yield sch
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
