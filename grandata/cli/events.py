"""``grandata events NME.nc -o EVENTS.nc``: offline slips, online events and the analysis.

A thin front of :func:`grandata.events.analysis.analyze_file`. Parameters come from, in
increasing priority: the paper's (:class:`grandata.events.EventParams`), the ``[events]``
table of ``--scene`` (keys ``v_l``, ``v_s``, ``window``, ``m``, ``burn_in``, ``T_e``,
``Te_c``, ``keys``), and the command-line options. In a scene, ``T_e`` may be ``"auto"``, a
list, ``{start, stop, num}`` (geometric) or per path, e.g.
``T_e = {dlm = {start = 0.02, stop = 5.0, num = 200}, uc = "auto"}``; ``Te_c`` may be
``"scan"``, ``"paper"`` or a table key -> value.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path
from typing import Any

import numpy as np

from grandata.cli.errors import user_errors

_GRID_HELP = (
    "T_e grid: 'auto' (per NME, 200 values from its 25th percentile to its max), "
    "'START:STOP:NUM' (linear) or 'geom:START:STOP:NUM' (geometric)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``grandata events``."""
    from grandata.events.params import EventParams

    d = EventParams()
    parser.description = (
        "Detect slip events: offline slips from v_x (paper sec. II.C.1), online events of "
        "every NME variable over a grid of thresholds, and the analysis of sec. III "
        "(T_e^c, aftershock-adjusted counts, r_tp/r_fp, T_e^m, advance notice, classes). "
        "Writes the input's tree (schema 2.0) plus the offline slips at its root and, in "
        "each group <path>/<measure>, that NME's event tables and analysis arrays."
    )
    from grandata.cli.common import add_common

    parser.add_argument("input", metavar="NME.nc", help="NME dataset (measures + model outputs)")
    add_common(parser, output="EVENTS.nc")
    parser.add_argument("--scene", metavar="SCENE.toml", help="read defaults from the scene's [events] table")
    parser.add_argument("--keys", help="comma-separated NME labels to analyse (e.g. v_x,f_plr,uc_w2b0: "
                        "measure, or path_measure off the discount path); default every model output")
    parser.add_argument("--v-l", type=float, dest="v_l", help=f"offline slip threshold v_l (default {d.v_l:g})")
    parser.add_argument("--v-s", type=float, dest="v_s", help=f"offline start threshold v_s (default {d.v_s:g})")
    parser.add_argument("--window", type=int, help=f"offline end-rule window in outputs (default {d.window})")
    parser.add_argument("-m", type=int, dest="m", help=f"online end rule: m + 1 samples below T_e (default {d.m})")
    parser.add_argument("--burn-in", type=int, dest="burn_in", help=f"samples ignored at the start (default {d.burn_in})")
    parser.add_argument("--te-grid", dest="T_e", help=_GRID_HELP)
    parser.add_argument(
        "--te-c",
        dest="Te_c",
        help="baseline threshold: 'scan' (default, the peak of each NME's scan) or 'paper' "
        "(0.1 v_x and f_plr, 0.4 w2b0; discount path only)",
    )
    parser.add_argument("--tables", metavar="DIR", help="also write the tidy tables as CSV files into DIR")


def _parse_grid(value: Any) -> Any:
    """Command-line grid string -> array ('auto' passes through)."""
    if not isinstance(value, str) or value == "auto":
        return value
    parts = value.split(":")
    geom = parts[0] == "geom"
    if geom:
        parts = parts[1:]
    if len(parts) != 3:
        raise ValueError(f"T_e: expected 'auto', 'START:STOP:NUM' or 'geom:START:STOP:NUM', got {value!r}")
    start, stop, num = float(parts[0]), float(parts[1]), int(parts[2])
    return np.geomspace(start, stop, num) if geom else np.linspace(start, stop, num)


@user_errors("events")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata events``; return the exit code (0 ok, 1 bad input)."""
    import warnings

    from grandata import naming
    from grandata.cli.common import done, note
    from grandata.config import load_config
    from grandata.events.analysis import analyze_file
    from grandata.events.params import EventParams

    src, dst = Path(args.input), Path(args.output)
    params = load_config(args.scene).event_params if args.scene else None
    keys = [k.strip() for k in args.keys.split(",") if k.strip()] if args.keys else None
    params = (params or EventParams()).replace(
        v_l=args.v_l, v_s=args.v_s, window=args.window, m=args.m, burn_in=args.burn_in,
        T_e=_parse_grid(args.T_e), Te_c=args.Te_c, keys=keys)
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    cmd = "grandata events " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else f"grandata events {src} -o {dst}"

    def tag(out):
        out.attrs["history"] = (str(out.attrs.get("history", "")) + f"\n{stamp} {cmd}").strip()
        return out

    if args.tables and (Path(args.tables) / "slips.csv").exists() and not args.force:
        raise FileExistsError(f"{Path(args.tables) / 'slips.csv'}: exists (use --force to "
                              f"replace the tables)")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = analyze_file(src, dst, params, overwrite=args.force, tag=tag)
    for w in caught:
        note(args, str(w.message))
    if args.tables:
        from grandata.io.atomic import atomic_output, write_errors

        tdir = Path(args.tables)
        with write_errors(tdir):
            tdir.mkdir(parents=True, exist_ok=True)
        tables = {"slips.csv": result.slips, "summary.csv": result.summary()}
        for k, kr in result.results.items():
            tables[f"events_{naming.label(k)}.csv"] = kr.events
            tables[f"rates_{naming.label(k)}.csv"] = kr.rates
        for name, table in tables.items():
            with atomic_output(tdir / name, overwrite=args.force) as tmp:
                table.to_csv(tmp)
    summary = result.summary()
    if not args.quiet:
        cols = ["Te_c", "n_events", "r_tp", "r_fp", "r_fp_adj", "ta_median", "r_a"]
        print(f"{len(result.slips)} offline slips; online events at T_e^c per NME:\n"
              + summary[cols].to_string(float_format=lambda x: f"{x:.3g}"), file=sys.stderr)
    written = [dst] + ([Path(args.tables)] if args.tables else [])
    return done(args, written, f"{len(result.slips)} offline slips; NME keys "
                               f"{', '.join(map(naming.label, result.keys))}")
