"""``grandata report EVENTS.nc -o DIR``: figures and tables of an analysed run, as HTML."""
from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("events", type=Path, help="EVENTS.nc (from grandata events)")
    parser.add_argument("-o", "--out", type=Path, required=True, help="report folder")
    parser.add_argument("--run", type=Path, default=None,
                        help="the raw run, for the particle snapshot (fig. 1a)")
    parser.add_argument("--frame", type=int, default=0, help="frame of the snapshot")
    parser.add_argument("--check", action="store_true",
                        help="check in headless Chromium that every figure loads")


def run(args: argparse.Namespace) -> int:
    from grandata.report.build import build_report

    html = build_report(args.run, args.events, args.out, options={"frame": args.frame})
    print(f"report: {html}")
    if args.check:
        from grandata.report.browser import check_report

        res = check_report(html, html.with_name("screenshot.png"))
        print(f"chromium: {res['loaded']}/{res['total']} figures loaded")
        return 0 if res["loaded"] == res["total"] else 1
    return 0
