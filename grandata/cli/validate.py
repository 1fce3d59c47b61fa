"""``grandata validate FILE``: check a grandata netCDF file against its schema;
``grandata validate --scene SCENE``: check a scene (every table, as every verb reads it).

The scene check is :func:`grandata.config.load_config` and nothing else: it imports neither
numba, xarray nor the engine (the stages load their modules on first use), so it answers in
a fraction of a second (``benchmarks/bench_startup.py`` measures it).

A SKILL.nc (``grandata skill``) is checked by :func:`grandata.skill.dataset.check_skill`.
Beyond the schema (:func:`grandata.schema.validate`: for the NME and events files of
schema 2.0, the root and every group ``<path>/<measure>``, a fault naming the group and the
variable) it checks what the next stage reads: the NME series of an NME file, and that the
event tables of an events file hold together
(:meth:`grandata.events.EventAnalysis.from_datatree`), so that a file ``validate`` accepts
is one the next verb can read. Files of schema 1.x are checked as before.
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``grandata validate``."""
    parser.add_argument("file", nargs="?", default=None,
                        help="netCDF file (or, with --partial, RUN.nc of an unfinished run)")
    parser.add_argument("--scene", default=None, metavar="SCENE",
                        help="check a scene instead (a TOML file, or a shipped scene: demo, "
                             "paper): every table and key, as the verbs read it")
    parser.add_argument("--partial", action="store_true",
                        help="accept an unfinished run (RUN.nc.parts/ only): check its "
                             "completed chunks (default: an unfinished run is not valid)")
    parser.add_argument("--quick", action="store_true",
                        help="check metadata and a sample of frames only")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="print nothing on success (the exit code says it), no notes")


def _is_skill(path) -> bool:
    """A SKILL.nc (global attribute ``grandata_skill``), read from its header only."""
    from pathlib import Path

    if not Path(path).is_file():
        return False
    try:
        import netCDF4

        with netCDF4.Dataset(path) as nc:
            return "grandata_skill" in nc.ncattrs()
    except (OSError, RuntimeError, AttributeError):  # not netCDF, or damaged: not a skill file
        return False


@user_errors("validate")
def run(args: argparse.Namespace) -> int:
    """Exit 0 for a valid file; an invalid one is reported by the CLI's error handler
    (``grandata validate: error: FILE: variable 'x': fault``, exit code 1)."""
    if (args.file is None) == (args.scene is None):
        raise ValueError("give a netCDF FILE or --scene SCENE (one of them)")
    if args.scene is not None:
        return _check_scene(args)
    from grandata.io.inputs import check_finished
    from grandata.schema import check_netcdf, damaged, notes, validate

    check_finished(args.file, partial=args.partial)
    if Path(args.file).is_file():  # a damaged header is named before any reader meets it
        check_netcdf(Path(args.file))
    if _is_skill(args.file):  # SKILL.nc (grandata skill): its own checks
        from grandata.skill.dataset import check_skill
        import xarray as xr

        with xr.open_dataset(args.file) as sk:
            check_skill(sk.load(), str(args.file))
        if not args.quiet:
            print(f"valid: {args.file}: grandata-skill {sk.attrs['grandata_skill']}, "
                  f"{sk.sizes['measure']} measures x {sk.sizes['path']} paths")
        return 0
    checked = validate(args.file, full=not args.quick)  # a DataTree for NME / events 2.0
    from grandata import naming

    ds = naming.root(checked) if naming.is_tree(checked) else checked
    try:  # these read data the schema check did not (a damaged block is the file's fault)
        _check_for_next_stage(checked, args.file)
    except (RuntimeError, OSError) as exc:
        raise damaged(exc, args.file) from None
    groups = f", {len(naming.outputs(checked))} model outputs" if naming.is_tree(checked) else ""
    partial = " (unfinished run: completed chunks only)" if ds.attrs.get("grandata_partial") else ""
    if args.quiet:
        return 0
    print(f"valid: {args.file}: {ds.attrs.get('grandata_schema')}, "
          f"{ds.sizes.get('time', 0)} frames{groups}{partial}")
    for note in notes(ds):
        print(f"note: {note}")
    return 0


def _check_for_next_stage(ds: Any, file: str) -> str:
    """The file's stage, checked for what the next stage relies on: NME and events keys, the
    stick windows inside the series (what the report and models read), event tables that
    hold together (what the report reads)."""
    from grandata.io.inputs import check_stage, stage_of

    from grandata import naming

    stage = stage_of(ds, file)
    check_stage(ds, stage, file)
    if stage != "raw":
        from grandata.regime.stick import StickWindows

        StickWindows.from_dataset(naming.root(ds) if naming.is_tree(ds) else ds)
    if stage == "events":
        from grandata.events import EventAnalysis

        EventAnalysis.from_datatree(ds.load())
    return stage


def _check_scene(args: argparse.Namespace) -> int:
    """``--scene``: the scene read and every table checked (:func:`grandata.config.load_config`);
    a fault is one line naming the file, the table and the key (exit 1)."""
    from grandata.config import load_config

    config = load_config(args.scene)
    if args.quiet:
        return 0
    scene = config.scene
    tables = [t for t in ("measures", "models", "events", "report", "live")
              if getattr(config, t)]
    print(f"valid: scene {scene.path or scene.name}: {scene.geometry.n_particles} particles, "
          f"{scene.protocol.frames} frames; tables {', '.join(tables) or 'none'} beside the "
          f"simulation's")
    return 0
