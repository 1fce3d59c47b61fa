"""``grandata demo``: the whole analysis of the paper on a small real run, in one command.

Simulates the demo scene (``grandata/scenes/demo.toml``: 400 disks on LAMMPS; the prepared
state is cached after the first run), computes the measures, runs both model paths (the
discount-factor DLM / EKF and statsmodels' UnobservedComponents), detects and analyses the
events and writes ``DIR/report/report.html``. Re-running reuses every stage whose inputs
and parameters did not change.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

DEMO_SCENE = Path(__file__).resolve().parent / "scenes" / "demo.toml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("grandata_demo"),
                        help="output folder (default: ./grandata_demo)")
    parser.add_argument("--scene", type=Path, default=DEMO_SCENE,
                        help="scene file (default: the packaged demo scene)")
    parser.add_argument("--frames", type=int, default=None,
                        help="record this many frames instead of the scene's (quick look)")
    parser.add_argument("--force", action="store_true", help="recompute every stage")
    parser.add_argument("--check", action="store_true",
                        help="open the report in headless Chromium and check every figure "
                             "loaded (needs Debian's chromium)")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def run(args: argparse.Namespace) -> int:
    from grandata import pipeline

    t0 = time.perf_counter()
    results = pipeline.run(args.scene, args.out, force=args.force, quiet=args.quiet,
                           frames=args.frames)
    total = time.perf_counter() - t0
    print("\nstage       seconds  reused  detail")
    for r in results:
        print(f"{r.name:<10} {r.seconds:8.1f}  {'yes' if r.reused else 'no ':<6}  {r.detail}")
    print(f"{'total':<10} {total:8.1f}")
    report = next((r.path for r in results if r.name == "report"), None)
    if report is not None:
        print(f"\nreport: {report}")
        if args.check:
            from grandata.report.browser import check_report

            res = check_report(report, Path(report).with_name("screenshot.png"))
            print(f"chromium: {res['loaded']}/{res['total']} figures loaded; "
                  f"screenshot {res['screenshot']}")
            if res["loaded"] != res["total"]:
                return 1
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(argparse.ArgumentParser().parse_args()))
