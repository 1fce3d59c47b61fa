"""Export a raw run for ParaView: a PVD time series of VTK PolyData (``.vtp``) files.

``grandata export RUN.nc --to vtp -o OUT.pvd`` (or
:func:`grandata.io.export.export_run`) writes ``OUT.pvd``, the collection ParaView opens as
one time series (its ``timestep`` is the run's time in tau_c), and one ``.vtp`` file per
frame in the folder ``OUT_frames/`` beside it (:func:`frames_dir`), written by VTK's own
``vtkXMLPolyDataWriter`` (binary, zlib-compressed). Each frame holds:

* **points**: the particles at ``(x, y, 0)`` -- the run is 2D, and the field data
  ``grandata_dimension = 2`` says so -- each also a vertex cell, so that ParaView's
  *Surface* representation shows them;
* **point data**: ``radius`` (for the *Point Gaussian* or *Glyph* "scale by radius"),
  ``role`` (0 system, 1 bottom wall, 2 top wall), ``type`` (1/2 small/large disk, 3/4
  bottom/top wall: :func:`grandata.io.export.particle_types`), ``fn_sum`` and
  ``coordination`` of the force network, and ``velocity`` when the run stores ``vx``/``vy``;
* **lines**: the contact network, one line cell per contact ``(i, j)`` (as the run lists
  them), with the cell data ``fn`` (the normal force; 0 on the vertex cells) and
  ``periodic`` (1 for a contact across the periodic x boundary, drawn through the box);
* **field data**: ``TimeValue`` (the frame's time in tau_c) and ``frame`` (its index).

VTK comes from the ``vtk`` package (``pip install grandata[vtk]``; the test extras
include it); without it, ``--to vtp`` says so in one line.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Any
from collections.abc import Callable, Iterator
from xml.sax.saxutils import quoteattr

import numpy as np

__all__ = ["frames_dir", "write_vtp", "vtk_module"]


def frames_dir(out: str | os.PathLike) -> Path:
    """Folder of the ``.vtp`` frames of ``OUT.pvd``: ``OUT_frames/`` beside it."""
    p = Path(out)
    return p.with_name(p.stem + "_frames")


def vtk_module() -> Any:
    """The VTK modules the writer needs, or an ImportError naming what to install."""
    try:
        from vtkmodules import vtkCommonCore, vtkCommonDataModel, vtkIOXML  # noqa: F401
        from vtkmodules.util import numpy_support  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"--to vtp needs VTK ({exc}): pip install 'grandata[vtk]' "
                          f"(or pip install vtk)") from None
    import vtkmodules

    return vtkmodules


def _polydata(st: dict[str, Any], x: np.ndarray, y: np.ndarray, net: tuple, vel: Any,
              time: float, frame: int, width: float) -> Any:
    from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData

    n = st["n"]
    ci, cj, fn, fsum, coord = net
    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(np.ascontiguousarray(np.column_stack([x, y, np.zeros(n)])),
                             deep=True))
    pd = vtkPolyData()
    pd.SetPoints(pts)

    def cells(conn: np.ndarray, size: int) -> Any:
        ca = vtkCellArray()
        k = conn.size // size
        offsets = np.arange(0, (k + 1) * size, size, dtype=np.int64)
        ca.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True),
                   numpy_to_vtkIdTypeArray(np.ascontiguousarray(conn, dtype=np.int64),
                                           deep=True))
        return ca

    pd.SetVerts(cells(np.arange(n, dtype=np.int64), 1))
    pd.SetLines(cells(np.column_stack([ci, cj]).ravel(), 2))

    def add(target: Any, name: str, values: np.ndarray) -> None:
        arr = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
        arr.SetName(name)
        target.AddArray(arr)

    point = pd.GetPointData()
    add(point, "radius", st["radius"])
    add(point, "role", st["role"].astype(np.int32))
    add(point, "type", st["type"].astype(np.int32))
    add(point, "fn_sum", fsum)
    add(point, "coordination", coord.astype(np.int32))
    if vel is not None:
        add(point, "velocity", np.column_stack(vel))
    point.SetActiveScalars("radius")
    cell = pd.GetCellData()  # verts first, then lines (vtkPolyData's cell order)
    add(cell, "fn", np.concatenate([np.zeros(n), fn]))
    across = (np.abs(x[ci] - x[cj]) > width / 2) if st["periodic"] else np.zeros(ci.size, bool)
    add(cell, "periodic", np.concatenate([np.zeros(n, np.int8), across.astype(np.int8)]))
    field = pd.GetFieldData()
    add(field, "TimeValue", np.array([time]))
    add(field, "frame", np.array([frame], dtype=np.int64))
    add(field, "grandata_dimension", np.array([2], dtype=np.int32))
    return pd


def write_vtp(ds: Any, sel: range, paths: list[Path], tick: Callable[[int], Any], *,
              static: Callable[[Any], dict[str, Any]],
              frames: Callable[[Any, range], Iterator[tuple[int, Any]]],
              network: Callable[[Any, int], tuple], final_pvd: Path) -> None:
    """Write the PVD (``paths[0]``) and its frames (into the folder ``paths[1]``).

    ``static``, ``frames``, ``network`` are the export module's readers (one frame at a
    time, chunk by chunk); ``final_pvd`` is where the PVD lands, so that its references to
    the frames folder are relative to it.
    """
    vtk_module()
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    st = static(ds)
    folder = paths[1]
    folder.mkdir(parents=True, exist_ok=True)
    rel = frames_dir(final_pvd).name
    entries = []
    for f, fr in frames(ds, sel):
        x = np.asarray(fr["x"].values, dtype=np.float64)
        y = np.asarray(fr["y"].values, dtype=np.float64)
        vel = None
        if st["velocities"]:
            vel = [np.asarray(fr["vx"].values), np.asarray(fr["vy"].values), np.zeros(st["n"])]
        t = float(fr["time"].values)
        pd = _polydata(st, x, y, network(fr, st["n"]), vel, t, f, st["width"])
        name = f"frame_{f:07d}.vtp"
        w = vtkXMLPolyDataWriter()
        w.SetFileName(str(folder / name))
        w.SetInputData(pd)
        w.SetDataModeToAppended()
        w.SetCompressorTypeToZLib()
        if w.Write() != 1:
            raise OSError(f"{folder / name}: VTK could not write the frame")
        entries.append(f'    <DataSet timestep="{t!r}" group="" part="0" '
                       f'file={quoteattr(rel + "/" + name)}/>')
        tick(1)
    note = ("grandata export: time in tau_c, lengths in d (the run's units); 2D: z = 0")
    paths[0].write_text('<?xml version="1.0"?>\n'
                        f"<!-- {note} -->\n"
                        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
                        "  <Collection>\n" + "\n".join(entries) + "\n  </Collection>\n"
                        "</VTKFile>\n")
