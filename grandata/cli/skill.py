"""``grandata skill EVENTS.nc -o SKILL.nc``: forecast skill of the warnings (issue 23).

A thin front of :func:`grandata.skill.dataset.skill_file`: Molchan curves and area skill
(with block-bootstrap CIs) of |NME| per measure, path and horizon beside the null scores
(renewal hazard, |v_x|, random alarms), the operating curves over the whole T_e scan
(leader and paper attribution, the paper's and the authors' end rule) and the matched
operating points.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import sys
from pathlib import Path

from grandata.cli.errors import user_errors


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``grandata skill``."""
    from grandata.cli.common import add_common

    # duplicates: kept: every verb declares its input and common options in this shape
    # (cli.common holds what they share); the help texts are each verb's own
    parser.add_argument("input", metavar="EVENTS.nc", help="events file (grandata events)")
    add_common(parser, output="SKILL.nc")
    parser.add_argument("--horizons", default="25,50,100,200",
                        help="alarm horizons H in outputs, comma-separated (default 25,50,100,200); "
                             "the scene's stick-slip period is added unless --no-period")
    parser.add_argument("--no-period", action="store_true", help="do not add the stick-slip period as a horizon")
    parser.add_argument("--n-boot", type=int, default=1000, help="bootstrap resamples (default 1000)")
    parser.add_argument("--level", type=float, default=0.9, help="confidence level of the CIs (default 0.9)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the bootstrap and of the random null")
    parser.add_argument("--tau", type=float, default=0.1, dest="tau_target",
                        help="matched alarm fraction tau of the operating-point table (default 0.1)")
    parser.add_argument("--r-fp", choices=("paper", "authors"), default="paper", dest="r_fp",
                        help="r_fp of the r_fp = 0.5 point: paper (events matching no slip / events, "
                             "default) or authors (1 - slips matched / events)")
    parser.add_argument("--tau-horizon", type=int, default=50,
                        help="horizon of that alarm fraction (default 50)")


@user_errors("skill")
def run(args: argparse.Namespace) -> int:
    """Run ``grandata skill``; 0 on success, 1 on bad input."""
    from grandata.cli.common import done
    from grandata.skill.dataset import skill_file
    from grandata.skill.tables import area_table

    try:
        horizons = [int(h) for h in str(args.horizons).split(",") if h.strip()]
    except ValueError:
        raise ValueError(f"--horizons: expected whole numbers separated by commas, got {args.horizons!r}") from None
    stamp = _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    cmd = "grandata skill " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else f"grandata skill {args.input} -o {args.output}"

    def tag(out):
        out.attrs["history"] = f"{stamp} {cmd}"
        return out

    out = skill_file(Path(args.input), Path(args.output), overwrite=args.force, tag=tag,
                     horizons=horizons, period=not args.no_period, n_boot=args.n_boot,
                     level=args.level, seed=args.seed, tau_target=args.tau_target,
                     tau_horizon=args.tau_horizon, r_fp_definition=args.r_fp)
    if not args.quiet:
        print("area skill [CI] of |NME| and of the reference scores:\n"
              + area_table(out, horizons=list(out["horizon"].values)).to_string(), file=sys.stderr)
    return done(args, Path(args.output), f"{out.sizes['measure']} measures x {out.sizes['path']} paths, "
                                         f"horizons {', '.join(map(str, out['horizon'].values))}")
