"""Read LAMMPS text dumps (atoms + contacts) into a raw grandata run.

Users who run LAMMPS themselves bring two files written at the same time steps::

    compute forces all pair/local force p4 cutoff radius
    compute pairs  all property/local patom1 patom2 cutoff radius
    dump atoms    all custom 10 atoms.dump id type radius x y vx vy omegaz
    dump contacts all local  10 contacts.dump c_pairs[1] c_pairs[2] c_forces[1] c_forces[2]
    dump_modify atoms    format float %.17g     # optional: exact values
    dump_modify contacts format float %.17g

and ``grandata ingest lammps atoms.dump contacts.dump -o RUN.nc --scene SCENE.toml
--spring-x0 X0`` (or :func:`ingest_lammps`) streams them, frame by frame, into a
:class:`grandata.io.RunWriter` (the dumps are never held whole in memory; ``.gz`` files are
read transparently).

What is read
------------
* atoms (``dump custom``): ``id``, ``type``, ``x``, ``y`` are required; ``radius`` (or
  ``diameter``), ``mass`` (default: disks of uniform areal density, ``m = (r / r_small)^2``
  with ``r_small`` the smallest radius), ``vx``, ``vy``, ``omegaz`` (stored as ``omega``)
  if present; ``xu`` or ``ix`` for the unwrapped top-wall position. Particle index
  = rank of the LAMMPS id (ids 1..N give indices 0..N-1). Positions are shifted so that the
  box starts at 0 and x is wrapped into ``[0, L)``.
* roles from atom types (``types`` mapping; grandata's convention by default: 1, 2 system,
  3 bottom wall, 4 top wall).
* contacts (``dump local``): particle ids ``i``, ``j``, normal force ``fn`` and optionally
  the tangential force magnitude ``ft``; by default the first four columns in that order,
  or named with ``contact_columns={"i": "c_pairs[1]", ...}``. LAMMPS' ``force`` of
  ``compute pair/local`` is signed: a negative (attractive) normal force, which only
  appears without ``limit_damping``, is an error unless ``clip_attractive=True``.
* top wall, if the run has one (role-2 particles): centre of mass of the role-2 particles
  (``wall_x`` unwrapped through ``xu`` / ``ix``, else by continuity between frames: the
  wall must move less than L/2 per frame), velocities from their mean ``vx``, ``vy``
  (required then). A run without a top wall (a pile under gravity, a free surface, a
  LAMMPS granular example) is a valid run: no ``wall_*`` variables are stored, ``vx`` and
  ``vy`` are optional, and the measures that need a wall (``v_x``, ``wall_x``) are left
  out, with the reason, by the later stages.
* spring anchor: not in the dumps: ``spring_x(t) = spring_x0 + v_spring t`` with
  ``t = step dt``, stored when ``spring_x0`` is given (and then ``v_spring`` is needed);
  without it the run has no ``spring_x``.
* time: ``step * dt``; ``output_every`` from the step spacing (must be constant).
* global attributes: from a loaded scene (``scene=``: :meth:`grandata.sim.Scene.attrs`, its width
  checked against the dump box) and/or ``attrs=`` (which wins).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any
from collections.abc import Iterator, Mapping

import numpy as np

from grandata.io import dump_checks as checks
from grandata.io import lammps_frames as frames
from grandata.io import lammps_input as lammps_input_mod
from grandata.io.dump_checks import DumpError
from grandata.schema import SchemaError

__all__ = ["DumpError", "AtomsFrame", "LocalFrame", "read_atoms_dump", "read_local_dump",
           "ingest_lammps", "DEFAULT_TYPES"]

#: grandata's atom-type convention: type -> role (0 system, 1 bottom wall, 2 top wall)
DEFAULT_TYPES: dict[int, int] = {1: 0, 2: 0, 3: 1, 4: 2}


@dataclass
class AtomsFrame:
    """One ``dump custom`` snapshot: time step, box and columns (sorted by atom id)."""

    step: int
    box: np.ndarray  # (3, 2) lo, hi
    periodic: tuple[bool, bool, bool]
    columns: dict[str, np.ndarray] = field(default_factory=dict)


@dataclass
class LocalFrame:
    """One ``dump local`` snapshot: time step and its columns (one entry per row)."""

    step: int
    columns: dict[str, np.ndarray] = field(default_factory=dict)
    names: list[str] = field(default_factory=list)


def _expect(fh: IO[str], prefix: str, path: Any, step: Any) -> str:
    line = fh.readline()
    if not line.startswith(prefix):
        got = line.strip() or "end of file"
        raise DumpError(f"{path}: step {step}: expected '{prefix}', got '{got[:60]}' "
                        f"(truncated or not a LAMMPS text dump?)")
    return line


def _rows(fh: IO[str], n: int, ncol: int, path: Any, step: int) -> np.ndarray:
    if n == 0:
        return np.empty((0, ncol))
    lines = []
    for _ in range(n):  # n is bounded (dump_checks.count); stop at the end of the file
        line = fh.readline()
        if not line:
            raise DumpError(f"{path}: step {step}: file ends inside the snapshot "
                            f"({len(lines)} of {n} rows)")
        lines.append(line)
    try:
        data = np.array(" ".join(lines).split(), dtype=np.float64)
    except ValueError as exc:
        raise DumpError(f"{path}: step {step}: non-numeric value in the rows ({exc})") from None
    if data.size != n * ncol:
        raise DumpError(f"{path}: step {step}: {data.size} values for {n} rows of {ncol} columns")
    return data.reshape(n, ncol)


def _snapshot_steps(fh: Any, path: str | os.PathLike) -> Iterator[int]:
    """The step of each snapshot of a dump, leaving ``fh`` just after its TIMESTEP line."""
    while True:
        line = fh.readline()
        if not line:
            return
        if not line.strip():
            continue
        if not line.startswith("ITEM: TIMESTEP"):
            raise DumpError(f"{path}: expected 'ITEM: TIMESTEP', got '{line.strip()[:60]}'")
        text = fh.readline().strip()
        try:
            yield int(text)
        except ValueError:
            raise DumpError(f"{path}: the step after 'ITEM: TIMESTEP' is {text[:40]!r}, not a "
                            f"whole number (truncated or not a LAMMPS text dump?)") from None


def read_atoms_dump(path: str | os.PathLike) -> Iterator[AtomsFrame]:
    """Iterate over the snapshots of a ``dump custom`` text file, one at a time.

    Rows are sorted by atom id. Raises :class:`DumpError` on a malformed snapshot.
    """
    with checks.open_dump(path) as fh:
        yield from _text(_atoms_snapshots(fh, path), path)


def _text(frames: Iterator[Any], path: Any) -> Iterator[Any]:
    try:
        yield from frames
    except UnicodeDecodeError as exc:
        raise DumpError(f"{path}: not a LAMMPS text dump: byte {exc.object[exc.start:exc.start + 1]!r} "
                        f"is not text (a binary dump, or a damaged file)") from None


def _atoms_snapshots(fh: IO[str], path: Any) -> Iterator[AtomsFrame]:
    for step in _snapshot_steps(fh, path):
        _expect(fh, "ITEM: NUMBER OF ATOMS", path, step)
        n = checks.count(fh.readline(), path, step, "NUMBER OF ATOMS")
        head = _expect(fh, "ITEM: BOX BOUNDS", path, step).split()[3:]
        flags = tuple(f.startswith("p") for f in head[-3:]) if len(head) >= 3 else (True,) * 3
        try:
            box = np.array([[float(v) for v in fh.readline().split()[:2]] for _ in range(3)])
            assert box.shape == (3, 2) and np.isfinite(box).all()
        except (ValueError, AssertionError):
            raise DumpError(f"{path}: step {step}: the box bounds are not 3 lines of two "
                            f"finite numbers") from None
        cols = _expect(fh, "ITEM: ATOMS", path, step).split()[2:]
        if not cols:
            raise DumpError(f"{path}: step {step}: 'ITEM: ATOMS' names no columns")
        data = _rows(fh, n, len(cols), path, step)
        frame = AtomsFrame(step=step, box=box, periodic=flags)  # type: ignore[arg-type]
        if "id" in cols:
            order = np.argsort(data[:, cols.index("id")], kind="stable")
            data = data[order]
        for k, name in enumerate(cols):
            frame.columns[name] = data[:, k]
        yield frame


def read_local_dump(path: str | os.PathLike) -> Iterator[LocalFrame]:
    """Iterate over the snapshots of a ``dump local`` text file, one at a time."""
    with checks.open_dump(path) as fh:
        yield from _text(_local_snapshots(fh, path), path)


def _local_snapshots(fh: IO[str], path: Any) -> Iterator[LocalFrame]:
    for step in _snapshot_steps(fh, path):
        _expect(fh, "ITEM: NUMBER OF ENTRIES", path, step)
        n = checks.count(fh.readline(), path, step, "NUMBER OF ENTRIES")
        _expect(fh, "ITEM: BOX BOUNDS", path, step)
        for _ in range(3):
            fh.readline()
        names = _expect(fh, "ITEM: ENTRIES", path, step).split()[2:]
        if n == 0:
            ncol = len(names)
            data = np.empty((0, ncol))
        else:
            first = fh.readline()
            ncol = len(first.split())
            if names and len(names) != ncol:
                raise DumpError(f"{path}: step {step}: header names {len(names)} columns, "
                                f"rows have {ncol}")
            rest = _rows(fh, n - 1, ncol, path, step) if n > 1 else np.empty((0, ncol))
            try:
                row = np.array(first.split(), dtype=np.float64)[None, :]
            except ValueError as exc:
                raise DumpError(f"{path}: step {step}: non-numeric value in the rows "
                                f"({exc})") from None
            data = np.vstack([row, rest])
        if not names:
            names = [f"col{k + 1}" for k in range(data.shape[1])]
        frame = LocalFrame(step=step, names=names)
        for k, name in enumerate(names):
            frame.columns[name] = data[:, k]
        yield frame


def ingest_lammps(atoms: str | os.PathLike, contacts: str | os.PathLike,
                  out: str | os.PathLike, *, scene: Any = None,
                  attrs: Mapping[str, Any] | None = None, spring_x0: float | None = None,
                  dt: float | None = None, types: Mapping[int, int] | None = None,
                  contact_columns: Mapping[str, str] | None = None,
                  clip_attractive: bool = False, chunk_frames: int = 100,
                  max_contacts: int | None = None, progress: bool = False,
                  units: str | None = None, lammps_input: str | os.PathLike | None = None,
                  bottom_wall: str | None = None, top_wall: str | None = None) -> Path:
    """Convert a LAMMPS atoms dump + contacts dump into a raw grandata run.

    Parameters
    ----------
    atoms, contacts
        The ``dump custom`` and ``dump local`` text files (``.gz`` accepted), written at the
        same time steps.
    out
        Output ``RUN.nc`` (must not exist; written through :class:`RunWriter`).
    scene
        A loaded scene (:func:`grandata.config.load_scene`, or anything with the
        :meth:`grandata.sim.Scene.attrs` and ``geometry`` of one) giving the run's
        parameters (global attributes, ``dt``, ``v_spring``); its width must match the dump
        box. The io layer never reads scene files itself: load the scene first.
    attrs
        Global attributes to set or override (every attribute the raw schema requires must
        come from ``scene`` or ``attrs``).
    spring_x0
        Spring anchor at step 0 (d); the dumps do not contain it. None: no spring is
        stored (runs without a spring, or whose spring is unknown).
    dt
        Time step (default: ``attrs["dt"]`` or the scene's).
    types
        Atom type -> role (default :data:`DEFAULT_TYPES`).
    contact_columns
        Which dump-local columns hold ``i``, ``j``, ``fn`` (and ``ft``); default: the first
        four, in that order.
    clip_attractive
        Set negative normal forces to 0 instead of refusing the file.
    chunk_frames
        Frames per time chunk of the output.
    max_contacts
        Contact slots per frame (default ``3 N``).
    progress
        Show a progress bar.
    units
        The run's LAMMPS unit system (``lj``, ``si``, ``real``, ...); default: the input
        script's ``units``, else the scene's (the paper's units), else LAMMPS' own default
        ``lj`` -- and the file says which it was (:mod:`grandata.io.lammps_input`).
    lammps_input
        The LAMMPS input script of the run: its ``units``, ``timestep`` (when no ``dt``)
        and ``group`` commands are read.
    bottom_wall, top_wall
        Atom ids of the walls (``"1,5,8-12"``, ``"@FILE"``, ``"group:NAME"``:
        :func:`grandata.io.lammps_input.parse_ids`); they take role 1 / 2 whatever their
        type.

    Returns
    -------
    Path
        The finished file.

    Raises
    ------
    DumpError
        Malformed dumps, mismatched steps, unknown atoms or types, negative forces.
    ValueError
        Missing parameters (``spring_x0``, ``dt``, required attributes).
    """
    for path in (atoms, contacts):  # the inputs first: a FIFO would hang
        checks.regular_dump(path)
    meta, width_scene, lin, dt = _run_meta(scene, attrs, units, lammps_input, dt)
    spring = None if spring_x0 is None else (spring_x0, _v_spring(meta))
    first = dict(width_scene=width_scene, tmap=dict(DEFAULT_TYPES if types is None else types),
                 lin=lin, walls=(bottom_wall, top_wall), contact_columns=contact_columns,
                 spring_x0=spring_x0, max_contacts=max_contacts)
    return _Ingest(out, (atoms, contacts), meta, dt, spring, first, clip_attractive,
                   chunk_frames, progress).run()


class _Ingest:
    """One ingestion: the snapshot pairs streamed into a :class:`RunWriter`."""

    def __init__(self, out: Any, paths: tuple[Any, Any], meta: dict[str, Any], dt: float,
                 spring: tuple[float, float] | None, first: dict[str, Any],
                 clip_attractive: bool, chunk_frames: int, progress: bool) -> None:
        self.out, self.paths, self.meta, self.dt, self.spring = out, paths, meta, dt, spring
        self.first, self.clip_attractive = first, clip_attractive
        self.chunk_frames, self.progress = chunk_frames, progress
        self.writer: Any = None
        self.bar: Any = None
        self.static: frames.DumpStatic | None = None
        self.prev_step: int | None = None
        self.every: int | None = None
        self.prev_wall: np.ndarray | None = None
        self.first_frame: dict[str, Any] | None = None

    def run(self) -> Path:
        """Stream every snapshot pair; on a fault of the dumps remove the partial run."""
        atoms, contacts = self.paths
        c_iter = read_local_dump(contacts)
        try:
            for af in read_atoms_dump(atoms):
                frame = self.convert(af, _paired(af, c_iter, self.paths))
                self.write(frame, af.step)
            _no_extra_contacts(c_iter, self.paths)
            return self.close()
        except (DumpError, SchemaError):
            if self.writer is not None:  # a fault of the dumps: a partial run is of no use
                self.writer.release()
                import shutil

                shutil.rmtree(self.writer.parts, ignore_errors=True)
            raise
        except BaseException:
            if self.writer is not None:
                self.writer.flush()
            raise
        finally:
            if self.bar is not None:
                self.bar.close()

    def convert(self, af: AtomsFrame, cf: LocalFrame) -> dict[str, Any]:
        """One snapshot pair, checked, as the keyword arguments of ``RunWriter.append``."""
        atoms = self.paths[0]
        ids, lo, width = _snapshot_atoms(af, atoms)
        if self.static is None:
            self.static = frames.first_snapshot(af, cf, ids, width, self.meta,
                                                paths=self.paths, **self.first)
        else:
            frames.check_same_atoms(self.static, ids, atoms, af.step)
        static = self.static
        self.every = frames.step_spacing(atoms, af.step, self.prev_step, self.every)
        x = af.columns["x"] - lo
        xw = np.mod(x, width)
        xw[xw >= width] = 0.0
        wall_x = None
        if static.has_wall:
            wall_x, self.prev_wall = frames.wall_position(af.columns, static.top, x, lo,
                                                          width, self.prev_wall)
        contacts = frames.frame_contacts(cf, static, self.paths, self.clip_attractive)
        return frames.frame_record(af, xw, contacts, static, wall_x, self.dt, self.spring)

    def write(self, frame: dict[str, Any], step: int) -> None:
        """Append a frame; the writer opens at the second (``output_every`` known then)."""
        if self.writer is None and self.every is None:
            # output_every needs the second frame: buffer the first one
            self.first_frame = frame
            self.prev_step = step
            return
        if self.writer is None:
            self.meta["output_every"] = int(self.every)
            self.open_writer()
            if self.progress:
                from grandata.progress import tqdm

                self.bar = tqdm(unit="frame", desc="ingest")
            self.writer.append(**self.first_frame)
        self.writer.append(**frame)
        if self.bar is not None:
            self.bar.update(1)
        self.prev_step = step

    def open_writer(self) -> None:
        """The run's writer, from the first snapshot's static arrays."""
        from grandata.io.writer import RunWriter

        st = self.static
        self.writer = RunWriter(self.out, radius=st.radius, mass=st.mass, role=st.role,
                                attrs=self.meta, max_contacts=st.max_contacts,
                                optional=st.optional, chunk_frames=self.chunk_frames,
                                top_wall=st.has_wall, spring=self.spring is not None)

    def close(self) -> Path:
        """Finish the file (a single snapshot: ``output_every`` 1 unless given)."""
        if self.writer is None:
            if self.prev_step is None:
                raise DumpError(f"{self.paths[0]}: no snapshot")
            # a single snapshot: output_every is unknown, use 1 and say so
            self.meta["output_every"] = int(self.meta.get("output_every") or 1)
            self.open_writer()
            self.writer.append(**self.first_frame)
        return self.writer.close()


def _run_meta(scene: Any, attrs: Mapping[str, Any] | None, units: str | None,
              lammps_input: str | os.PathLike | None, dt: float | None
              ) -> tuple[dict[str, Any], float | None, Any, float]:
    """The run's attributes from the scene and ``attrs``, the scene's width, the LAMMPS
    input read (or None) and the time step."""
    meta: dict[str, Any] = {}
    width_scene = None
    if scene is not None:
        if not (callable(getattr(scene, "attrs", None)) and hasattr(scene, "geometry")):
            raise TypeError(f"scene: expected a loaded scene (grandata.load_scene(path)), got "
                            f"{type(scene).__name__}")
        meta.update(scene.attrs())
        meta.pop("transient", None)
        width_scene = scene.geometry.width
    if attrs:
        meta.update(dict(attrs))
    lin, dt = lammps_input_mod.resolve_units(meta, units=units, lammps_input=lammps_input,
                                             has_scene=scene is not None, attrs=attrs, dt=dt)
    if dt is None:
        raise ValueError("dt: the time step is needed: give --dt, a scene with it (--scene) "
                         "or --attr dt=VALUE")
    dt = float(dt)
    meta["dt"] = dt
    return meta, width_scene, lin, dt


def _v_spring(meta: Mapping[str, Any]) -> float:
    """The spring's pulling speed, needed when a spring anchor is given."""
    if "v_spring" not in meta:
        raise ValueError("v_spring: needed for spring_x(t) = spring_x0 + v_spring t; give a "
                         "scene with it (--scene) or --attr v_spring=VALUE (or no "
                         "--spring-x0: no spring)")
    return float(meta["v_spring"])


def _paired(af: AtomsFrame, c_iter: Iterator[LocalFrame], paths: tuple[Any, Any]) -> LocalFrame:
    """The contacts snapshot of the same step as ``af``."""
    atoms, contacts = paths
    try:
        cf = next(c_iter)
    except StopIteration:
        raise DumpError(f"{contacts}: ends before step {af.step} of {atoms}") from None
    if cf.step != af.step:
        raise DumpError(f"step mismatch: {atoms} has step {af.step} where {contacts} "
                        f"has step {cf.step} (dump both every the same N steps)")
    return cf


def _snapshot_atoms(af: AtomsFrame, atoms: Any) -> tuple[np.ndarray, float, float]:
    """The atom ids (checked), the box's lower x bound and width of one snapshot."""
    cols = af.columns
    for need in ("id", "type", "x", "y"):
        if need not in cols:
            raise DumpError(f"{atoms}: step {af.step}: column {need!r} missing (have "
                            f"{list(cols)})")
    ids = checks.atom_index(cols["id"], atoms, af.step)
    checks.check_positions(atoms, af.step, ids, cols)
    lo, hi = af.box[0]
    width = hi - lo
    if not width > 0:
        raise DumpError(f"{atoms}: step {af.step}: box x bounds {lo} {hi}: empty box")
    return ids, lo, width


def _no_extra_contacts(c_iter: Iterator[LocalFrame], paths: tuple[Any, Any]) -> None:
    """The contacts dump ends with the atoms dump."""
    try:
        extra = next(c_iter)
        raise DumpError(f"{paths[1]}: has step {extra.step} after the last step of {paths[0]}")
    except StopIteration:
        pass
