"""Export a raw run to the files particle tools read: extended XYZ, LAMMPS dump, AMBER NetCDF.

``grandata export RUN.nc --to extxyz|lammps-dump|amber-nc|vtp -o OUT [--slice START:STOP]``
(or :func:`export_run`) writes the frames of a run so that OVITO (all three formats), ASE
(extended XYZ, AMBER NetCDF) and MDAnalysis (LAMMPS dump, AMBER NetCDF) open them. The run
is read one time chunk at a time, so a long run never sits in memory.

What every format carries, per particle: the position (z = 0: the run is 2D), the
``radius``, a LAMMPS-style ``type`` (1 small and 2 large system disk, 3 bottom-wall and
4 top-wall particle: grandata's convention, :data:`grandata.io.lammps_dump.DEFAULT_TYPES`,
so that an exported dump ingests back), the grandata ``role`` (0 system, 1 bottom wall,
2 top wall), the velocity when the run stores ``vx``/``vy``, and, per frame, the force
network reduced to the particle: ``fn_sum`` (sum of the normal forces of its contacts) and
``coordination`` (its number of contacts). The network itself, as bonds, goes where the
format allows it:

* ``lammps-dump``: ``OUT`` is a ``dump custom`` text file (``id type radius x y z [vx vy vz]
  role fn_sum coordination``) and ``OUT`` with ``.contacts`` before its suffix a ``dump
  local`` file of the contacts at the same steps (``c_pairs[1] c_pairs[2] c_forces[1]``:
  the two atom ids and ``fn``) -- the pair of files ``grandata ingest lammps`` reads and
  that OVITO loads as bonds;
* ``extxyz``: one file, a frame per block, ``Lattice`` and ``pbc`` from the box,
  ``Time`` and ``dimension=2`` per frame, ``species`` by type (:data:`SPECIES`: H, He small
  and large disks, Li, Be bottom and top wall, so that tools keep the types);
  per-particle columns only (the format has no bonds);
* ``vtp``: for ParaView, ``OUT.pvd`` and one VTK PolyData file per frame in
  ``OUT_frames/``: points with radius, role, type, the force network as lines
  (:mod:`grandata.io.vtk_export`);
* ``amber-nc``: the AMBER NetCDF trajectory convention 1.0 (netCDF-3 64-bit offset, which
  MDAnalysis requires): ``coordinates``, ``cell_lengths``/``cell_angles``, ``time``,
  ``velocities``, plus per-atom ``radius``, ``type``, ``role`` and per-frame ``fn_sum``,
  ``coordination`` (ASE and OVITO read those extra variables).

Positions are the run's, with z = 0; the box is ``[0, L)`` in x (periodic if the run is)
and spans every particle in y. MDAnalysis moves a LAMMPS dump's box origin to 0, so there
its y is relative to the box's lower bound (stated in the dump's ``BOX BOUNDS``).

Units: the files hold the run's own numbers, in the paper's units d (length) and tau_c
(time). Formats that name a unit (AMBER: "angstrom", "picosecond") get the names their
readers require, and every file says in its header that the numbers are in d and tau_c
(1 d = 1.27 cm, tau_c = 1.25e-3 s in the paper; see :mod:`grandata.units`).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterator

import numpy as np

__all__ = ["FORMATS", "export_run", "parse_frames", "contacts_path", "particle_types",
           "SPECIES"]

#: format name -> default file suffix
FORMATS: dict[str, str] = {"extxyz": ".extxyz", "lammps-dump": ".dump", "amber-nc": ".nc",
                           "vtp": ".pvd"}


def parse_frames(text: str | None, n_frames: int) -> range:
    """``"START:STOP[:STEP]"`` (Python slice rules, negative from the end) -> frame range.

    Raises
    ------
    ValueError
        On a malformed selection or one that selects no frame.
    """
    if text is None or text == "":
        return range(n_frames)
    parts = str(text).split(":")
    if len(parts) not in (2, 3):
        raise ValueError(f"--slice {text!r}: expected START:STOP or START:STOP:STEP")
    try:
        vals = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise ValueError(f"--slice {text!r}: START, STOP and STEP must be integers") from None
    if len(vals) == 3 and vals[2] is not None and vals[2] <= 0:
        raise ValueError(f"--slice {text!r}: STEP must be > 0")
    sel = range(n_frames)[slice(*vals)]
    if len(sel) == 0:
        raise ValueError(f"--slice {text!r} selects no frame of the {n_frames} in the run")
    return sel


def contacts_path(out: str | os.PathLike) -> Path:
    """Where ``lammps-dump`` writes the contacts: ``run.dump`` -> ``run.contacts.dump``."""
    p = Path(out)
    return p.with_name(p.stem + ".contacts" + (p.suffix or ".dump"))


#: extxyz species of each type: the element of atomic number = type (ASE and OVITO read
#: them as particle types; 1 H small disk, 2 He large disk, 3 Li bottom wall, 4 Be top wall)
SPECIES: dict[int, str] = {1: "H", 2: "He", 3: "Li", 4: "Be"}


def particle_types(radius: np.ndarray, role: np.ndarray) -> np.ndarray:
    """LAMMPS-style types: 1 small / 2 large system disk, 3 bottom wall, 4 top wall."""
    radius = np.asarray(radius, dtype=float)
    role = np.asarray(role)
    sysm = role == 0
    small = radius[sysm].min() if sysm.any() else radius.min()
    t = np.where(np.isclose(radius, small, rtol=1e-9), 1, 2).astype(np.int32)
    t[role == 1] = 3
    t[role == 2] = 4
    return t


def _frame_blocks(ds: Any, frames: range) -> Iterator[tuple[int, Any]]:
    """(frame index, one loaded frame) for the selected frames, reading chunk by chunk."""
    chunks = ds["x"].chunks[0] if ds["x"].chunks else (ds.sizes["time"],)
    starts = np.concatenate([[0], np.cumsum(chunks)])
    wanted = np.asarray(frames)
    for a, b in zip(starts[:-1], starts[1:]):
        idx = wanted[(wanted >= a) & (wanted < b)]
        if idx.size == 0:
            continue
        block = ds.isel(time=idx).load()
        for k, f in enumerate(idx):
            yield int(f), block.isel(time=k)


def _network(fr: Any, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Contacts of a frame (i, j, fn) and per particle: sum of fn, number of contacts."""
    nc = int(fr["n_contacts"].values)
    ci = np.asarray(fr["contact_i"].values[:nc], dtype=np.int64)
    cj = np.asarray(fr["contact_j"].values[:nc], dtype=np.int64)
    fn = np.asarray(fr["fn"].values[:nc], dtype=np.float64)
    fsum = np.bincount(ci, fn, minlength=n) + np.bincount(cj, fn, minlength=n)
    coord = (np.bincount(ci, minlength=n) + np.bincount(cj, minlength=n)).astype(np.int32)
    return ci, cj, fn, fsum, coord


def _y_bounds(ds: Any) -> tuple[float, float]:
    """A y extent that holds every particle of the run (walls included)."""
    r = float(np.max(ds["radius"].values))
    ymin = float(ds["y"].min().values) - r
    ymax = float(ds["y"].max().values) + r
    return ymin, ymax


def _header_note(ds: Any) -> str:
    d = ds.attrs.get("grandata_unit_d", "0.0127 m")
    t = ds.attrs.get("grandata_unit_tau_c", "0.00125 s")
    return (f"grandata export of {Path(str(ds.encoding.get('source', 'a run'))).name}: lengths "
            f"in d (1 d = {d}), time in tau_c (1 tau_c = {t}), forces in m d/tau_c^2")


def export_run(run: str | os.PathLike | Any, out: str | os.PathLike, fmt: str, *,
               frames: str | range | None = None, overwrite: bool = False,
               progress: bool = False) -> list[Path]:
    """Export a raw run for OVITO, ASE, MDAnalysis (see the module docstring).

    Parameters
    ----------
    run
        ``RUN.nc`` (opened lazily with :func:`grandata.open_run`) or an open raw dataset.
    out
        Output file. ``lammps-dump`` also writes :func:`contacts_path` of it.
    fmt
        ``"extxyz"``, ``"lammps-dump"`` or ``"amber-nc"``.
    frames
        ``"START:STOP[:STEP]"`` or a range of frame indices (default: every frame).
    overwrite
        Replace existing outputs (the input is never replaced).
    progress
        Show a progress bar over the frames.

    Returns
    -------
    list of Path
        The files written (each appears under its name only when complete).
    """
    from grandata.io.netcdf import open_run

    if fmt not in FORMATS:
        raise ValueError(f"unknown export format {fmt!r}; choose among {', '.join(FORMATS)}")
    from contextlib import ExitStack

    from grandata.io.atomic import atomic_output
    from grandata.io.inputs import check_stage
    from grandata.schema import validate

    ds = open_run(run, stage="raw") if isinstance(run, (str, os.PathLike)) else run
    src = ds.encoding.get("source")
    check_stage(ds, "raw", src)
    sel = frames if isinstance(frames, range) else parse_frames(frames, ds.sizes["time"])
    if len(sel):
        # every frame exported is checked first (the contacts, finite positions, ...)
        validate(ds, full=range(sel.start, sel[-1] + 1), kind="raw")
    out = Path(out)
    targets = [out] + ([contacts_path(out)] if fmt == "lammps-dump" else [])
    if fmt == "vtp":  # ParaView: OUT.pvd and its frames in OUT_frames/ (grandata.io.vtk_export)
        from grandata.io import vtk_export

        vtk_export.vtk_module()  # before any output: say what is missing
        targets.append(vtk_export.frames_dir(out))

        def writer(ds: Any, sel: range, paths: list[Path], tick: Callable[[int], Any]) -> None:
            vtk_export.write_vtp(ds, sel, paths, tick, static=_static, frames=_frame_blocks,
                                 network=_network, final_pvd=out)
    else:
        writer = {"extxyz": _write_extxyz, "lammps-dump": _write_lammps,
                  "amber-nc": _write_amber}[fmt]
    from grandata.progress import tqdm

    bar = tqdm(total=len(sel), unit="frame", desc=f"export {fmt}", disable=not progress,
               mininterval=0.5)
    with ExitStack() as stack, bar:
        # each output locked, written to a unique temporary name, renamed when all are done
        tmps = [stack.enter_context(atomic_output(t, overwrite=overwrite,
                                                  inputs=[src] if src else [],
                                                  folder=t.name.endswith("_frames")
                                                  and fmt == "vtp"))
                for t in targets]
        writer(ds, sel, tmps, bar.update)
    return targets


def _static(ds: Any) -> dict[str, Any]:
    radius = np.asarray(ds["radius"].values, dtype=np.float64)
    role = np.asarray(ds["role"].values, dtype=np.int32)
    return {"n": radius.size, "radius": radius, "role": role,
            "type": particle_types(radius, role), "width": float(ds.attrs["box_width"]),
            "periodic": bool(int(ds.attrs.get("periodic_x", 1))),
            "velocities": "vx" in ds.variables and "vy" in ds.variables,
            "ybounds": _y_bounds(ds), "zhalf": float(np.max(ds["radius"].values))}


def _velocity(fr: Any, n: int) -> list[np.ndarray]:
    """vx, vy and vz = 0 of a frame (runs that store particle velocities)."""
    return [np.asarray(fr["vx"].values), np.asarray(fr["vy"].values), np.zeros(n)]


def _step_of(ds: Any, fr: Any) -> int:
    dt = float(ds.attrs.get("dt", 0) or 0)
    t = float(fr["time"].values)
    return int(round(t / dt)) if dt > 0 else int(round(t))


# ------------------------------------------------------------------------ extended XYZ
def _write_extxyz(ds: Any, sel: range, paths: list[Path], tick: Callable[[int], Any]) -> None:
    st = _static(ds)
    n, w = st["n"], st["width"]
    ylo, yhi = st["ybounds"]
    zh = st["zhalf"]
    props = "species:S:1:pos:R:3:radius:R:1:type:I:1:role:I:1"
    if st["velocities"]:
        props += ":velo:R:3"
    props += ":fn_sum:R:1:coordination:I:1"
    pbc = f'pbc="{"T" if st["periodic"] else "F"} F F"'
    note = _header_note(ds).replace('"', "'")
    row = "%s %.17g %.17g %.17g %.17g %d %d" + (" %.17g %.17g %.17g" if st["velocities"] else "") \
        + " %.17g %d"
    species = np.array([SPECIES[t] for t in st["type"]], dtype=object)
    with open(paths[0], "w") as fh:
        for f, fr in _frame_blocks(ds, sel):
            x = np.asarray(fr["x"].values)
            y = np.asarray(fr["y"].values)
            _, _, _, fsum, coord = _network(fr, n)
            lattice = f'Lattice="{w!r} 0.0 0.0 0.0 {yhi - ylo!r} 0.0 0.0 0.0 {2 * zh!r}"'
            fh.write(f"{n}\n{lattice} Origin=\"0.0 {ylo!r} {-zh!r}\" Properties={props} {pbc} "
                     f"Time={float(fr['time'].values)!r} frame={f} dimension=2 "
                     f"comment=\"{note}\"\n")
            data = [species, x, y, np.zeros(n), st["radius"], st["type"], st["role"]]
            if st["velocities"]:
                data += _velocity(fr, n)
            data += [fsum, coord]
            np.savetxt(fh, np.column_stack(data), fmt=row)
            tick(1)


# ------------------------------------------------------------------------ LAMMPS dump
# duplicates: kept: extxyz and LAMMPS rows have each format's own columns and order.
def _write_lammps(ds: Any, sel: range, paths: list[Path], tick: Callable[[int], Any]) -> None:
    st = _static(ds)
    n, w = st["n"], st["width"]
    ylo, yhi = st["ybounds"]
    zh = st["zhalf"]
    pb = "pp" if st["periodic"] else "ff"
    cols = "id type radius x y z" + (" vx vy vz" if st["velocities"] else "") + \
        " role fn_sum coordination"
    ids = np.arange(1, n + 1)
    fmt_row = "%d %d %.17g %.17g %.17g %.17g" + (" %.17g %.17g %.17g" if st["velocities"] else "") \
        + " %d %.17g %d"
    with open(paths[0], "w") as fa, open(paths[1], "w") as fc:
        for _f, fr in _frame_blocks(ds, sel):
            step = _step_of(ds, fr)
            box = (f"ITEM: BOX BOUNDS {pb} ff pp\n0 {w!r}\n{ylo!r} {yhi!r}\n{-zh!r} {zh!r}\n")
            fa.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{n}\n{box}ITEM: ATOMS {cols}\n")
            ci, cj, fn, fsum, coord = _network(fr, n)
            data = [ids, st["type"], st["radius"], np.asarray(fr["x"].values),
                    np.asarray(fr["y"].values), np.zeros(n)]
            if st["velocities"]:
                data += _velocity(fr, n)
            data += [st["role"], fsum, coord]
            np.savetxt(fa, np.column_stack(data), fmt=fmt_row)
            fc.write(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ENTRIES\n{ci.size}\n{box}"
                     f"ITEM: ENTRIES c_pairs[1] c_pairs[2] c_forces[1]\n")
            if ci.size:
                np.savetxt(fc, np.column_stack([ci + 1, cj + 1, fn]), fmt="%d %d %.17g")
            tick(1)


# ------------------------------------------------------------------------ AMBER NetCDF
def _write_amber(ds: Any, sel: range, paths: list[Path], tick: Callable[[int], Any]) -> None:
    """The AMBER trajectory: its header and variables, then one record a frame."""
    import netCDF4

    st = _static(ds)
    n, w = st["n"], st["width"]
    ylo, yhi = st["ybounds"]
    zh = st["zhalf"]
    with netCDF4.Dataset(paths[0], "w", format="NETCDF3_64BIT_OFFSET") as nc:
        _amber_header(nc, ds, n)
        v = _amber_variables(nc, st)
        k = 0
        for _f, fr in _frame_blocks(ds, sel):
            v["time"][k] = float(fr["time"].values)
            xyz = np.column_stack([np.asarray(fr["x"].values), np.asarray(fr["y"].values),
                                   np.zeros(n)])
            v["coordinates"][k] = xyz
            v["cell_lengths"][k] = [w, yhi - ylo, 2 * zh]
            v["cell_origin"][k] = [0.0, ylo, -zh]
            v["cell_angles"][k] = [90.0, 90.0, 90.0]
            if st["velocities"]:
                v["velocities"][k] = np.column_stack(_velocity(fr, n))
            _, _, _, fsum, coord = _network(fr, n)
            v["fn_sum"][k] = fsum
            v["coordination"][k] = coord
            k += 1
            tick(1)


def _amber_header(nc: Any, ds: Any, n: int) -> None:
    """The AMBER convention's global attributes, dimensions and label variables."""
    import grandata

    nc.Conventions = "AMBER"
    nc.ConventionVersion = "1.0"
    nc.program = "grandata"
    nc.programVersion = grandata.__version__
    nc.title = _header_note(ds) + (
        "; AMBER names its units 'angstrom' and 'picosecond': here they stand for d and tau_c")
    nc.application = "granular DEM (2D disks)"
    nc.createDimension("frame", None)
    nc.createDimension("spatial", 3)
    nc.createDimension("atom", n)
    nc.createDimension("cell_spatial", 3)
    nc.createDimension("cell_angular", 3)
    nc.createDimension("label", 5)
    nc.createVariable("spatial", "S1", ("spatial",))[:] = np.array(list("xyz"), "S1")
    nc.createVariable("cell_spatial", "S1", ("cell_spatial",))[:] = np.array(list("abc"), "S1")
    ang = nc.createVariable("cell_angular", "S1", ("cell_angular", "label"))
    ang[:] = np.array([list(s.ljust(5)) for s in ("alpha", "beta", "gamma")], "S1")


def _amber_variables(nc: Any, st: dict[str, Any]) -> dict[str, Any]:
    """The per-frame variables (by name) and the static ones (written here)."""
    v: dict[str, Any] = {}
    t = v["time"] = nc.createVariable("time", "f4", ("frame",))
    t.units = "picosecond"
    t.grandata_unit = "tau_c"
    crd = v["coordinates"] = nc.createVariable("coordinates", "f4", ("frame", "atom", "spatial"))
    crd.units = "angstrom"
    crd.grandata_unit = "d"
    v["cell_lengths"] = nc.createVariable("cell_lengths", "f8", ("frame", "cell_spatial"))
    v["cell_lengths"].units = "angstrom"
    v["cell_angles"] = nc.createVariable("cell_angles", "f8", ("frame", "cell_angular"))
    v["cell_angles"].units = "degree"
    v["cell_origin"] = nc.createVariable("cell_origin", "f8", ("frame", "cell_spatial"))
    v["cell_origin"].units = "angstrom"
    if st["velocities"]:
        vel = v["velocities"] = nc.createVariable("velocities", "f4", ("frame", "atom", "spatial"))
        vel.units = "angstrom/picosecond"
        vel.grandata_unit = "d tau_c-1"
    rad = nc.createVariable("radius", "f8", ("atom",))
    rad.units = "angstrom"
    rad.grandata_unit = "d"
    rad[:] = st["radius"]
    nc.createVariable("type", "i4", ("atom",))[:] = st["type"]
    nc.createVariable("role", "i4", ("atom",))[:] = st["role"]
    fs = v["fn_sum"] = nc.createVariable("fn_sum", "f8", ("frame", "atom"))
    fs.long_name = "sum of the normal forces of the particle's contacts"
    fs.grandata_unit = "m d tau_c-2"
    co = v["coordination"] = nc.createVariable("coordination", "i4", ("frame", "atom"))
    co.long_name = "number of contacts of the particle"
    return v
