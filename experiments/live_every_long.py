"""Disk of a live paper-scale run that keeps every 100th frame, at length (issue 13).

Run: ``nice .venv/bin/python experiments/live_every_long.py [--frames 20000]`` (~15 min).
The paper scene with ``[store] frames = "every", every = 100`` (velocities, rotations and
tangential forces not stored, as in ``bench_live.py``), every measure and model live. Writes
``experiments/results/live_every_long.json``: the bytes of the run and of each live output,
per output and against the full store's bytes per output of ``benchmarks/results/live.json``
(the ``record`` variant of the paper scene). The run stays in ``$GRANDATA_SCRATCH`` and is
deleted at the end.
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))  # _scratch
from _scratch import scratch  # noqa: E402

from grandata.live import live_config, live_paths  # noqa: E402
from grandata.sim import load_scene, simulate  # noqa: E402

RESULTS = ROOT / "experiments" / "results"
BENCH_RESULTS = ROOT / "benchmarks" / "results"  # live.json: bench_live.py's


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20_000)
    a = ap.parse_args(argv)
    work = scratch("live_every_long")
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    out = work / "run.nc"
    sc = load_scene("paper").replace(store={"velocities": False, "rotations": False,
                                             "tangential_forces": False, "frames": "every",
                                             "every": 100})
    t0 = time.perf_counter()
    simulate(sc, out, frames=a.frames, progress=False, live=live_config(sc, echo=False))
    p = live_paths(out)
    sizes = {"run": out.stat().st_size,
             **{k: p[k].stat().st_size for k in ("measures", "nme", "events", "warnings")}}
    full = json.loads((BENCH_RESULTS / "live.json").read_text())["scenes"]["paper"]["summary"]["record"]
    per = sum(sizes.values()) / a.frames
    res = {"frames": a.frames, "seconds": time.perf_counter() - t0, "sizes": sizes,
           "bytes_per_output": per, "full_store_bytes_per_output": full["bytes_per_output"],
           "vs_full": per / full["bytes_per_output"]}
    (RESULTS / "live_every_long.json").write_text(json.dumps(res, indent=1))
    print(json.dumps(res, indent=1))
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
