"""One scene's granular layer inside a LAMMPS instance, and frame extraction through numpy.

:class:`Layer` wraps the LAMMPS Python module for everything grandata does with it: build
the layer from an initial packing or a restart file, run steps, pull a frame out as numpy
arrays indexed by particle (``index = LAMMPS id - 1``), measure energies, write restarts.
No text dump is ever written: positions, velocities and contact forces come from
``extract_atom`` / ``extract_compute`` (views of LAMMPS memory, sliced to the ``nlocal``
owned atoms and reordered by id).

Contacts are the pairs closer than ``r_i + r_j`` (``compute pair/local ... cutoff
radius``), each once, wall-wall pairs excluded; ``fn`` is LAMMPS' normal force (``force``
of ``compute pair/local``, never negative with ``limit_damping``) and ``ft`` the magnitude of
the tangential force (``p4`` of ``pair_style granular``'s ``single()``). The particle ids of
the same pairs, in the same order, come from ``compute property/local patom1 patom2 cutoff
radius`` (checked in tests/sim/test_layer.py against distances recomputed from positions).
"""
from __future__ import annotations

import ctypes
import os
import time as _time
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from grandata import schema
from grandata.sim import setup
from grandata.sim.checks import SimulationError
from grandata.sim.engine import lammps_path, new_instance
from grandata.sim.frames import Frame, FrameAssembler, RawFrame, Slot, SlotLayout
from grandata.sim.scene import Scene

__all__ = ["Layer", "Frame", "RawFrame", "FrameAssembler"]


class _Direct:
    """Thin ctypes access to LAMMPS' C library for the per-frame hot path.

    The ``lammps`` module's wrappers cost 10-40 us per call (they look up data types and
    re-set ``restype`` on every call); a frame needs about ten of them. These bind their own
    function objects (a second ``CDLL`` handle on the same library, so the module's
    ``restype`` juggling is unaffected) and read the same memory.
    """

    def __init__(self, lmp: Any, local: int, array: int, vector: int, rows: int) -> None:
        # PyDLL: these calls keep the GIL. They are short (the local computes take tens of
        # us), and every call that releases the GIL makes the LAMMPS thread wait for it
        # again, behind a writer thread (recorder='thread'; up to sys.getswitchinterval() each time)
        lib = ctypes.PyDLL(lmp.lib._name)
        self.lmp, self.h = lmp, lmp.lmp
        # the one call that releases the GIL: running steps (a writer thread works then)
        self._cmd = ctypes.CDLL(lmp.lib._name).lammps_command
        self._cmd.restype, self._cmd.argtypes = ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_char_p]
        self._has_error = lib.lammps_has_error
        self._has_error.restype, self._has_error.argtypes = ctypes.c_int, [ctypes.c_void_p]
        self._exceptions = bool(lmp.has_exceptions)
        self._ec = lib.lammps_extract_compute
        self._ec.restype, self._ec.argtypes = ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_char_p,
                                                                 ctypes.c_int, ctypes.c_int]
        self._ea = lib.lammps_extract_atom
        self._ea.restype, self._ea.argtypes = ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_char_p]
        self._eg = lib.lammps_extract_global
        self._eg.restype, self._eg.argtypes = ctypes.c_void_p, [ctypes.c_void_p, ctypes.c_char_p]
        self.local, self.array, self.vector, self.rows = local, array, vector, rows

    def command(self, cmd: str) -> None:
        """``lmp.command(cmd)`` with one GIL release (the module's wrapper has three).

        Errors are raised as the module raises them (``lmp._lammps_exception``).
        """
        self._cmd(self.h, cmd.encode())
        if self._exceptions and self._has_error(self.h):
            raise self.lmp._lammps_exception

    def nlocal(self) -> int:
        return ctypes.c_int.from_address(self._eg(self.h, b"nlocal")).value

    def ntimestep(self) -> int:
        return ctypes.c_int64.from_address(self._eg(self.h, b"ntimestep")).value

    def atom_address(self, name: bytes, two_d: bool) -> int:
        ptr = self._ea(self.h, name)
        return ctypes.c_void_p.from_address(ptr).value if two_d else ptr

    def _local(self, cid: bytes) -> tuple[int, int]:
        """Address of a local compute's first row and its number of rows (invokes it)."""
        p = self._ec(self.h, cid, self.local, self.array)
        nrows = ctypes.c_int.from_address(self._ec(self.h, cid, self.local, self.rows)).value
        if not p or nrows == 0:
            return 0, 0
        return ctypes.c_void_p.from_address(p).value, nrows

    def local_array(self, cid: bytes, ncols: int) -> np.ndarray:
        """Copy of a local compute's array (invokes the compute if not current)."""
        row0, nrows = self._local(cid)
        if nrows == 0:
            return np.empty((0, ncols))
        buf = (ctypes.c_double * (nrows * ncols)).from_address(row0)
        return np.frombuffer(buf, dtype=np.float64).reshape(nrows, ncols).copy()

    def local_array_into(self, cid: bytes, out: np.ndarray) -> int:
        """Copy a local compute's array into the first rows of ``out``; return the rows.

        ``out`` is a C-contiguous float64 ``(max_rows, ncols)`` array (a slot of the
        recorder's shared memory); more rows than it holds raise ``ValueError``.
        """
        row0, nrows = self._local(cid)
        if nrows > out.shape[0]:
            raise ValueError(f"compute {cid.decode()}: {nrows} rows, more than the "
                             f"{out.shape[0]} contact slots per frame")
        if nrows:
            ctypes.memmove(out.ctypes.data, row0, nrows * out.shape[1] * 8)
        return nrows


def _commands(lmp: Any, cmds: list[str], what: str) -> None:
    """Run LAMMPS commands; a LAMMPS error becomes a :class:`SimulationError` saying ``what``.

    The LAMMPS module raises a bare ``Exception("ERROR: ...")`` (and, when the message
    holds bytes that are not UTF-8, a ``UnicodeDecodeError``).
    """
    try:
        lmp.commands_list(cmds)
    except Exception as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise SimulationError(f"{what}: LAMMPS refused it: {text}") from exc


class Layer:
    """A scene's layer in a LAMMPS instance.

    Build it with :meth:`from_packing` (fresh, spring not started) or :meth:`from_restart`
    (a state written by :meth:`write_restart`, optionally with the spring running).

    Parameters
    ----------
    scene
        The scene (its geometry must match the atoms).
    lmp
        The LAMMPS instance (owned by the Layer: :meth:`close` closes it).
    """

    def __init__(self, scene: Scene, lmp: Any) -> None:
        self.scene = scene
        self.lmp = lmp
        g = scene.geometry
        self.n = scene.n_total
        self.width = float(g.width)
        self.top = slice(g.n_particles + g.n_wall, self.n)
        self.spring_on = False
        mod = type(lmp).__module__.split(".")[0]
        import importlib

        consts = importlib.import_module(mod)
        self._LOCAL = consts.LMP_STYLE_LOCAL
        self._ARRAY = consts.LMP_TYPE_ARRAY
        self._VECTOR = consts.LMP_TYPE_VECTOR
        self._direct = _Direct(lmp, consts.LMP_STYLE_LOCAL, consts.LMP_TYPE_ARRAY,
                               consts.LMP_TYPE_VECTOR, consts.LMP_SIZE_ROWS)
        self._imgmask = int(lmp.extract_setting("IMGMASK"))
        self._imgmax = int(lmp.extract_setting("IMGMAX"))
        self.assembler = FrameAssembler(n=self.n, width=self.width, top_start=self.top.start,
                                        top_stop=self.top.stop, imgmask=self._imgmask,
                                        imgmax=self._imgmax)
        self._views: dict[str, tuple[int | None, np.ndarray]] = {}
        self._layouts: dict[tuple[int, bool], SlotLayout] = {}
        natoms = int(lmp.get_natoms())
        if natoms != self.n:
            raise ValueError(f"LAMMPS holds {natoms} atoms but scene {scene.name!r} has "
                             f"{self.n} particles (system + 2 walls)")
        self.radius, self.mass, self.atom_type = self._static()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_packing(cls, scene: Scene, packing: setup.Packing, *, log: str | None = None) -> Layer:
        """Create the layer from an initial placement (no spring, x load zero)."""
        lmp = new_instance(log=log)
        try:
            with tempfile.TemporaryDirectory(prefix="grandata-") as tmp:
                data = setup.write_data_file(packing, Path(tmp) / "packing.data")
                _commands(lmp, setup.base_commands() + [f"read_data {lammps_path(data)}"],
                          f"scene {scene.name!r}: reading the initial packing")
            _commands(lmp, setup.interaction_commands(scene) + setup.integration_commands(scene),
                      f"scene {scene.name!r}: setting up the contact model")
            layer = cls(scene, lmp)
            layer._define_computes()
            return layer
        except BaseException:
            lmp.close()
            raise

    @classmethod
    def from_restart(cls, scene: Scene, path: str | os.PathLike, *, anchor0: float | None = None,
                     log: str | None = None) -> Layer:
        """Create the layer from a restart file; start the spring if ``anchor0`` is given."""
        lmp = new_instance(log=log)
        try:
            _commands(lmp, ["atom_modify map array", f"read_restart {lammps_path(path)}"],
                      f"scene {scene.name!r}: reading the state {os.fspath(path)}")
            _commands(lmp, setup.interaction_commands(scene) + setup.integration_commands(scene),
                      f"scene {scene.name!r}: setting up the contact model")
            layer = cls(scene, lmp)
            layer._define_computes()
            if anchor0 is not None:
                layer.start_spring(anchor0, reset=False)
            return layer
        except BaseException:
            lmp.close()
            raise

    def _define_computes(self) -> None:
        self.lmp.commands_list([
            "compute contacts all pair/local force p4 cutoff radius",
            "compute overlaps all pair/local dist cutoff radius",
            "compute pairs all property/local patom1 patom2 cutoff radius",
        ])

    def _static(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nl = self.nlocal
        idx = self._ids(nl)
        out = []
        for name in ("radius", "rmass", "type"):
            a = self.lmp.numpy.extract_atom(name)[:nl]
            b = np.empty(self.n, dtype=a.dtype)
            b[idx] = a
            out.append(b)
        return out[0].astype(np.float64), out[1].astype(np.float64), out[2].astype(np.int32)

    # ------------------------------------------------------------------ running
    @property
    def nlocal(self) -> int:
        """Number of atoms owned by this (single) process."""
        return self._direct.nlocal()

    @property
    def step(self) -> int:
        """Current LAMMPS time step."""
        return self._direct.ntimestep()

    def run(self, steps: int, *, setup_: bool = False) -> None:
        """Run ``steps`` steps; ``setup_`` forces LAMMPS' set-up phase (``pre yes``).

        Without set-up the run continues seamlessly from the previous one (``pre no``),
        as one long run would. The set-up rebuilds neighbour lists and recomputes forces
        with full-step velocities: see :mod:`grandata.sim.driver` for where it happens.
        """
        self._direct.command(f"run {int(steps)} pre {'yes' if setup_ else 'no'} post no")

    def start_spring(self, anchor0: float, *, reset: bool = True) -> None:
        """Start pulling: anchor at ``anchor0 + v_spring step dt``; ``reset`` sets step 0."""
        cmds = ["reset_timestep 0"] if reset else []
        self.lmp.commands_list(cmds + setup.spring_commands(self.scene, anchor0))
        self.spring_on = True
        self.anchor0 = float(anchor0)

    def anchor(self, step: int) -> float:
        """Spring anchor at ``step``: ``anchor0 + v_spring * step * dt``.

        The same floating-point operations, in the same order, as LAMMPS' variable
        ``anchor`` (``v + (v_spring * step) * dt``), hence the same bits (tested).
        """
        return self.anchor0 + self.scene.loading.v_spring * float(step) * self.scene.protocol.dt

    def set_drag(self, gamma: float) -> None:
        """Add (gamma > 0) or remove (0) a viscous drag on the mobile particles.

        The drag is ``-gamma v`` on translation and ``-gamma omega`` on the rotation of the
        system particles (``fix viscous`` + ``fix viscous/sphere``): without the latter,
        rattlers (particles without contacts) would spin forever.
        """
        if gamma > 0:
            self.lmp.commands_list([f"fix drag mobile viscous {gamma!r}",
                                    f"fix spindrag system viscous/sphere {gamma!r}"])
        else:
            # 'run 0' between unfix and the next 'run N pre no' (LAMMPS crashes otherwise: docs/design.md, "Simulation")
            self.lmp.commands_list(["unfix drag", "unfix spindrag", "run 0 post no"])

    def write_restart(self, path: str | os.PathLike) -> Path:
        """Write the full state (atoms, velocities, contact history) to ``path`` atomically."""
        from grandata.io.atomic import atomic_output

        p = Path(path)
        with atomic_output(p, overwrite=True, lock=False) as tmp:
            _commands(self.lmp, [f"write_restart {lammps_path(tmp)}"],
                      f"scene {self.scene.name!r}: writing the state {p}")
        return p

    def close(self) -> None:
        """Close the LAMMPS instance."""
        if self.lmp is not None:
            self.lmp.close()
            self.lmp = None

    def __enter__(self) -> Layer:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------ extraction
    def _ids(self, nl: int) -> np.ndarray:
        return self.lmp.numpy.extract_atom("id")[:nl] - 1

    def contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Current contacts: particle indices ``i, j`` and forces ``fn``, ``ft`` (unsorted)."""
        forces = self._direct.local_array(b"contacts", 2)
        pairs = self._direct.local_array(b"pairs", 2)
        if pairs.shape[0] != forces.shape[0]:  # pragma: no cover - LAMMPS guarantees it
            raise RuntimeError(f"LAMMPS listed {forces.shape[0]} contact forces but "
                               f"{pairs.shape[0]} contact pairs")
        ij = pairs.astype(np.int64) - 1
        return ij[:, 0], ij[:, 1], forces[:, 0], forces[:, 1]

    def _atom_view(self, name: str) -> np.ndarray:
        """numpy view of a per-atom array, rebuilt only when LAMMPS reallocates it."""
        addr = self._direct.atom_address(name.encode(), name in ("x", "v", "omega"))
        hit = self._views.get(name)
        if hit is not None and hit[0] == addr:
            return hit[1]
        view = self.lmp.numpy.extract_atom(name)
        self._views[name] = (addr, view)
        return view

    def slot_layout(self, max_contacts: int | None = None, *, omega: bool = False) -> SlotLayout:
        """Layout of a frame copied out by :meth:`snapshot_into` (LAMMPS' integer types).

        ``max_contacts`` defaults to :func:`grandata.schema.max_contacts` (as the
        writer's).
        """
        if max_contacts is None:
            max_contacts = schema.max_contacts(self.n)
        key = (int(max_contacts), bool(omega))
        layout = self._layouts.get(key)
        if layout is None:  # built once: snapshot() asks for it every frame
            layout = self._layouts[key] = SlotLayout(
                self.n, max_contacts, self._atom_view("id").dtype,
                self._atom_view("image").dtype, omega)
        return layout

    def snapshot(self, *, omega: bool = False) -> RawFrame:
        """Copy the current state out of LAMMPS (see :meth:`assemble`).

        Only copies, in LAMMPS' local order (:meth:`snapshot_into` a slot of its own);
        :meth:`assemble` (which does not touch LAMMPS, so it may run in another thread) turns
        it into a :class:`Frame`.
        """
        slot = self.slot_layout(omega=omega).new_slot()
        self.snapshot_into(slot)
        return slot.raw()

    def snapshot_into(self, slot: Slot) -> None:
        """Copy the current state out of LAMMPS into a slot (e.g. of the recorder's ring).

        ``slot`` has the numpy arrays ``header`` (float64: step, contacts, spring anchor,
        wall-clock time of the copy),
        ``ids``, ``image`` (LAMMPS' integer types), ``xy``, ``v`` (n, 2), ``omega`` (n,)
        or None, ``pairs`` and ``forces`` (max contacts, 2) (see
        :class:`grandata.sim.frames.SlotLayout`), with no allocation.
        """
        nl = self.nlocal
        if nl != self.n:
            raise RuntimeError(f"LAMMPS owns {nl} atoms, expected {self.n} (lost atoms?)")
        np.copyto(slot.ids, self._atom_view("id")[:nl])
        np.copyto(slot.xy, self._atom_view("x")[:nl, :2])
        np.copyto(slot.v, self._atom_view("v")[:nl, :2])
        np.copyto(slot.image, self._atom_view("image")[:nl])
        if slot.omega is not None:
            np.copyto(slot.omega, self._atom_view("omega")[:nl, 2])
        nf = self._direct.local_array_into(b"contacts", slot.forces)
        npairs = self._direct.local_array_into(b"pairs", slot.pairs)
        if npairs != nf:  # pragma: no cover - LAMMPS guarantees it
            raise RuntimeError(f"LAMMPS listed {nf} contact forces but {npairs} contact pairs")
        self._fill_header(slot, nf)

    def _fill_header(self, slot: Any, n_contacts: int) -> None:
        """The slot's header: step, number of contacts, spring anchor (NaN before the
        spring starts) and the wall-clock time the frame left LAMMPS (live latency)."""
        step = self.step
        h = slot.header
        h[0] = step
        h[1] = n_contacts
        h[2] = self.anchor(step) if self.spring_on else float("nan")
        h[3] = _time.time()

    def assemble(self, raw: RawFrame) -> Frame:
        """Turn a :class:`RawFrame` into a :class:`Frame` (:meth:`FrameAssembler.assemble`)."""
        return self.assembler.assemble(raw)

    def assemble_many(self, raws: list[RawFrame]) -> tuple[list[Frame], dict[str, np.ndarray]]:
        """Several frames at once (:meth:`FrameAssembler.assemble_many`)."""
        return self.assembler.assemble_many(raws)

    def frame(self, *, omega: bool = False) -> Frame:
        """Extract the current state as a :class:`Frame` (positions wrapped in x)."""
        return self.assemble(self.snapshot(omega=omega))

    def kinetic_energy(self) -> float:
        """Translational + rotational kinetic energy of the moving particles (m d^2/tau_c^2)."""
        nl = self._direct.nlocal()  # this process's atoms (a ParallelLayer sums the ranks)
        v = self.lmp.numpy.extract_atom("v")[:nl]
        om = self.lmp.numpy.extract_atom("omega")[:nl]
        m = self.lmp.numpy.extract_atom("rmass")[:nl]
        r = self.lmp.numpy.extract_atom("radius")[:nl]
        trans = 0.5 * np.sum(m * (v[:, 0] ** 2 + v[:, 1] ** 2))
        rot = 0.5 * np.sum(0.5 * m * r * r * om[:, 2] ** 2)
        return float(trans + rot)

    def elastic_energy(self) -> float:
        """Normal-spring energy ``sum k_n delta^2 / 2`` over the current contacts."""
        dist = self.lmp.numpy.extract_compute("overlaps", self._LOCAL, self._VECTOR)
        pairs = self.lmp.numpy.extract_compute("pairs", self._LOCAL, self._ARRAY)
        if dist is None or pairs is None or len(pairs) == 0:
            return 0.0
        dist = np.asarray(dist).reshape(-1)
        ij = pairs.astype(np.int64) - 1
        delta = self.radius[ij[:, 0]] + self.radius[ij[:, 1]] - dist
        return float(0.5 * self.scene.material.k_n * np.sum(np.clip(delta, 0, None) ** 2))

    def max_speed(self) -> float:
        """Largest particle speed (d/tau_c); NaN if any velocity is not finite."""
        v = self.lmp.numpy.extract_atom("v")[: self._direct.nlocal()]
        s2 = v[:, 0] ** 2 + v[:, 1] ** 2
        return float(np.sqrt(np.max(s2))) if np.all(np.isfinite(s2)) else float("nan")

    def wall_position(self) -> tuple[float, float]:
        """Unwrapped centre of mass ``(x, y)`` of the top wall."""
        nl = self.nlocal
        idx = self._ids(nl)
        xa = self.lmp.numpy.extract_atom("x")[:nl]
        img = self.lmp.numpy.extract_atom("image")[:nl]
        x = np.empty(self.n)
        y = np.empty(self.n)
        ix = np.empty(self.n, dtype=np.int64)
        x[idx] = xa[:, 0]
        y[idx] = xa[:, 1]
        ix[idx] = (img.astype(np.int64) & self._imgmask) - self._imgmax
        top = self.top
        return float(np.mean(x[top] + ix[top] * self.width)), float(np.mean(y[top]))
