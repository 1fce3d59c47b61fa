"""Lazy computation of the measures of a run: :func:`compute`.

Every measure is one :func:`dask.array.blockwise` task per time chunk of the run, calling
the measure's numba-backed ``*_frames`` kernel on that chunk. Pair measures (frames ``t``
and ``t + 1``) see their chunk extended by the first frame of the next chunk
(:func:`dask.array.overlap.overlap` with depth ``(0, 1)`` along ``time``, no boundary), so
chunk boundaries change nothing, and the last chunk ends with NaN. Only the raw variables
a requested measure needs enter the graph; building it reads no data.
"""
from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping
from typing import Any

import dask.array as da
import numpy as np
import xarray as xr
from dask.base import tokenize
from numpy.typing import NDArray

from grandata.measures.attrs import (
    MEASURES_SCHEMA,
    measure_attrs,
    measures_attrs,
    time_attrs,
    variable_attrs,
)
from grandata.measures.network import as_contact_block
from grandata.measures.registry import PARAM_ATTRS, Measure, get, resolve_names

__all__ = ["compute", "build_measures", "MEASURES_SCHEMA", "default_chunk_frames", "run_block",
           "measure_attrs", "measures_attrs", "time_attrs", "MeasureLeftOut"]


def _why_missing(ds: xr.Dataset, m: Measure) -> str | None:
    """Why ``ds`` cannot give measure ``m`` (None if it can): the variables it lacks."""
    from grandata.schema import SPRING_VARS, TOP_WALL_VARS

    lacking = [v for v in m.reads if v not in ds.variables]
    if not lacking:
        return None
    if set(lacking) <= set(TOP_WALL_VARS) | set(SPRING_VARS):
        return f"the run has no top wall ({', '.join(lacking)} absent)"
    return f"the run lacks {', '.join(lacking)}"


def available(ds: xr.Dataset, names: str | Iterable[str] | None = None
              ) -> tuple[tuple[str, ...], dict[str, str]]:
    """The measures among ``names`` (default: the defaults) that ``ds`` can give.

    Returns
    -------
    kept : tuple of str
        Measures whose raw variables the run has.
    left_out : dict
        Measure -> why it cannot be computed (e.g. ``v_x``: the run has no top wall).
    """
    kept, left = [], {}
    for n in resolve_names(names):
        why = _why_missing(ds, get(n))
        if why is None:
            kept.append(n)
        else:
            left[n] = why
    return tuple(kept), left

#: target size in bytes of one time chunk of the variables a measure reads
_TARGET_CHUNK_BYTES = 32 * 2**20

#: dimension name -> index letter for dask.array.blockwise
_DIM_LETTERS = {"time": "t", "contact": "c", "particle": "p"}


def _frame_error(name: str, frame: int, time: float, fault: str) -> ValueError:
    return ValueError(f"{name} of frame {frame} (time = {time:g}) {fault}")


def run_block(
    name: str,
    last_start: int,
    n_particles: int,
    params: Mapping[str, Any],
    *blocks: NDArray[Any],
) -> NDArray[np.float64]:
    """Compute measure ``name`` on one time block (called by dask for every chunk).

    Also the one kernel call of the streaming path (:class:`grandata.measures.stream.MeasureStream`),
    which passes blocks of one or two frames and ``last_start = -1``.

    ``blocks`` are the measure's frame variables, then the frame positions and time values
    of the block, then its particle variables, in registry order. For a pair measure the
    block holds one extra frame (the first of the next chunk) except for the last chunk
    (the one starting at frame ``last_start``), which gets NaN appended instead.
    """
    m = get(name)
    nf = len(m.frame_vars)
    vals = dict(zip(m.frame_vars, blocks[:nf]))
    frame = np.asarray(blocks[nf])
    time = np.asarray(blocks[nf + 1], dtype=float)
    vals.update(zip(m.particle_vars, blocks[nf + 2 :]))
    kw: dict[str, Any] = dict(params)
    if "role" in vals:
        role = np.asarray(vals.pop("role"))
        ok = role.dtype.kind in "iuf" and bool(np.all(np.isin(role, (0, 1, 2))))
        if not ok:
            raise ValueError("variable 'role' must hold 0 (system), 1 (bottom wall) or "
                             "2 (top wall) for every particle")
        kw["role"] = np.ascontiguousarray(role, dtype=np.int64)
    if "radius" in vals:
        r = np.asarray(vals.pop("radius"), dtype=np.float64)
        if not np.all(np.isfinite(r) & (r > 0)):
            raise ValueError("radius must be finite and > 0 for every particle")
        kw["radius"] = r
    if "contact_i" in vals:
        ci, cj, fn, nc = as_contact_block(
            vals.pop("contact_i"), vals.pop("contact_j"), vals.pop("fn", None),
            vals.pop("n_contacts"), n_particles, frame, time,
        )
        kw.update(ci=ci, cj=cj, nc=nc)
        if "fn" in m.frame_vars:
            kw["fn"] = fn
    for var, arr in vals.items():
        a = np.asarray(arr, dtype=np.float64)
        finite = np.isfinite(a).reshape(a.shape[0], -1).all(axis=1)
        if not finite.all():
            k = int(np.flatnonzero(~finite)[0])
            raise _frame_error(var, int(frame[k]), float(time[k]), "is NaN or infinite")
        kw[var] = a
    out = np.asarray(m.kernel(**kw), dtype=np.float64)
    if m.pair and frame.size and frame[0] == last_start:
        out = np.append(out, np.nan)
    return out


def default_chunk_frames(ds: xr.Dataset, names: Iterable[str] | None = None, *,
                         target_bytes: int = _TARGET_CHUNK_BYTES) -> int:
    """Frames per time chunk such that the per-frame variables read weigh ``target_bytes``.

    The weight counts each variable once per measure that reads it (each measure converts
    its own copy of the contacts), so it estimates the memory a chunk takes in flight.

    Parameters
    ----------
    ds : xarray.Dataset
        The raw run.
    names : iterable of str, optional
        Measures to compute (default: the default measures).
    target_bytes : int, default 32 MiB
        Target weight of one chunk.

    Returns
    -------
    int
        Between 1 and the number of frames.
    """
    per_frame = 0
    for n in resolve_names(names if names is None or isinstance(names, str) else list(names)):
        for v in get(n).frame_vars:
            if v in ds.variables:
                var = ds[v]
                per_frame += var.dtype.itemsize * int(np.prod([ds.sizes[d] for d in var.dims if d != "time"]))
    nt = max(int(ds.sizes.get("time", 1)), 1)
    return int(min(nt, max(1, int(target_bytes) // max(per_frame, 1))))


def _time_chunks(ds: xr.Dataset, needed: list[str], chunks: int | None,
                 names: tuple[str, ...]) -> tuple[int, ...]:
    """Time chunking of the graph: ``chunks`` frames, else the input's, else ~32 MiB."""
    nt = ds.sizes["time"]
    if chunks is not None:
        if isinstance(chunks, bool) or not isinstance(chunks, (int, np.integer)) or chunks < 1:
            raise ValueError(f"chunks must be a positive number of frames, got {chunks!r}")
        n = int(chunks)
        return tuple([n] * (nt // n) + ([nt % n] if nt % n else []))
    for v in needed:
        var = ds[v]
        if "time" in var.dims and var.chunks is not None:
            return tuple(var.chunks[var.dims.index("time")])
    n = default_chunk_frames(ds, names)
    return tuple([n] * (nt // n) + ([nt % n] if nt % n else []))


def _dask_var(ds: xr.Dataset, name: str, tchunks: tuple[int, ...]) -> da.Array:
    """The variable as a dask array, chunked ``tchunks`` along time, whole along the rest.

    ``xarray.DataArray.chunk`` wraps lazily-indexed backend arrays without loading them.
    """
    var = ds[name].variable
    spec = {d: (tchunks if d == "time" else -1) for d in var.dims}
    return var.chunk(spec).data


def _indices(dims: tuple[str, ...]) -> str:
    letters = []
    for d in dims:
        if d not in _DIM_LETTERS:
            raise ValueError(f"unexpected dimension {d!r} in a raw variable")
        letters.append(_DIM_LETTERS[d])
    return "".join(letters)


def _check_dims(ds: xr.Dataset, m: Measure) -> None:
    """Raise a clear error if a variable the measure reads is missing or misshaped."""
    expected = {"contact_i": ("time", "contact"), "contact_j": ("time", "contact"),
                "fn": ("time", "contact"), "n_contacts": ("time",), "x": ("time", "particle"),
                "wall_vx": ("time",), "wall_vy": ("time",), "wall_x": ("time",), "radius": ("particle",),
                "role": ("particle",)}
    for v in m.reads:
        if v not in ds.variables:
            raise ValueError(f"measure {m.name!r} needs the raw variable '{v}', which the run lacks")
        want = expected.get(v)
        if want is not None and tuple(ds[v].dims) != want:
            raise ValueError(f"variable '{v}' must have dims {want}, got {tuple(ds[v].dims)}")


def _params(ds: xr.Dataset, m: Measure) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in m.params:
        attr, typ = PARAM_ATTRS[key]
        if attr not in ds.attrs:
            raise ValueError(f"measure {m.name!r} needs the global attribute '{attr}', which the run lacks")
        val = ds.attrs[attr]
        try:
            val = typ(np.asarray(val).item())
        except (TypeError, ValueError):
            raise ValueError(f"global attribute '{attr}' = {val!r} is not a {typ.__name__}") from None
        if typ is float and not (np.isfinite(val) and val > 0):
            raise ValueError(f"global attribute '{attr}' must be finite and > 0, got {val!r}")
        out[key] = val
    return out


def _measure_array(ds: xr.Dataset, m: Measure, tchunks: tuple[int, ...], frame: da.Array,
                   time: da.Array, frame_offset: int = 0) -> da.Array:
    """Lazy dask array of measure ``m`` along time."""
    _check_dims(ds, m)
    params = _params(ds, m)
    nt = ds.sizes["time"]
    n_particles = int(ds.sizes.get("particle", 0))
    args: list[Any] = []
    time_arrays = [(_dask_var(ds, v, tchunks), _indices(ds[v].dims)) for v in m.frame_vars]
    time_arrays += [(frame, "t"), (time, "t")]
    for arr, ind in time_arrays:
        if m.pair:
            depth = {ax: ((0, 1) if ax == 0 else 0) for ax in range(arr.ndim)}
            arr = da.overlap.overlap(arr, depth=depth, boundary="none")
        args += [arr, ind]
    for v in m.particle_vars:
        args += [da.asarray(ds[v].variable.chunk({"particle": -1}).data), "p"]
    last_start = frame_offset + nt - tchunks[-1]
    func = functools.partial(run_block, m.name, last_start, n_particles, params)
    token = tokenize(m.name, last_start, n_particles, params, *args[::2])
    return da.blockwise(
        func, "t", *args,
        dtype=np.float64, concatenate=True, meta=np.empty((0,), np.float64),
        adjust_chunks={"t": tchunks} if m.pair else None,
        name=f"grandata-measure-{m.name}-{token}",
    )


def compute(
    ds: xr.Dataset,
    names: str | Iterable[str] | None = None,
    *,
    chunks: int | None = None,
) -> xr.Dataset:
    """The measures of a run, as a lazy dataset (paper, section II.B).

    Parameters
    ----------
    ds : xarray.Dataset
        A raw run (``grandata-raw`` schema), lazy (``grandata.io.open_run``) or in memory.
    names : str or iterable of str, optional
        Measures to compute: a list or a comma-separated string among ``v_x``,
        ``wall_x``, ``f_plr``, ``f_ptb``, ``w2b0``, ``w1b0``, ``bottleneck_b0``, ``f_bc``,
        ``n_contacts`` (see :data:`grandata.measures.REGISTRY`). Default:
        :data:`~grandata.measures.DEFAULT_MEASURES`, i.e. all but the optional ``f_ptb``,
        ``w1b0`` and ``bottleneck_b0``.
    chunks : int, optional
        Frames per time chunk. Default: the run's own dask chunks along time, else chunks
        of ~32 MiB of the variables read.

    Returns
    -------
    xarray.Dataset
        Dim ``time`` (the run's coordinate); one float64, dask-backed variable per
        measure, with ``units``, ``long_name``, ``method`` attributes; the run's global
        attributes, with ``grandata_schema = "grandata-measures 1.2"`` and a ``history``
        line. Nothing is computed until you call ``.compute()``, ``.load()`` or write the
        dataset (``grandata.io.write_dataset``); then each time chunk is read once and
        every requested measure computed from it.

    Raises
    ------
    ValueError
        On an unknown measure name, a missing variable or attribute, or a run without
        frames. Frame-level faults (contacts failing validation, NaN positions) raise
        :class:`~grandata.measures.network.ContactValidationError` / ``ValueError`` naming
        the frame, when the measures are computed.

    Notes
    -----
    Defined values for degenerate frames: a frame without system-system contacts has
    ``n_contacts = 0``, ``f_bc = 0`` (nothing breaks), an empty PD0 (``w2b0`` is the
    distance of the other diagram to the diagonal, 0 if both are empty) and ``f_plr`` NaN
    unless DFN(t) percolates (NaN means "does not percolate at any force"). Pair measures
    are NaN at the last frame.

    Examples
    --------
    >>> run = grandata.io.open_run("RUN.nc")                    # doctest: +SKIP
    >>> m = grandata.measures.compute(run, ["v_x", "f_plr"])    # lazy, instant
    >>> m.f_plr.sel(time=slice(0, 100)).values                  # computes those chunks
    """
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"compute expects an xarray.Dataset (a raw run), got {type(ds).__name__}")
    sel, left_out = available(ds, names)
    if left_out and names is not None:
        n, why = next(iter(left_out.items()))
        raise ValueError(f"measure {n!r} cannot be computed: {why}"
                         + (f" (source: {ds.encoding['source']})" if ds.encoding.get("source") else ""))
    if left_out:
        import warnings

        warnings.warn("measures left out: " + "; ".join(f"{n}: {w}" for n, w in left_out.items()),
                      MeasureLeftOut, stacklevel=2)
    if not sel:
        raise ValueError("the run gives none of the requested measures: "
                         + "; ".join(f"{n}: {w}" for n, w in left_out.items()))
    if "time" not in ds.dims or ds.sizes["time"] == 0:
        raise ValueError("the run has no frames (dimension 'time' missing or of length 0)")
    if "time" not in ds.coords:
        raise ValueError("the run has no 'time' coordinate")
    needed = sorted({v for n in sel for v in get(n).frame_vars if v in ds.variables})
    tchunks = _time_chunks(ds, needed, chunks, sel)
    out = build_measures(ds, sel, tchunks, frame_offset=0)
    if left_out:
        out.attrs["grandata_left_out"] = "; ".join(f"{n}: {w}" for n, w in left_out.items())
    return out


class MeasureLeftOut(UserWarning):
    """A default measure the run cannot give (e.g. ``v_x`` of a run without a top wall)."""


def build_measures(ds: xr.Dataset, sel: tuple[str, ...], tchunks: tuple[int, ...],
                   frame_offset: int) -> xr.Dataset:
    """The lazy measures dataset of the checked measures ``sel``, chunked ``tchunks`` along
    time (what :func:`compute` returns, and one window of :func:`grandata.measures.evaluate`);
    frames are numbered from ``frame_offset`` in messages."""
    measures = [get(n) for n in sel]
    nt = ds.sizes["time"]
    tvals = np.asarray(ds["time"].values, dtype=np.float64)
    frame = da.from_array(np.arange(frame_offset, frame_offset + nt, dtype=np.int64),
                          chunks=(tchunks,))
    time = da.from_array(tvals, chunks=(tchunks,))
    data_vars = {}
    gap = _gaps(ds, tvals)
    for m in measures:
        arr = _measure_array(ds, m, tchunks, frame, time, frame_offset)
        if m.pair and gap is not None:
            arr = da.where(da.from_array(gap, chunks=(tchunks,)), np.nan, arr)
        data_vars[m.name] = xr.Variable(("time",), arr, attrs=variable_attrs(ds, m))
    attrs = measures_attrs(ds.attrs, sel, f"grandata.measures.compute(names={list(sel)})")
    if ds.attrs.get("grandata_partial"):
        attrs["grandata_source_partial"] = 1
    time_var = xr.Variable(("time",), tvals, attrs=time_attrs(ds.attrs))
    out = xr.Dataset(data_vars, coords={"time": time_var}, attrs=attrs)
    src = ds.encoding.get("source")
    if src:
        out.encoding["source"] = src
    return out


def _gaps(ds: xr.Dataset, tvals: NDArray[np.float64]) -> NDArray[np.bool_] | None:
    """True at frames whose next stored frame is not the next output (None: no gap).

    A run that keeps only some frames (``[store] frames = "every"`` or ``"events"``) has
    gaps in ``time``; a pair measure across a gap would compare frames that are not
    consecutive outputs, so it is NaN there. The output interval is ``dt * output_every``
    from the run's attributes (else the smallest time step of the file).
    """
    if tvals.size < 2:
        return None
    step = np.diff(tvals)
    try:
        dt_out = float(ds.attrs["dt"]) * float(ds.attrs["output_every"])
    except (KeyError, TypeError, ValueError):
        dt_out = float(step.min())
    if not np.isfinite(dt_out) or dt_out <= 0:
        return None
    g = step > 1.5 * dt_out
    if not g.any():
        return None
    return np.append(g, False)
