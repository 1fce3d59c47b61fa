"""``grandata report EVENTS.nc -o DIR``: figures and tables of an analysed run, as HTML."""
from __future__ import annotations

import argparse
from pathlib import Path

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from grandata.cli.common import add_common

    parser.add_argument("events", type=Path, help="EVENTS.nc (from grandata events)")
    add_common(parser, output="DIR", aliases=("--out",),
               output_help="report folder (DIR/report.html and the figures)")
    parser.add_argument("--run", type=Path, default=None,
                        help="the raw run, for the particle snapshot (fig. 1a)")
    parser.add_argument("--frame", type=int, default=0, help="frame of the snapshot")
    parser.add_argument("--fused-model", type=Path, default=None, metavar="MODEL",
                        help="a grandata predict train file: add a section with its score of "
                             "this run and its skill beside the |NME|s")
    parser.add_argument("--check", action="store_true",
                        help="check in headless Chromium that every figure loads")


@user_errors("report")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata report``; 0 on success, 1 on bad input (or a figure that did not load)."""
    from grandata.cli.common import done, fail
    from grandata.report.build import build_report, open_inputs

    html = Path(args.output) / "report.html"
    if html.exists() and not args.force:  # before reading anything
        raise FileExistsError(f"{html}: exists (use --force to replace it)")
    events, run = open_inputs(args.events, args.run)
    opts = {"frame": args.frame,
            **({"fused_model": str(args.fused_model)} if args.fused_model is not None else {})}
    html = build_report(events, Path(args.output), run=run, options=opts,
                        progress=not args.quiet, overwrite=args.force)
    detail = ""
    if args.check:
        from grandata.report.browser import check_report

        res = check_report(html, html.with_name("screenshot.png"))
        detail = f"chromium: {res['loaded']}/{res['total']} figures loaded"
        if res["loaded"] != res["total"]:
            return fail("report", f"{html}: {detail}")
    return done(args, html, detail)

