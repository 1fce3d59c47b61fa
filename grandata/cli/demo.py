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

from grandata.cli.errors import user_errors

DEMO_SCENE = Path(__file__).resolve().parent.parent / "scenes" / "demo.toml"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from grandata.cli.common import add_common

    add_common(parser, output="DIR", default="grandata_demo", aliases=("--out",),
               output_help="output folder (default: ./grandata_demo)",
               force_help="recompute every stage (default: reuse the outputs that are up to "
                          "date)")
    parser.add_argument("--scene", type=Path, default=DEMO_SCENE,
                        help="scene file (default: the packaged demo scene)")
    parser.add_argument("--frames", type=int, default=None,
                        help="record this many frames instead of the scene's (quick look)")
    from grandata.cli.common import add_scheduler

    add_scheduler(parser, default=None, what="the measures' time chunks and the model fits",
                  default_help="threads for the measures, one fit after the other for the "
                               "models")
    parser.add_argument("--check", action="store_true",
                        help="open the report in headless Chromium and check every figure "
                             "loaded (needs Debian's chromium)")


@user_errors("demo")
def run(args: argparse.Namespace) -> int:
    """Run the whole flow on the demo scene (or ``--scene``); 1 on a bad scene or input."""
    from grandata import pipeline

    t0 = time.perf_counter()
    results = pipeline.run(args.scene, Path(args.output), force=args.force, quiet=args.quiet,
                           frames=args.frames, scheduler=args.scheduler, workers=args.workers)
    total = time.perf_counter() - t0
    from grandata.cli.common import done, fail

    if not args.quiet:
        lines = ["", "stage       seconds  reused  detail"]
        lines += [f"{r.name:<10} {r.seconds:8.1f}  {'yes' if r.reused else 'no ':<6}  {r.detail}"
                  for r in results]
        lines.append(f"{'total':<10} {total:8.1f}")
        print("\n".join(lines), file=sys.stderr)
    report = next((r.path for r in results if r.name == "report"), None)
    written = [report] if report is not None else [r.path for r in results if r.path]
    detail = f"{len(results)} stages, {sum(not r.reused for r in results)} computed"
    if report is not None and args.check:
        from grandata.report.browser import check_report

        res = check_report(report, Path(report).with_name("screenshot.png"))
        detail += (f"; chromium: {res['loaded']}/{res['total']} figures loaded, screenshot "
                   f"{res['screenshot']}")
        if res["loaded"] != res["total"]:
            return fail("demo", detail)
    return done(args, written, detail)

if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(argparse.ArgumentParser().parse_args()))
