"""``grandata bench``: run the benchmarks of a source checkout (``benchmarks/bench_*.py``).

The benchmarks live beside the package in the repository (they compare grandata with its
peers and are not part of the installed library); this verb finds them next to an editable
install, or in ``--dir``.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

DEFAULT_DIR = Path(__file__).resolve().parents[2] / "benchmarks"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("names", nargs="*",
                        help="benchmarks to run, e.g. 'models events' (default: all)")
    parser.add_argument("--dir", type=Path, default=DEFAULT_DIR,
                        help="folder holding bench_<name>.py (default: the checkout's)")
    parser.add_argument("--list", action="store_true", help="list the benchmarks and exit")


def run(args: argparse.Namespace) -> int:
    scripts = {p.stem.removeprefix("bench_"): p for p in sorted(args.dir.glob("bench_*.py"))}
    if not scripts:
        print(f"grandata bench: no benchmarks in {args.dir} (they ship with a source "
              f"checkout; pass --dir)", file=sys.stderr)
        return 2
    if args.list:
        print("\n".join(scripts))
        return 0
    unknown = [n for n in args.names if n not in scripts]
    if unknown:
        print(f"grandata bench: unknown benchmark(s) {unknown}; known: {sorted(scripts)}",
              file=sys.stderr)
        return 2
    code = 0
    for name in args.names or list(scripts):
        print(f"== {name} ==", flush=True)
        code |= subprocess.call([sys.executable, str(scripts[name])])
    return code
