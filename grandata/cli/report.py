"""``grandata report EVENTS.nc -o DIR``: figures and tables of an analysed run, as HTML."""
from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from grandata.cli.common import add_common

    parser.add_argument("events", type=Path, help="EVENTS.nc (from grandata events)")
    add_common(parser, output="DIR", aliases=("--out",),
               output_help="report folder (DIR/report.html and the figures)")
    parser.add_argument("--run", type=Path, default=None,
                        help="the raw run, for the particle snapshot (fig. 1a)")
    parser.add_argument("--frame", type=int, default=0, help="frame of the snapshot")
    parser.add_argument("--check", action="store_true",
                        help="check in headless Chromium that every figure loads")


def run(args: argparse.Namespace) -> int:
    from grandata.cli.common import done, fail
    from grandata.report.build import build_report

    out = Path(args.output)
    if (out / "report.html").exists() and not args.force:
        return fail("report", f"{out / 'report.html'}: exists (use --force to replace it)")
    try:
        html = build_report(args.run, args.events, out, options={"frame": args.frame},
                            progress=not args.quiet)
    except (ValueError, KeyError, OSError) as exc:
        return fail("report", exc)
    detail = ""
    if args.check:
        from grandata.report.browser import check_report

        res = check_report(html, html.with_name("screenshot.png"))
        detail = f"chromium: {res['loaded']}/{res['total']} figures loaded"
        if res["loaded"] != res["total"]:
            return fail("report", detail)
    return done(args, html, detail)
