"""Start-up of the light commands: checking a scene, ``import grandata``, ``grandata --help``.

Each case runs in a fresh Python process, ``--repeats`` times (default 7); the table gives
the minimum, median and maximum wall time (quote the median), the number of modules the
process imported, and whether numba, xarray or scipy were among them. A second pass under
``python -X importtime`` gives the cumulative import time of the slowest top-level imports
of the scene check.

    python benchmarks/bench_startup.py [--repeats 7] [--scene paper]

Writes ``benchmarks/results/startup.{json,md}``. The machine is a shared 2-core box: the
load average before and after the runs is recorded beside the numbers (a loaded machine is
slower at everything; compare cases of one run, not runs of two days).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
HEAVY = ("numba", "xarray", "scipy", "dask", "pandas", "netCDF4", "statsmodels", "lammps")

#: what each case runs, as the code of ``python -c``; each prints the modules it imported
CASES = {
    "validate --scene": "from grandata.cli import main\nrc = main(['validate', '-q', '--scene', {scene!r}])",
    "load_config": "from grandata.config import load_config\nload_config({scene!r})",
    "import grandata": "import grandata",
    "grandata --help": "import contextlib, io\nfrom grandata.cli import main\n"
                       "with contextlib.redirect_stdout(io.StringIO()):\n    main(['--help'])",
    "python (floor)": "pass",
}
REPORT = ("\nimport json, sys\nprint(json.dumps({'modules': len(sys.modules), 'heavy': "
          "[m for m in " + repr(HEAVY) + " if m in sys.modules]}))")


def _run(code: str) -> tuple[float, dict]:
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code + REPORT], capture_output=True,
                          text=True, check=True)
    wall = time.perf_counter() - t0
    return wall, json.loads(proc.stdout.strip().splitlines()[-1])


def _importtime(code: str, top: int = 8) -> list[dict]:
    """The ``top`` slowest imports (cumulative microseconds) of ``code`` under -X importtime."""
    proc = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True,
                          text=True, check=True)
    rows = []
    for line in proc.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cum_us, name = line[len("import time:"):].split("|")
        if not name[1:].startswith(" "):  # top level: the name is not indented
            rows.append({"module": name.strip(), "cumulative_ms": int(cum_us) / 1e3})
    return sorted(rows, key=lambda r: -r["cumulative_ms"])[:top]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--scene", default="paper")
    args = ap.parse_args(argv)
    load_before = os.getloadavg()
    out = {"python": platform.python_version(), "machine": platform.machine(),
           "cpus": os.cpu_count(), "repeats": args.repeats, "scene": args.scene, "cases": {}}
    for name, code in CASES.items():
        code = code.format(scene=args.scene)
        _run(code)  # warm-up: the file cache and the bytecode, not counted
        walls, info = [], {}
        for _ in range(args.repeats):
            wall, info = _run(code)
            walls.append(wall)
        out["cases"][name] = {"wall_s": {"min": min(walls), "median": statistics.median(walls),
                                         "max": max(walls)},
                              "modules": info["modules"], "heavy": info["heavy"]}
    out["importtime_validate_scene"] = _importtime(CASES["validate --scene"].format(scene=args.scene))
    out["loadavg"] = {"before": load_before, "after": os.getloadavg()}
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "startup.json").write_text(json.dumps(out, indent=2) + "\n")
    lines = [f"# Start-up (scene {args.scene!r}, {args.repeats} runs each, fresh processes)", "",
             f"load average before {load_before[0]:.1f}, after {out['loadavg']['after'][0]:.1f} "
             f"on {out['cpus']} cores", "",
             "| case | median (s) | min (s) | max (s) | modules | numba / xarray / scipy ... |",
             "|---|---|---|---|---|---|"]
    for name, c in out["cases"].items():
        w = c["wall_s"]
        lines.append(f"| {name} | {w['median']:.3f} | {w['min']:.3f} | {w['max']:.3f} | "
                     f"{c['modules']} | {', '.join(c['heavy']) or 'none'} |")
    lines += ["", "Slowest top-level imports of `validate --scene` (-X importtime, cumulative):", "",
              "| module | ms |", "|---|---|"]
    lines += [f"| {r['module']} | {r['cumulative_ms']:.1f} |" for r in out["importtime_validate_scene"]]
    (RESULTS / "startup.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
