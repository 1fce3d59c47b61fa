"""``grandata ingest lammps ATOMS.dump CONTACTS.dump -o RUN.nc``: LAMMPS text dumps -> raw run."""
from __future__ import annotations

import argparse

from grandata.cli.errors import user_errors


def _pairs(text: str, what: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        if "=" not in item and ":" not in item:
            raise ValueError(f"{what}: expected KEY=VALUE items separated by commas, got {item!r}")
        k, v = item.replace(":", "=", 1).split("=", 1)
        out[k.strip()] = v.strip()
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``grandata ingest``."""
    parser.description = (
        "Convert LAMMPS text dumps into a raw grandata run: an atoms 'dump custom' (id type "
        "radius x y vx vy [omegaz] [xu|ix] [mass]) and a contacts 'dump local' of compute "
        "property/local patom1 patom2 + pair/local force p4 (columns i j fn [ft]), written at "
        "the same steps. See grandata.io.lammps_dump for the LAMMPS commands.")
    parser.add_argument("format", choices=["lammps"], help="dump format (only 'lammps')")
    parser.add_argument("atoms", help="atoms dump (dump custom), .gz accepted")
    parser.add_argument("contacts", help="contacts dump (dump local), .gz accepted")
    from grandata.cli.common import add_common

    add_common(parser, output="RUN.nc")
    parser.add_argument("--scene", help="scene TOML with the run's parameters (global attributes)")
    parser.add_argument("--spring-x0", type=float, default=None,
                        help="spring anchor at step 0 (d): spring_x = x0 + v_spring * step * dt "
                             "(default: the run has no spring; none is stored)")
    parser.add_argument("--dt", type=float, help="time step (default: the scene's)")
    parser.add_argument("--attr", action="append", default=[], metavar="KEY=VALUE",
                        help="set a global attribute (numbers are parsed), repeatable")
    parser.add_argument("--types", default=None,
                        help="atom type -> role, e.g. '1:0,2:0,3:1,4:2' (the default; roles: "
                             "0 system, 1 bottom wall, 2 top wall)")
    parser.add_argument("--contact-columns", default=None,
                        help="dump-local columns for i, j, fn, ft, e.g. "
                             "'i=c_pairs[1],j=c_pairs[2],fn=c_forces[1],ft=c_forces[2]' "
                             "(default: the first four columns in that order)")
    parser.add_argument("--clip-attractive", action="store_true",
                        help="store max(fn, 0) instead of refusing negative normal forces")
    parser.add_argument("--chunk-frames", type=int, default=100, help="frames per time chunk")
    parser.add_argument("--lammps-input", metavar="IN.lammps", default=None,
                        help="the run's LAMMPS input script: its units, timestep and group "
                             "commands are read")
    parser.add_argument("--units", default=None,
                        help="the run's LAMMPS unit system (lj, si, cgs, real, metal, micro, "
                             "nano, electron); default: the input script's, else the scene's, "
                             "else LAMMPS' default lj (the file says which)")
    parser.add_argument("--bottom-wall", metavar="IDS", default=None,
                        help="atom ids of the bottom wall (role 1): '1,5,8-12', '@FILE' (ids, "
                             "or a LAMMPS write_dump GROUP custom FILE id) or 'group:NAME' "
                             "(a group of --lammps-input)")
    parser.add_argument("--top-wall", metavar="IDS", default=None,
                        help="atom ids of the top wall (role 2), as --bottom-wall")


def _number(v: str):
    for kind in (int, float):
        try:
            return kind(v)
        except ValueError:
            pass
    return v


@user_errors("ingest")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata ingest``; 0 on success, 1 on bad input."""
    from pathlib import Path

    from grandata.cli.common import done, note
    from grandata.io.lammps_dump import ingest_lammps
    from grandata.schema import notes

    from grandata.io.atomic import refuse_inputs, staged_output
    from grandata.schema import parts_dir

    out = Path(args.output)
    refuse_inputs([out], [args.atoms, args.contacts, args.scene])
    if out.exists() and not args.force:
        raise FileExistsError(f"{out}: exists (use --force to replace it)")
    if parts_dir(out).exists() and not args.force:
        raise FileExistsError(f"{parts_dir(out)}: the parts of an unfinished run of {out} are "
                              f"there (a killed grandata simulate or ingest); use --force to "
                              f"replace them with this ingest")
    attrs = {k: _number(v) for a in args.attr for k, v in _pairs(a, "--attr").items()}
    types = None
    if args.types:
        try:
            types = {int(k): int(v) for k, v in _pairs(args.types, "--types").items()}
        except ValueError:
            raise ValueError(f"--types: expected TYPE:ROLE integers, e.g. '1:0,2:0,3:1,4:2', "
                             f"got {args.types!r}") from None
    cols = _pairs(args.contact_columns, "--contact-columns") if args.contact_columns else None
    scene = None
    if args.scene:
        from grandata.config import load_config

        scene = load_config(args.scene).scene
    # built in a hidden folder beside the output, moved into place when complete: a failed
    # ingest leaves nothing (no RUN.nc.parts/), and --force keeps the old run until then
    with staged_output(out, overwrite=args.force) as new:
        ingest_lammps(args.atoms, args.contacts, new, scene=scene, attrs=attrs,
                      spring_x0=args.spring_x0, dt=args.dt, types=types,
                      contact_columns=cols, clip_attractive=args.clip_attractive,
                      chunk_frames=args.chunk_frames, progress=not args.quiet,
                      units=args.units, lammps_input=args.lammps_input,
                      bottom_wall=args.bottom_wall, top_wall=args.top_wall)
    import xarray as xr

    with xr.open_dataset(out) as ds:
        for text in notes(ds):
            note(args, text)
        for key in ("grandata_units_source", "grandata_mass_source"):  # what was assumed
            if str(ds.attrs.get(key, "")).startswith("assumed"):
                note(args, f"{key[9:-7]}: {ds.attrs[key]}")
        detail = f"{ds.sizes['time']} frames, {ds.sizes['particle']} particles"
    return done(args, out, detail)
