"""The input of each stage, checked before anything is computed: :func:`read_input`.

A grandata file belongs to a stage of the flow (:data:`STAGES`), named by its schema: a raw
run (``grandata-raw``), the measures (``grandata-measures``), the models' NME
(``grandata-nme 2.0``: a group ``<path>/<measure>`` per model output), the event analysis
(``grandata-events 2.0``). A file of schema 1.x was a ``grandata-measures`` file with the
NME (``nme_*``) and the analysis (``events_keys``, ``slip_*``, ...) added: its stage is
found from those, and :func:`read_input` gives it as the 2.0 tree
(:func:`grandata.naming.to_tree`).
Every stage reads its input through :func:`read_input` (the raw run through
:func:`grandata.io.open_run` with ``stage="raw"``), which

1. opens it (a missing file, a folder, an empty, truncated or non-netCDF file is a
   :class:`~grandata.schema.SchemaError` saying so);
2. validates it against its schema in full (:func:`grandata.schema.validate`: the dtype,
   dims, units and values of every variable, e.g. a duplicated time or a float32 ``v_x``);
3. checks that it is a file of the stage asked for, or of a later one (:func:`check_stage`):
   ``grandata events`` given a measures file says that it is one and which verb makes what it
   needs, instead of failing on a missing variable.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import xarray as xr

from grandata import naming
from grandata.schema import (ENGINE, SchemaError, check_netcdf, is_tree_file, open_tree,
                             parts_dir, resolve_path, schema_kind, validate)

__all__ = ["STAGES", "stage_of", "check_stage", "read_input", "read_file", "check_finished"]

#: the stages of the flow whose files grandata reads, in order
STAGES = ("raw", "measures", "nme", "events")
_WHAT = {"raw": "a raw run", "measures": "a measures file", "nme": "an NME file",
         "events": "an events file"}
#: the verb that makes the next stage's file from one of this stage
_NEXT = {"raw": "grandata measures {f} -o MEASURES.nc", "measures": "grandata models {f} -o NME.nc",
         "nme": "grandata events {f} -o EVENTS.nc"}


def stage_of(ds: xr.Dataset | xr.DataTree, file: str | None = None) -> str:
    """The stage a grandata dataset belongs to (``"raw"``, ``"measures"``, ``"nme"``,
    ``"events"``): named by its schema (2.0: ``grandata-nme``, ``grandata-events``); for a
    1.x file (schema ``grandata-measures``), from the variables the later stages added."""
    kind = schema_kind(ds, file)
    if kind in ("raw", "nme", "events"):
        return kind
    if "events_keys" in ds.attrs:
        return "events"
    if naming.nme_keys(ds.data_vars):
        return "nme"
    return "measures"


def check_stage(ds: xr.Dataset, stage: str, file: str | os.PathLike | None = None) -> str:
    """Raise SchemaError unless ``ds`` is a file of ``stage`` or of a later stage.

    Also checks what the later stages rely on beyond the schema, for the stage the file is
    (whichever stage reads it): its NME variables are 1-D float series along ``time`` whose
    keys can name the event variables, and an events file names keys it holds. Returns the
    dataset's own stage.
    """
    if stage not in STAGES:
        raise ValueError(f"stage: one of {STAGES}, got {stage!r}")
    file = None if file is None else str(file)
    have = stage_of(ds, file)
    tag = ds.attrs.get("grandata_schema")
    if stage == "raw" and have != "raw":
        raise SchemaError(f"is {_WHAT[have]} ({tag}), not a raw run: this step reads a run "
                          f"written by grandata simulate or grandata ingest", file=file)
    if STAGES.index(have) < STAGES.index(stage):
        steps = STAGES[STAGES.index(have):STAGES.index(stage)]
        chain = " then ".join(_NEXT[st].format(f=(file or "FILE") if k == 0 else
                                               {"measures": "MEASURES.nc", "nme": "NME.nc"}[st])
                              for k, st in enumerate(steps))
        raise SchemaError(f"is {_WHAT[have]} ({tag}), not {_WHAT[stage]}: make one first "
                          f"with {chain}", file=file)
    # what the file holds must be readable by the stages after it, whoever reads it now
    if isinstance(ds, xr.DataTree):
        _check_tree_stage(ds, have, file)
    elif STAGES.index(have) >= STAGES.index("nme"):
        for key in naming.nme_keys(ds.data_vars):
            if not re.match(r"[A-Za-z0-9_]|[^\x00-\x7f]", key) or re.search(r"\s", key):
                raise SchemaError(f"its key {key!r} cannot name the event variables "
                                  f"('{key}_count', ...) nor be listed in 'events_keys': a key "
                                  f"starts with a letter, a digit, '_' or a non-ASCII character "
                                  f"and holds no space; rename the variable", file=file,
                                  variable=f"nme_{key}")
            var = ds[f"nme_{key}"]
            if var.dims != ("time",) or var.dtype.kind != "f":
                raise SchemaError(f"must be a float series along time, got dims {var.dims} "
                                  f"and dtype {var.dtype}", file=file, variable=f"nme_{key}")
    if have == "events" and not isinstance(ds, xr.DataTree):
        keys = str(ds.attrs.get("events_keys", "")).split()
        missing = [k for k in keys if f"nme_{k}" not in ds.variables]
        if not keys or missing:
            raise SchemaError(f"the event analysis names NME key(s) {missing or keys} that "
                              f"the file does not hold", file=file,
                              variable="attribute events_keys")
    return have


def _check_tree_stage(tree: xr.DataTree, have: str, file: str | None) -> None:
    """What the stages after an NME or events tree read: each group's ``nme`` a float series
    along time, and an events tree with at least one analysed group."""
    keys = naming.outputs(tree)
    if not keys:
        raise SchemaError("holds no model output (no group <path>/<measure> with 'nme')",
                          file=file)
    for k in keys:
        var = naming.node(tree, k)["nme"]
        if var.dims != ("time",) or var.dtype.kind != "f":
            raise SchemaError(f"must be a float series along time, got dims {var.dims} and "
                              f"dtype {var.dtype}", file=file, variable=f"{naming.group(*k)}/nme")
    if have == "events" and not naming.analysed(tree):
        raise SchemaError("an events file without an analysed group (no group holds Te_c)",
                          file=file)


def read_input(path: str | os.PathLike, stage: str) -> xr.Dataset | xr.DataTree:
    """Read the whole input file of a stage into memory, checked (see the module's notes).

    Parameters
    ----------
    path
        A measures, NME or events file (raw runs do not fit in memory: open them with
        :func:`grandata.io.open_run`, whose ``stage="raw"`` does the same checks lazily).
    stage
        What the caller reads: ``"measures"``, ``"nme"`` or ``"events"``.

    Returns
    -------
    xarray.Dataset or xarray.DataTree
        In memory; ``ds.encoding["source"]`` names the file. For ``"nme"`` and
        ``"events"``, the schema-2.0 tree (a 1.x file read through
        :func:`grandata.naming.to_tree`); for ``"measures"``, the measures (the root of a
        tree).

    Raises
    ------
    SchemaError
        Naming the file, the variable and the fault (and, for a file of another stage, what
        it is and which verb makes the input needed).
    FileNotFoundError
        If ``path`` does not exist.
    """
    if stage == "raw":
        raise ValueError("read_input: a raw run is opened lazily, with "
                         "grandata.io.open_run(path, stage='raw')")
    ds = read_file(path)
    check_stage(ds, stage, path)
    validate(ds, full=True)
    if stage in ("nme", "events"):
        return naming.as_tree(ds)
    return naming.root(ds) if isinstance(ds, xr.DataTree) else ds


def read_file(path: str | os.PathLike) -> xr.Dataset | xr.DataTree:
    """Read a whole grandata file into memory (``grandata.io.load_dataset`` without a stage):
    a DataTree for a file with groups (NME and events files of schema 2.0), else a Dataset.

    A folder, a missing, empty, truncated or non-netCDF file raises saying so
    (:class:`~grandata.schema.SchemaError`, ``FileNotFoundError``).
    """
    p = Path(path)
    if p.is_dir():
        raise SchemaError("is a folder, not a netCDF file", file=str(p))
    if p.exists() and not p.is_file():  # a FIFO or /dev/zero would hang (issue 21)
        raise SchemaError("not a regular file (a FIFO, a device, ...); give a file", file=str(p))
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such file")
    check_netcdf(p)
    try:
        if is_tree_file(p):
            return open_tree(p)
        # time as stored (tau_c; CF readers unpack it to seconds: grandata.units.time_attrs)
        with xr.open_dataset(p, engine=ENGINE, decode_times=False,
                             mask_and_scale={"time": False}) as src:
            ds = src.load()
    except Exception as exc:
        raise SchemaError(f"cannot be read ({type(exc).__name__}: {' '.join(str(exc).split())}"
                          f"): damaged, or not written by grandata", file=str(p)) from None
    ds.encoding["source"] = str(p)
    return ds


def check_finished(path: str | os.PathLike, *, partial: bool = False) -> None:
    """Raise SchemaError if ``path`` names an unfinished run (only ``RUN.nc.parts/`` is
    there: the completed chunks of a killed or failed ``grandata simulate`` or ``ingest``),
    unless ``partial`` (``--partial``: read its completed chunks). A partial run is never a
    valid run by default: ``validate`` and ``measures`` say what it is and what to do."""
    p = Path(path)
    if not p.exists() and not parts_dir(p).exists():
        return  # the reader says "no such file"
    where, is_partial = resolve_path(p)
    if is_partial and not partial:
        run = p.with_name(p.name[:-len(".parts")]) if p.name.endswith(".parts") else p
        raise SchemaError(f"is an unfinished run ({where} holds the completed chunks of a "
                          f"killed or failed grandata simulate or ingest), not a finished "
                          f"one: continue it with grandata simulate SCENE -o {run} --resume, "
                          f"or make it again with --force; --partial reads its completed "
                          f"chunks as they are", file=str(p))
