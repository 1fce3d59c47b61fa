"""``grandata simulate`` on several MPI ranks: LAMMPS' own domain decomposition.

Large layers (1e4-1e5 particles) are split by LAMMPS into one sub-domain per MPI rank
(``lammps[mpi]`` links MPICH; the ``mpich`` wheel ships ``mpiexec`` beside the Python
interpreter). Every rank runs the same driver (:func:`grandata.sim.simulate`) -- each
LAMMPS command is collective -- with three differences, all here:

* **Frames are gathered to rank 0** (:meth:`ParallelLayer.snapshot_into`): each rank packs
  its own atoms (id, image flags, position, velocity, [spin]) and its own contacts (the
  ``compute pair/local`` rows of the pairs it owns, each pair listed once under LAMMPS'
  ``newton on``) and ``MPI_Gatherv`` brings them into rank 0's slot of the recorder's ring;
  the recorder (:mod:`grandata.sim.recorder`, its writer process) runs on rank 0 only and
  orders them by particle, exactly as it orders one rank's local arrays. The file format is
  therefore the same as a 1-rank run's.
* **Reductions** (kinetic and elastic energy, fastest particle, the top wall's position,
  the owned-atom count) are summed over the ranks (``MPI_Allreduce``).
* **Files are rank 0's**: every decision that depends on the file system (does the output,
  a checkpoint, a cached state exist?) is taken on rank 0 and broadcast
  (:meth:`Ranks.decide`); only rank 0 renames restart files, writes metadata and the run.

A run on N ranks is a different realization of the same dynamics: the forces on each atom
are summed in another order, the last bits differ and the chaotic flow amplifies them, so
its frames are not those of a 1-rank run -- its statistics are (measured in
``benchmarks/results/mpi.md``: slip rate and stick frequency of a 2-rank run within the
scatter of 1-rank runs of several seeds). A frame gathered from N ranks right after a
restart is bit for bit the 1-rank frame (tests/sim/test_mpi_ranks.py).

One difference is LAMMPS' own and worth knowing: ``compute pair/local`` evaluates the
contact force of a pair at output time from the current positions and velocities, and the
velocity of a *ghost* atom (an image owned by another rank, or across the periodic
boundary) is the one last communicated, at the half step. On one rank only the pairs across
the periodic boundary see it; on N ranks the pairs across the sub-domain boundaries too, so
their stored ``fn`` differs in its damping part (measured on a 60-disk layer: 7 of 61
pairs, by ~1e-3 of fn, positions identical to the last bit). The dynamics are not affected:
the forces that move the atoms are computed during the step, when every velocity, ghosts
included, is the half-step one.

Launch: ``grandata simulate SCENE -o RUN.nc --ranks N`` (re-runs itself under the wheel's
``mpiexec -n N``), or ``mpiexec -n N grandata simulate SCENE -o RUN.nc`` / ``srun -n N ...``
with any launcher of the same MPI. A script calling :func:`grandata.sim.simulate` works the
same under ``mpiexec -n N python script.py`` (every rank must call it).

The serial path never imports mpi4py: :func:`world` is ``None`` unless the process was
started by an MPI launcher with more than one rank (its environment says so).
"""
from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from grandata.sim.frames import Slot
from grandata.sim.layer import Layer

__all__ = ["Ranks", "SERIAL", "world", "world_size_from_env", "ParallelLayer",
           "FollowerSink", "layer_class", "mpiexec", "launch"]

T = TypeVar("T")

#: environment variables in which MPI launchers state the number of ranks
_SIZE_VARS = ("PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "MV2_COMM_WORLD_SIZE",
              "MPI_LOCALNRANKS")


def world_size_from_env(env: dict[str, str] | None = None) -> int:
    """The number of MPI ranks this process was launched with (1 when not under MPI)."""
    env = os.environ if env is None else env
    for var in _SIZE_VARS:
        try:
            n = int(env.get(var, ""))
        except ValueError:
            continue
        if n >= 1:
            return n
    return 1


class Ranks:
    """The ranks of a run: who is the root, and how rank 0's decisions reach the others.

    ``comm`` is an ``mpi4py`` communicator, or None for a 1-rank run (:data:`SERIAL`),
    where every method is the trivial one.
    """

    def __init__(self, comm: Any = None) -> None:
        self.comm = comm
        self.rank = int(comm.Get_rank()) if comm is not None else 0
        self.size = int(comm.Get_size()) if comm is not None else 1

    @property
    def root(self) -> bool:
        """True on rank 0 (the rank that writes)."""
        return self.rank == 0

    def decide(self, fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
        """``fn(*args, **kwargs)`` on rank 0, its result (or its exception) on every rank.

        An exception raised this way is raised on every rank (marked
        ``grandata_collective = True``), so that all of them stop together.
        """
        if self.comm is None:
            return fn(*args, **kwargs)
        out: tuple[str, Any] = ("ok", None)
        if self.root:
            try:
                out = ("ok", fn(*args, **kwargs))
            except Exception as exc:
                out = ("error", exc)
        out = self.comm.bcast(out, root=0)
        if out[0] == "error":
            exc = out[1]
            exc.grandata_collective = True
            raise exc
        return out[1]

    def barrier(self) -> None:
        if self.comm is not None:
            self.comm.Barrier()

    def sum(self, x: float) -> float:
        if self.comm is None:
            return x
        from mpi4py import MPI

        return float(self.comm.allreduce(x, op=MPI.SUM))

    def abort(self, code: int = 1) -> None:
        """End every rank (after an error on some ranks only: the others wait in a collective)."""
        if self.comm is not None and self.size > 1:
            sys.stdout.flush()
            sys.stderr.flush()
            self.comm.Abort(code)


#: the ranks of a run without MPI
SERIAL = Ranks(None)


@lru_cache(maxsize=1)
def world() -> Ranks:
    """The ranks of this process: :data:`SERIAL` unless launched on several MPI ranks."""
    if world_size_from_env() <= 1:
        return SERIAL
    from grandata.sim.engine import load_lammps

    load_lammps()  # libmpi first (RTLD_GLOBAL), so that mpi4py and LAMMPS share it
    try:
        from mpi4py import MPI
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError(f"grandata simulate on several MPI ranks needs mpi4py "
                          f"(pip install mpi4py): {exc}") from exc
    comm = MPI.COMM_WORLD
    return Ranks(comm) if comm.Get_size() > 1 else SERIAL


def layer_class() -> type[Layer]:
    """:class:`Layer` on one rank, :class:`ParallelLayer` on several."""
    return ParallelLayer if world().size > 1 else Layer


class ParallelLayer(Layer):
    """A :class:`Layer` whose atoms and contacts are spread over the MPI ranks.

    Every method is collective (all ranks call it, in the same order); the per-atom
    results are gathered or reduced so that each rank sees the values of the whole layer,
    and :meth:`snapshot_into` gathers a frame into rank 0's slot.
    """

    def __init__(self, scene: Any, lmp: Any) -> None:
        self.ranks = world()
        self._counts = np.zeros(self.ranks.size, dtype=np.int64)
        super().__init__(scene, lmp)

    # ------------------------------------------------------------------ gathering
    def _allgather_by_id(self, columns: list[np.ndarray], ids: np.ndarray) -> np.ndarray:
        """Rows of every rank's local ``columns`` (float64), placed by id, on every rank."""
        local = np.empty((ids.size, len(columns) + 1))
        local[:, 0] = ids
        for k, c in enumerate(columns, start=1):
            local[:, k] = c
        parts = self.ranks.comm.allgather(local)
        rows = np.concatenate(parts)
        out = np.empty((self.n, len(columns)))
        out[rows[:, 0].astype(np.int64) - 1] = rows[:, 1:]
        return out

    def _static(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nl = self._direct.nlocal()
        ids = self.lmp.numpy.extract_atom("id")[:nl]
        cols = [np.asarray(self.lmp.numpy.extract_atom(name)[:nl], dtype=np.float64)
                for name in ("radius", "rmass", "type")]
        allv = self._allgather_by_id(cols, ids)
        return allv[:, 0].copy(), allv[:, 1].copy(), allv[:, 2].astype(np.int32)

    def _atom_view(self, name: str) -> np.ndarray:
        """As :meth:`Layer._atom_view`, rebuilt also when the view is shorter than the atoms
        owned now (atoms migrate between ranks: ``nmax`` may grow in place)."""
        view = super()._atom_view(name)
        if view.shape[0] < self._direct.nlocal():
            self._views.pop(name, None)  # sized for an older nmax: extract it again
            view = super()._atom_view(name)
        return view

    @property
    def nlocal(self) -> int:
        """Number of atoms owned by all the ranks together (== ``n`` unless atoms were lost)."""
        return int(self.ranks.sum(float(self._direct.nlocal())))

    def snapshot_into(self, slot: Slot | None) -> None:
        """Gather the current state of every rank into ``slot`` (rank 0; None elsewhere).

        The atoms come rank after rank, each rank's in its local order (the assembler
        orders them by id); the contacts likewise (each pair once: LAMMPS' ``newton on``).
        """
        from mpi4py import MPI

        comm = self.ranks.comm
        nl = self._direct.nlocal()
        omega = slot.omega is not None if slot is not None else self._omega
        k = 7 if omega else 6
        atoms = np.empty((nl, k))
        atoms[:, 0] = self._atom_view("id")[:nl]
        atoms[:, 1] = self._atom_view("image")[:nl]
        atoms[:, 2:4] = self._atom_view("x")[:nl, :2]
        atoms[:, 4:6] = self._atom_view("v")[:nl, :2]
        if omega:
            atoms[:, 6] = self._atom_view("omega")[:nl, 2]
        forces = self._direct.local_array(b"contacts", 2)
        pairs = self._direct.local_array(b"pairs", 2)
        if pairs.shape[0] != forces.shape[0]:  # pragma: no cover - LAMMPS guarantees it
            raise RuntimeError(f"LAMMPS listed {forces.shape[0]} contact forces but "
                               f"{pairs.shape[0]} contact pairs")
        contacts = np.concatenate([pairs, forces], axis=1) if len(pairs) else np.empty((0, 4))
        mine = np.array([nl, contacts.shape[0]], dtype=np.int64)
        counts = np.empty((self.ranks.size, 2), dtype=np.int64) if self.ranks.root else None
        comm.Gather(mine, counts, root=0)
        if not self.ranks.root:
            comm.Gatherv(atoms, None, root=0)
            comm.Gatherv(contacts, None, root=0)
            return
        na, nc = counts[:, 0], counts[:, 1]
        if int(na.sum()) != self.n:
            raise RuntimeError(f"the ranks own {int(na.sum())} atoms, expected {self.n} "
                               f"(lost atoms?)")
        total_c = int(nc.sum())
        if total_c > slot.pairs.shape[0]:
            raise ValueError(f"compute contacts: {total_c} rows, more than the "
                             f"{slot.pairs.shape[0]} contact slots per frame")
        buf_a = self._buffer("atoms", (self.n, k))
        buf_c = self._buffer("contacts", (max(total_c, 1), 4))
        comm.Gatherv(atoms, [buf_a, na * k, _displs(na * k), MPI.DOUBLE], root=0)
        comm.Gatherv(contacts, [buf_c, nc * 4, _displs(nc * 4), MPI.DOUBLE], root=0)
        slot.ids[:] = buf_a[:, 0]
        slot.image[:] = buf_a[:, 1]
        slot.xy[:] = buf_a[:, 2:4]
        slot.v[:] = buf_a[:, 4:6]
        if omega:
            slot.omega[:] = buf_a[:, 6]
        slot.pairs[:total_c] = buf_c[:total_c, :2]
        slot.forces[:total_c] = buf_c[:total_c, 2:]
        self._fill_header(slot, total_c)

    _omega = False  # whether follower ranks pack the spins (set by FollowerSink)

    def _buffer(self, name: str, shape: tuple[int, int]) -> np.ndarray:
        bufs = self.__dict__.setdefault("_bufs", {})
        b = bufs.get(name)
        if b is None or b.shape[0] < shape[0] or b.shape[1] != shape[1]:
            b = bufs[name] = np.empty((max(shape[0], 16), shape[1]))
        return b[: shape[0]]

    # ------------------------------------------------------------------ reductions
    def kinetic_energy(self) -> float:
        return self.ranks.sum(super().kinetic_energy())

    def elastic_energy(self) -> float:
        return self.ranks.sum(super().elastic_energy())

    def max_speed(self) -> float:
        from mpi4py import MPI

        # NaN if a velocity of this rank is not finite; 0 for a rank without atoms
        mine = super().max_speed() if self._direct.nlocal() else 0.0
        bad = self.ranks.comm.allreduce(int(mine != mine), op=MPI.MAX)
        top = self.ranks.comm.allreduce(0.0 if mine != mine else mine, op=MPI.MAX)
        return float("nan") if bad else float(top)

    def wall_position(self) -> tuple[float, float]:
        nl = self._direct.nlocal()
        ids = self.lmp.numpy.extract_atom("id")[:nl] - 1
        xa = self.lmp.numpy.extract_atom("x")[:nl]
        img = self.lmp.numpy.extract_atom("image")[:nl]
        ix = (img.astype(np.int64) & self._imgmask) - self._imgmax
        top = (ids >= self.top.start) & (ids < self.top.stop)
        sx = float(np.sum(xa[top, 0] + ix[top] * self.width))
        sy = float(np.sum(xa[top, 1]))
        nt = self.top.stop - self.top.start
        return self.ranks.sum(sx) / nt, self.ranks.sum(sy) / nt

    def contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Contacts of the whole layer, on every rank (gathered)."""
        forces = self._direct.local_array(b"contacts", 2)
        pairs = self._direct.local_array(b"pairs", 2)
        rows = np.concatenate(self.ranks.comm.allgather(np.concatenate([pairs, forces], axis=1)
                                                          if len(pairs) else np.empty((0, 4))))
        ij = rows[:, :2].astype(np.int64) - 1
        return ij[:, 0], ij[:, 1], rows[:, 2], rows[:, 3]

    def write_restart(self, path: str | os.PathLike) -> Path:
        """Write the state (collective; rank 0 writes the file and renames it)."""
        p = Path(path)
        tmp = p.with_name(p.name + ".tmp")
        self.lmp.command(f"write_restart {os.fspath(tmp)}")
        if self.ranks.root:
            os.replace(tmp, p)
        self.ranks.barrier()
        return p


def _displs(counts: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)


class FollowerSink:
    """The sink of ranks > 0: each frame is a contribution to rank 0's gather, nothing more.

    ``frames_done`` is -1 so that these ranks never prune checkpoints (rank 0 does).
    """

    finalize_s = 0.0
    finalize_cpu = 0.0
    child_cpu = 0.0
    frames_done = -1

    def __init__(self, layer: ParallelLayer, omega: bool) -> None:
        self.layer = layer
        layer._omega = omega

    def put(self, f: int) -> None:
        self.layer.snapshot_into(None)

    def close(self) -> None:
        pass

    def abort(self) -> None:
        pass


def mpiexec() -> str:
    """The MPI launcher of this environment: the ``mpich`` wheel's ``mpiexec`` beside the
    interpreter (it matches the libmpi LAMMPS links), else one on ``PATH``."""
    here = Path(sys.executable).parent / "mpiexec"
    if here.exists():
        return str(here)
    found = shutil.which("mpiexec") or shutil.which("mpirun")
    if not found:
        raise FileNotFoundError("no mpiexec next to the Python interpreter nor on PATH: "
                                'pip install "lammps[mpi]" (it brings MPICH and its mpiexec), '
                                "or launch with your cluster's MPI launcher (srun, mpirun)")
    return found


def launch(ranks: int, argv: list[str], *, env: dict[str, str] | None = None) -> int:
    """Run ``python -m grandata.cli ARGV`` on ``ranks`` MPI ranks; return its exit code."""
    import subprocess

    if ranks < 1:
        raise ValueError(f"--ranks: must be >= 1, got {ranks}")
    cmd = [mpiexec(), "-n", str(int(ranks)), sys.executable, "-m", "grandata.cli", *argv]
    e = dict(os.environ if env is None else env)
    root = str(Path(__file__).resolve().parents[2])
    e["PYTHONPATH"] = os.pathsep.join([root] + [p for p in [e.get("PYTHONPATH")] if p])
    return subprocess.call(cmd, env=e)
