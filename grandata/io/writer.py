"""Streaming, crash-safe writer of raw runs (schema ``grandata-raw``).

Design
------
HDF5-based netCDF files can be left unreadable when a process is killed in the middle of a
write (the B-tree and superblock are updated in place). A DEM run lasts hours, so the writer
never has an open, half-written file that it cannot afford to lose:

* while the run is going, every completed chunk of ``chunk_frames`` frames is written as its
  own small netCDF file ``RUN.nc.parts/part-NNNNNN.nc``: first to ``*.tmp``, then fsync'ed and
  renamed, so a part is either complete or absent. ``RUN.nc.parts/static.nc`` holds the
  per-particle variables, the global attributes and the writer's settings;
* :meth:`RunWriter.close` merges the parts, chunk by chunk (memory stays bounded by one
  chunk), into ``RUN.nc.tmp`` with the final encoding, fsyncs it, renames it to ``RUN.nc``
  and only then removes the parts. ``RUN.nc`` therefore appears only when complete;
* a killed run leaves ``RUN.nc.parts/``: :func:`grandata.io.open_run` opens it (every frame of
  every completed chunk) and :meth:`RunWriter.resume` continues it.

Frames of a chunk that was still being filled when the process was killed are lost (at most
``chunk_frames - 1`` frames); an exception inside a ``with RunWriter(...)`` block flushes them
as a short part before it propagates, so a Python-level failure loses nothing.
"""
from __future__ import annotations

import datetime as _dt
import os
import shutil
from contextlib import ExitStack
from pathlib import Path
from typing import Any
from collections.abc import Iterable, Mapping

import netCDF4
import numpy as np

from grandata import units as _units
from grandata.io.atomic import (atomic_output, atomic_replace, output_lock, temp_path,
                                write_errors)
from grandata.io.verify import validate_written
from grandata.schema import load_schema, parts_dir

__all__ = ["RunWriter", "parts_dir", "OPTIONAL_VARIABLES"]

#: optional per-frame variables of the raw schema, by name
OPTIONAL_VARIABLES = ("vx", "vy", "omega", "ft")
_PARTICLE_FRAME = ("x", "y", "vx", "vy", "omega")
_WALL_FRAME = ("wall_x", "wall_y", "wall_vx", "wall_vy", "spring_x")
_CONTACT_FRAME = ("contact_i", "contact_j", "fn", "ft")
_COMPRESSION = {"zlib": True, "complevel": 4, "shuffle": True}
_MERGE_CACHE_BYTES = 4 * 2**20


def _fill_value(spec: Mapping[str, Any]) -> Any:
    fv = spec.get("fill_value")  # None: no fill value
    return np.nan if fv == "NaN" else fv


def _define(nc: netCDF4.Dataset, name: str, spec: Mapping[str, Any], chunksizes=None,
            compress: bool = True, scales: Mapping[str, Any] | None = None) -> netCDF4.Variable:
    kw: dict[str, Any] = {}
    if compress:
        kw.update(_COMPRESSION)
    if chunksizes is not None:
        kw["chunksizes"] = chunksizes
    fv = _fill_value(spec)
    var = nc.createVariable(name, np.dtype(spec["dtype"]), tuple(spec["dims"]),
                            fill_value=fv if fv is not None else False, **kw)
    var.set_auto_mask(False)
    var.setncatts(cf_attrs(spec))
    if name == "time":  # CF time: values in tau_c, packed to seconds (schema 1.2)
        var.set_auto_maskandscale(False)
        var.setncatts(_units.time_attrs(scales))
    return var


#: CF attributes a schema entry puts on its variable, in this order
_CF_KEYS = ("standard_name", "units", "calendar", "units_metadata", "grandata_unit",
            "long_name", "axis", "valid_min", "flag_values", "flag_meanings", "comment")


def cf_attrs(spec: Mapping[str, Any]) -> dict[str, Any]:
    """The attributes of a variable declared by its schema entry (typed as the variable)."""
    attrs: dict[str, Any] = {}
    dtype = np.dtype(spec["dtype"])
    for key in _CF_KEYS:
        if key not in spec:
            continue
        val = spec[key]
        if key in ("flag_values", "valid_min"):
            val = np.asarray(val, dtype=dtype)
        attrs[key] = val
    return attrs


class RunWriter:
    """Append frames of a DEM run to a netCDF file of the raw schema, chunk by chunk.

    Parameters
    ----------
    path
        Final file name (``RUN.nc``). It must not exist: inputs are never overwritten.
    radius, mass, role
        Per-particle arrays of length N (``role``: 0 system, 1 bottom wall, 2 top wall).
    attrs
        Global attributes: every scene parameter required by ``data_schema/raw.json``
        (``k_n, k_t, mu, mu_wall, e_n, dt, output_every, pressure, v_spring, k_spring,
        box_width, periodic_x``), ``source`` and optionally ``history``; ``Conventions`` and
        ``grandata_schema`` are set by the writer.
    max_contacts
        Size of the padded ``contact`` dimension. A frame with more contacts raises.
    optional
        Optional variables this run stores, among ``vx, vy, omega, ft``. A scene that does not
        ask for them does not store them; :meth:`append` then ignores them if given.
    chunk_frames
        Frames per time chunk, both in the part files and in the final file.
    top_wall
        Whether the run has a rigid top wall whose trajectory (``wall_x, wall_y, wall_vx,
        wall_vy``) is stored. Default: True if some particle has role 2. A run without one
        (a pile under gravity, a free surface) is a valid run: the force-network measures
        need no wall, only ``v_x`` does.
    spring
        Whether the spring anchor ``spring_x`` is stored (default: ``top_wall``).
    lock
        Hold the lock of ``path`` (:func:`grandata.io.atomic.output_lock`) from here to
        :meth:`close`: a second writer of the same run is refused. ``False`` when the caller
        holds it already in another process (the recorder's writer process).

    Notes
    -----
    Contacts are given unpadded, in any order and orientation; the writer stores them with
    ``i < j``, sorted by ``(i, j)``, padded with ``-1`` (ids) and NaN (forces). Use as a
    context manager: a clean exit finalizes ``RUN.nc``; an exception keeps the part files
    (including the frames of the unfinished chunk) so that the run can be opened or resumed.
    """

    def __init__(self, path: str | os.PathLike, *, radius: np.ndarray, mass: np.ndarray,
                 role: np.ndarray, attrs: Mapping[str, Any], max_contacts: int,
                 optional: Iterable[str] = (), chunk_frames: int = 100,
                 top_wall: bool | None = None, spring: bool | None = None,
                 lock: bool = True, _resume: bool = False) -> None:
        self.path = Path(path)
        self._lock = ExitStack()
        self._own_lock = bool(lock)
        if lock:
            self._lock.enter_context(output_lock(self.path))
        try:
            self._setup(radius, mass, role, attrs, max_contacts, optional, chunk_frames,
                        top_wall, spring, _resume)
        except BaseException:
            self._lock.close()
            raise

    def _setup(self, radius, mass, role, attrs, max_contacts, optional, chunk_frames,
               top_wall, spring, _resume) -> None:
        self.parts = parts_dir(self.path)
        self.schema = load_schema("raw")
        self.optional = tuple(o for o in OPTIONAL_VARIABLES if o in set(optional))
        unknown = set(optional) - set(OPTIONAL_VARIABLES)
        if unknown:
            raise ValueError(f"RunWriter: unknown optional variable(s) {sorted(unknown)}; "
                             f"choose among {OPTIONAL_VARIABLES}")
        self.radius = np.asarray(radius, dtype=np.float64)
        self.mass = np.asarray(mass, dtype=np.float64)
        self.role = np.asarray(role, dtype=np.int8)
        self.n_particles = int(self.radius.shape[0])
        for name, arr in (("mass", self.mass), ("role", self.role)):
            if arr.shape != (self.n_particles,):
                raise ValueError(f"RunWriter: '{name}' has shape {arr.shape}, expected "
                                 f"({self.n_particles},) like 'radius'")
        if int(max_contacts) < 1:
            raise ValueError(f"RunWriter: max_contacts must be >= 1, got {max_contacts}")
        if int(chunk_frames) < 1:
            raise ValueError(f"RunWriter: chunk_frames must be >= 1, got {chunk_frames}")
        self.max_contacts = int(max_contacts)
        self.chunk_frames = int(chunk_frames)
        self.top_wall = bool(np.any(self.role == 2)) if top_wall is None else bool(top_wall)
        self.spring = self.top_wall if spring is None else bool(spring)
        if self.top_wall and not np.any(self.role == 2):
            raise ValueError("RunWriter: top_wall=True but no particle has role 2 (top wall)")
        self.attrs = _units.global_attrs(attrs)
        self.attrs.update(dict(attrs))
        missing = [k for k, s in self.schema["global_attributes"].items()
                   if k not in self.attrs and s.get("required", True)
                   and k not in ("Conventions", "grandata_schema", "history")]
        if missing:
            raise ValueError(f"RunWriter: missing global attribute(s) {missing} (required by "
                             f"data_schema/raw.json)")
        self.attrs["Conventions"] = "CF-1.11"
        self.attrs.setdefault("title", f"grandata raw run: {self.attrs.get('scene') or self.attrs.get('source') or 'a DEM run'}")
        self.attrs["grandata_schema"] = f"{self.schema['name']} {self.schema['version']}"
        self._buffer: list[dict[str, Any]] = []
        self._closed = False
        if _resume:
            self._parts_list = sorted(self.parts.glob("part-*.nc"))
            self.frames_done = sum(self._part_len(p) for p in self._parts_list)
            self._last_time = self._read_last_time()
            return
        if self.path.exists():
            raise FileExistsError(f"{self.path}: exists; grandata never overwrites a file "
                                  f"(remove it or choose another name)")
        if self.parts.exists():
            raise FileExistsError(f"{self.parts}: an unfinished run is there; continue it "
                                  f"with grandata simulate SCENE -o {self.path} --resume, or "
                                  f"replace it with --force")
        with write_errors(self.parts):
            self.parts.mkdir(parents=True)
        self._parts_list = []
        self.frames_done = 0
        self._last_time = -np.inf
        self._write_static()

    # ------------------------------------------------------------------ set-up / resume
    def _wall_vars(self) -> tuple[str, ...]:
        return (_WALL_FRAME[:4] if self.top_wall else ()) + (_WALL_FRAME[4:] if self.spring else ())

    def _frame_vars(self) -> list[str]:
        names = ["x", "y"] + [v for v in ("vx", "vy", "omega") if v in self.optional]
        names += list(self._wall_vars()) + ["n_contacts", "contact_i", "contact_j", "fn"]
        if "ft" in self.optional:
            names.append("ft")
        return names

    def _write_static(self) -> None:
        with write_errors(self.parts / "static.nc"):
            tmp = temp_path(self.parts / "static.nc")  # unique, created O_EXCL
            with netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
                nc.createDimension("particle", self.n_particles)
                spec = self.schema["variables"]
                for name, arr in (("particle", np.arange(self.n_particles, dtype=np.int32)),
                                  ("radius", self.radius), ("mass", self.mass),
                                  ("role", self.role)):
                    _define(nc, name, spec[name], compress=False)[:] = arr
                nc.setncatts({k: self._attr(v) for k, v in self.attrs.items()})
                nc.setncatts({"_writer_max_contacts": self.max_contacts,
                              "_writer_chunk_frames": self.chunk_frames,
                              "_writer_optional": ",".join(self.optional),
                              "_writer_walls": f"{int(self.top_wall)}{int(self.spring)}"})
            atomic_replace(tmp, self.parts / "static.nc")

    @staticmethod
    def _attr(v: Any) -> Any:
        if isinstance(v, bool):
            return int(v)
        return v

    @classmethod
    def resume(cls, path: str | os.PathLike, *, lock: bool = True) -> RunWriter:
        """Reopen the unfinished run of ``path`` to append more frames.

        ``frames_done`` then says how many frames are already safe on disk; the caller
        restarts its engine from the state of that frame. ``lock`` as for the constructor.
        """
        with output_lock(path) if lock else ExitStack():
            return cls._resume(path, lock)

    @classmethod
    def _resume(cls, path: str | os.PathLike, lock: bool) -> RunWriter:
        parts = parts_dir(path)
        static = parts / "static.nc"
        if not static.exists():
            if Path(path).exists():
                raise FileExistsError(f"{path}: the run is already complete; nothing to resume")
            raise FileNotFoundError(f"{parts}: no unfinished run to resume")
        with netCDF4.Dataset(static) as nc:
            nc.set_auto_mask(False)
            attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
            radius = nc["radius"][:]
            mass = nc["mass"][:]
            role = nc["role"][:]
        max_contacts = int(attrs.pop("_writer_max_contacts"))
        chunk_frames = int(attrs.pop("_writer_chunk_frames"))
        optional = [o for o in str(attrs.pop("_writer_optional")).split(",") if o]
        walls = str(attrs.pop("_writer_walls", "11"))  # parts of older versions: both
        # leftovers of a kill during a part write
        for tmp in [*parts.glob("*.tmp"), *parts.glob("*.tmp-*")]:
            tmp.unlink()
        return cls(path, radius=radius, mass=mass, role=role, attrs=attrs,
                   max_contacts=max_contacts, optional=optional, chunk_frames=chunk_frames,
                   top_wall=walls[0] == "1", spring=walls[1] == "1", lock=lock, _resume=True)

    @staticmethod
    def _part_len(p: Path) -> int:
        with netCDF4.Dataset(p) as nc:
            return len(nc.dimensions["time"])

    def _read_last_time(self) -> float:
        if not self._parts_list:
            return -np.inf
        with netCDF4.Dataset(self._parts_list[-1]) as nc:
            nc.set_auto_maskandscale(False)  # the stored tau_c, not the CF seconds
            return float(nc["time"][-1])

    @property
    def last_time(self) -> float:
        """Time of the last frame appended (``-inf`` before the first)."""
        return self._last_time

    # ------------------------------------------------------------------ appending
    def append(self, *, time: float, x: np.ndarray, y: np.ndarray,
               contact_i: np.ndarray, contact_j: np.ndarray, fn: np.ndarray,
               wall_x: float | None = None, wall_y: float | None = None,
               wall_vx: float | None = None, wall_vy: float | None = None,
               spring_x: float | None = None,
               ft: np.ndarray | None = None, vx: np.ndarray | None = None,
               vy: np.ndarray | None = None, omega: np.ndarray | None = None) -> None:
        """Append one output frame; write a part file when a chunk is complete."""
        if self._closed:
            raise RuntimeError(f"{self.path}: writer is closed")
        time = float(time)
        if not np.isfinite(time) or time <= self._last_time:
            raise ValueError(f"{self.path}: frame {self.frames_done + len(self._buffer)}: time "
                             f"{time} is not finite and after the previous frame "
                             f"({self._last_time})")
        frame: dict[str, Any] = {"time": time}
        n = self.n_particles
        given = {"x": x, "y": y, "vx": vx, "vy": vy, "omega": omega}
        for name in ("x", "y") + tuple(v for v in ("vx", "vy", "omega") if v in self.optional):
            arr = given[name]
            if arr is None:
                raise ValueError(f"{self.path}: '{name}' is stored by this run but missing "
                                 f"from the frame at time {time}")
            arr = np.asarray(arr, dtype=np.float64)
            if arr.shape != (n,):
                raise ValueError(f"{self.path}: '{name}' has shape {arr.shape}, expected ({n},)")
            frame[name] = arr.copy()
        walls = {"wall_x": wall_x, "wall_y": wall_y, "wall_vx": wall_vx, "wall_vy": wall_vy,
                 "spring_x": spring_x}
        for name in self._wall_vars():
            if walls[name] is None:
                raise ValueError(f"{self.path}: '{name}' is stored by this run (top_wall="
                                 f"{self.top_wall}, spring={self.spring}) but missing from the "
                                 f"frame at time {time}")
            frame[name] = float(walls[name])
        ci = np.asarray(contact_i, dtype=np.int64).ravel()
        cj = np.asarray(contact_j, dtype=np.int64).ravel()
        fnn = np.asarray(fn, dtype=np.float64).ravel()
        ftt = None
        if "ft" in self.optional:
            if ft is None:
                raise ValueError(f"{self.path}: 'ft' is stored by this run but missing from "
                                 f"the frame at time {time}")
            ftt = np.asarray(ft, dtype=np.float64).ravel()
        nc_ = ci.shape[0]
        for name, arr in (("contact_j", cj), ("fn", fnn), ("ft", ftt)):
            if arr is not None and arr.shape[0] != nc_:
                raise ValueError(f"{self.path}: '{name}' has {arr.shape[0]} entries but "
                                 f"contact_i has {nc_} (frame at time {time})")
        if nc_ > self.max_contacts:
            raise ValueError(f"{self.path}: frame at time {time} has {nc_} contacts, more than "
                             f"max_contacts={self.max_contacts}")
        # oriented here; sorted by (i, j) for the whole chunk at once in _stack (one
        # vectorized sort per part file instead of one per frame)
        frame["n_contacts"] = nc_
        frame["contact_i"] = np.minimum(ci, cj)
        frame["contact_j"] = np.maximum(ci, cj)
        frame["fn"] = fnn.copy()
        if ftt is not None:
            frame["ft"] = ftt.copy()
        self._buffer.append(frame)
        self._last_time = time
        if len(self._buffer) >= self.chunk_frames:
            self.flush()

    def flush(self) -> None:
        """Write the buffered frames (if any) as one complete part file."""
        if not self._buffer:
            return
        frames, self._buffer = self._buffer, []
        k = len(self._parts_list)
        final = self.parts / f"part-{k:06d}.nc"
        tmp = None
        with write_errors(final):
            try:
                tmp = temp_path(final)  # unique, created O_EXCL
                self._write_frames(tmp, frames, compress=False)
                atomic_replace(tmp, final)
            except BaseException:
                if tmp is not None:
                    tmp.unlink(missing_ok=True)
                self._buffer = frames + self._buffer  # not on disk: keep them
                raise
        self._parts_list.append(final)
        self.frames_done += len(frames)

    def _write_frames(self, path: Path, frames: list[dict[str, Any]], compress: bool) -> None:
        spec = self.schema["variables"]
        t = len(frames)
        with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
            nc.createDimension("time", None)
            nc.createDimension("particle", self.n_particles)
            nc.createDimension("contact", self.max_contacts)
            _define(nc, "time", spec["time"], chunksizes=(max(t, 1),), compress=compress,
                    scales=self.attrs)[:] = [f["time"] for f in frames]
            block = self._stack(frames)
            for name in self._frame_vars():
                dims = spec[name]["dims"]
                chunks = (max(t, 1),) + tuple(len(nc.dimensions[d]) for d in dims[1:])
                _define(nc, name, spec[name], chunksizes=chunks, compress=compress)[:] = block[name]

    def _stack(self, frames: list[dict[str, Any]]) -> dict[str, np.ndarray]:
        t, c = len(frames), self.max_contacts
        out: dict[str, np.ndarray] = {}
        counts = np.array([f["n_contacts"] for f in frames], dtype=np.int64)
        # the contacts of every frame sorted by (frame, i, j) in one sort (the order of a
        # per-frame lexsort((j, i)), repeated pairs kept in their given order), then
        # scattered into the padded (time, contact) block
        k = np.repeat(np.arange(t, dtype=np.int64), counts)
        lo = np.concatenate([f["contact_i"] for f in frames])
        hi = np.concatenate([f["contact_j"] for f in frames])
        n = self.n_particles
        order = None
        if k.shape[0] and lo.min() >= 0 and hi.max() < n and t * n * n < 2**62:
            # the same permutation as the lexsort below, several times faster: one int64
            # key; an unstable sort is the same permutation when the keys are distinct
            key = (k * n + lo) * n + hi
            order = np.argsort(key)
            sk = key[order]
            if not bool((sk[1:] > sk[:-1]).all()):
                order = np.argsort(key, kind="stable")  # repeated pairs: keep their order
        if order is None:
            order = np.lexsort((hi, lo, k))
        # flat (time, contact) index of each sorted contact: frame k, slot 0, 1, ...
        flat = np.arange(k.shape[0], dtype=np.int64) + (k * c - (np.cumsum(counts) - counts)[k])
        for name in self._frame_vars():
            if name in _PARTICLE_FRAME:
                out[name] = np.stack([f[name] for f in frames])
            elif name in _WALL_FRAME:
                out[name] = np.array([f[name] for f in frames], dtype=np.float64)
            elif name == "n_contacts":
                out[name] = counts.astype(np.int32)
            else:
                fill = -1 if name in ("contact_i", "contact_j") else np.nan
                dtype = np.int32 if name in ("contact_i", "contact_j") else np.float64
                arr = np.full((t, c), fill, dtype=dtype)
                if name == "contact_i":
                    vals = lo
                elif name == "contact_j":
                    vals = hi
                else:
                    vals = np.concatenate([f[name] for f in frames])
                arr.reshape(-1)[flat] = vals[order].astype(dtype, copy=False)
                out[name] = arr
        return out

    # ------------------------------------------------------------------ finishing
    def close(self, history: str | None = None) -> Path:
        """Flush, merge the parts into ``RUN.nc`` (atomically) and remove the parts.

        Returns the path of the finished file.
        """
        if self._closed:
            return self.path
        self.flush()
        if self.frames_done == 0:
            raise ValueError(f"{self.path}: no frame was appended; nothing to finalize "
                             f"(the parts folder {self.parts} is kept)")
        if self.path.exists():
            raise FileExistsError(f"{self.path}: exists; grandata never overwrites a file")
        spec = self.schema["variables"]
        stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
        line = f"{stamp}: written by grandata.io.RunWriter ({self.frames_done} frames)"
        hist = self.attrs.get("history", "")
        hist = (hist + "\n" if hist else "") + line + ("\n" + history if history else "")
        # the lock is ours (re-entrant) or, lock=False, the recording process's
        with atomic_output(self.path, lock=self._own_lock) as tmp:
            self._merge(tmp, spec, hist)
            validate_written(tmp, self.path)  # nothing invalid is put in place
        shutil.rmtree(self.parts)
        self._closed = True
        self._lock.close()
        return self.path

    def _merge(self, tmp: Path, spec: Mapping[str, Any], hist: str) -> None:
        """Write every part, chunk by chunk, into ``tmp`` with the final encoding."""
        with netCDF4.Dataset(tmp, "w", format="NETCDF4") as nc:
            nc.createDimension("time", None)
            nc.createDimension("particle", self.n_particles)
            nc.createDimension("contact", self.max_contacts)
            cf = self.chunk_frames
            _define(nc, "time", spec["time"], chunksizes=(cf,), scales=self.attrs)
            for name, arr in (("particle", np.arange(self.n_particles, dtype=np.int32)),
                              ("radius", self.radius), ("mass", self.mass), ("role", self.role)):
                _define(nc, name, spec[name])[:] = arr
            for name in self._frame_vars():
                dims = spec[name]["dims"]
                chunks = (cf,) + tuple(len(nc.dimensions[d]) for d in dims[1:])
                var = _define(nc, name, spec[name], chunksizes=chunks)
                # HDF5's default per-variable chunk cache grows with the file while merging
                # (598 MiB at 20,000 demo frames); chunks are written once, in order
                var.set_var_chunk_cache(_MERGE_CACHE_BYTES, 101, 1.0)
            attrs = {k: self._attr(v) for k, v in self.attrs.items()}
            attrs["history"] = hist
            nc.setncatts(attrs)
            start = 0
            for part in self._parts_list:
                with netCDF4.Dataset(part) as src:
                    src.set_auto_maskandscale(False)
                    n = len(src.dimensions["time"])
                    for name in ["time"] + self._frame_vars():
                        nc[name][start:start + n] = src[name][:]
                start += n

    def __enter__(self) -> RunWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            # keep everything done so far readable and resumable
            try:
                self.flush()
            finally:
                self._closed = True
                self._lock.close()

    def release(self) -> None:
        """Release the lock of an unfinished run (its parts stay for :meth:`resume`)."""
        self._lock.close()
